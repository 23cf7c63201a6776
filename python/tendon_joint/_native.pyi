"""Type stubs of tendon_joint._native, the Rust extension module (units SI; equation numbers are
those of "A tendon-driven spherical joint"). Angles ``theta = [theta1, theta2, theta3]`` (rad),
``R = Rz(theta2) Ry(theta1) Rx(theta3)`` about fixed axes, mapping the moving frame M to the fixed
frame F; quaternions ``[w, x, y, z]``, ``w >= 0``. Functions of poses take ``theta`` of shape
``(3,)`` or ``(M, 3)``, or ``q=`` of shape ``(4,)`` or ``(M, 4)``, or ``rotation=`` (R, row-major)
of shape ``(3, 3)`` or ``(M, 3, 3)``, orthonormal with det +1 to 1e-9 (the fastest form: the
library's own, read in place); a single pose gives outputs without the leading M axis. Bad input raises ValueError with the library's message (naming the
argument, parameter or tendon; non-finite values by index); a numerical failure on valid input
raises RuntimeError; long calls release the GIL and raise KeyboardInterrupt on Ctrl-C."""

from __future__ import annotations

from os import PathLike
from typing import Any, Dict, List, Optional, Sequence, Tuple, TypedDict, Union

import numpy as np
import numpy.typing as npt

ArrayLike = npt.ArrayLike
FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
Path = Union[str, "PathLike[str]"]

class Layout:
    """A validated tendon layout: ball radius r (m), origins O_n on the socket (F, m), insertions
    I_n on the ball (M, m), |O_n| = |I_n| = r, N >= 4 (section II.A, Fig. 2). The constructor makes
    the library's geometric checks (radius, counts, finite, on the sphere to 1e-9 r, not singular
    at home, section II.B); force closure at home (eq. 8) is checked by ``Model`` and by files."""

    def __init__(self, radius: float, origins: ArrayLike, insertions: ArrayLike) -> None: ...
    @staticmethod
    def prototype() -> Layout:
        """The prototype's layout: r = 12.5 mm, 4 tendons (README, "The default layout")."""
    @staticmethod
    def symmetric(radius: float, n: int, origin_polar: float, insertion_polar: float, twist: float) -> Layout:
        """n tendons: origins at polar angle ``origin_polar`` (rad from +x), insertions at
        ``insertion_polar``, twisted in azimuth by +/-``twist`` (rad)."""
    @staticmethod
    def from_toml(text: str) -> Layout: ...
    @staticmethod
    def from_json(text: str) -> Layout: ...
    @staticmethod
    def load(path: Path) -> Layout:
        """A .toml or .json layout file (``tendon-joint layout --save``); OSError if unreadable."""
    def save(self, path: Path) -> None: ...
    def to_toml(self) -> str: ...
    def to_json(self) -> str: ...
    @property
    def radius(self) -> float: ...
    @property
    def n_tendons(self) -> int: ...
    @property
    def origins(self) -> FloatArray:
        """(N, 3), m, frame F."""
    @property
    def insertions(self) -> FloatArray:
        """(N, 3), m, frame M."""
    def __len__(self) -> int: ...
    def __eq__(self, other: object) -> bool: ...

def arc_lengths(layout: Layout, theta: Optional[ArrayLike] = None, *, q: Optional[ArrayLike] = None,
    rotation: Optional[ArrayLike] = None) -> FloatArray:
    """Arc lengths L_n = r phi_n (m), eq. 1: (N,) or (M, N)."""
def actuator_positions(layout: Layout, theta: Optional[ArrayLike] = None, *, q: Optional[ArrayLike] = None,
    rotation: Optional[ArrayLike] = None) -> FloatArray:
    """Inverse kinematics h_n = L0_n - L_n(R) (m, a pull positive), eq. 2: (N,) or (M, N)."""
def moment_arms(layout: Layout, theta: Optional[ArrayLike] = None, *, q: Optional[ArrayLike] = None,
    rotation: Optional[ArrayLike] = None) -> FloatArray:
    """A(R) = [r u_1 ... r u_N] (m, F), tau = A t (eqs. 3 normalised, 6): (3, N) or (M, 3, N)."""
def tendon_jacobian(layout: Layout, theta: Optional[ArrayLike] = None, *, q: Optional[ArrayLike] = None,
    rotation: Optional[ArrayLike] = None) -> FloatArray:
    """P(theta) = dh/dtheta = E(theta)^T A (m/rad), eq. 4: (3, N) or (M, 3, N)."""
def singularity_margin(layout: Layout, theta: Optional[ArrayLike] = None, *, q: Optional[ArrayLike] = None,
    rotation: Optional[ArrayLike] = None) -> FloatArray:
    """min_n sin(phi_n) (section II.B): () or (M,)."""

class InverseKinematics(TypedDict):
    theta: FloatArray
    q: FloatArray
    L: FloatArray
    h: FloatArray
    moment_arms: FloatArray
    P: FloatArray
    singularity_margin: FloatArray

def inverse_kinematics(layout: Layout, theta: Optional[ArrayLike] = None, *, q: Optional[ArrayLike] = None,
    rotation: Optional[ArrayLike] = None) -> InverseKinematics:
    """Everything ``tendon-joint ik --json`` prints (eqs. 1-2, 4-5), for one pose or M."""
def force_closure(layout: Layout, theta: Optional[ArrayLike] = None, *, q: Optional[ArrayLike] = None,
    rotation: Optional[ArrayLike] = None) -> BoolArray:
    """Force closure (eq. 8): tensions t > 0 with A t = 0 exist and A has rank 3: () or (M,)."""
def closure_margin(layout: Layout, theta: Optional[ArrayLike] = None, *, q: Optional[ArrayLike] = None,
    rotation: Optional[ArrayLike] = None) -> FloatArray:
    """Distance from the origin to the boundary of the hull of the u_n (> 0 exactly with force
    closure; tensions summing to T resist any torque up to margin r T): () or (M,)."""
def min_pretension(layout: Layout, theta: Optional[ArrayLike] = None, t_min: float = 0.0,
                   load: Optional[ArrayLike] = None, *, q: Optional[ArrayLike] = None,
    rotation: Optional[ArrayLike] = None) -> FloatArray:
    """Minimum-pretension tensions (N), eqs. 9-10: A t + load = 0 (load in N.m, F) with smallest
    entry t_min: (N,) or (M, N). A pose without force closure raises ValueError naming it."""
def rotation_matrix(theta: Optional[ArrayLike] = None, *, q: Optional[ArrayLike] = None) -> FloatArray:
    """R (M to F, row-major) of angles or quaternions: (3, 3) or (M, 3, 3), what ``rotation=`` takes."""
def quaternion_from_angles(theta: ArrayLike) -> FloatArray:
    """[w, x, y, z] (w >= 0) of theta (rad): (4,) or (M, 4)."""
def angles_from_quaternion(q: ArrayLike) -> FloatArray:
    """theta (rad; theta1 in [-pi/2, pi/2]) of q: (3,) or (M, 3)."""

class Params:
    """Every parameter of the joint, the prototype's (section II.F) unless given: ``ea`` EA (N),
    ``l_route`` L_route (m), ``inertia`` J_M (3, 3) kg.m2 about the centre in M, ``damping`` B (3,)
    N.m.s/rad, ``link_mass`` (kg), ``com`` c (3,) m in M, ``gravity`` g (3,) m/s2 in F,
    ``gyroscopic`` (gamma = 1 in eq. 7), ``rtol``/``atol`` (integrator), ``method`` ("auto",
    "exponential", "rodas4", "dopri5"), ``max_steps`` (the integrator's budget of internal steps per call, >= 1;
    a step that needs more raises RuntimeError naming it), ``mu_static``/``mu_kinetic``
    (ball-socket friction, 0 = off). Not validated
    until ``Model(params)``, which names the parameter at fault by its FMU name (EA, J_xy, ...)."""

    def __init__(self, layout: Optional[Layout] = None, *, ea: Optional[float] = None, l_route: Optional[float] = None,
                 inertia: Optional[ArrayLike] = None, damping: Optional[ArrayLike] = None,
                 link_mass: Optional[float] = None, com: Optional[ArrayLike] = None, gravity: Optional[ArrayLike] = None,
                 gyroscopic: Optional[bool] = None, rtol: Optional[float] = None, atol: Optional[float] = None,
                 method: Optional[str] = None, mu_static: Optional[float] = None,
                 mu_kinetic: Optional[float] = None, max_steps: Optional[int] = None) -> None: ...
    @staticmethod
    def prototype() -> Params: ...
    def replace(self, layout: Optional[Layout] = None, **changes: Any) -> Params:
        """A copy with the given parameters (the constructor's keywords) replaced."""
    def to_json(self) -> str: ...
    @staticmethod
    def from_json(text: str) -> Params: ...
    layout: Layout
    ea: float
    l_route: float
    inertia: FloatArray
    damping: FloatArray
    link_mass: float
    com: FloatArray
    gravity: FloatArray
    gyroscopic: bool
    rtol: float
    atol: float
    max_steps: int
    method: str
    mu_static: float
    mu_kinetic: float

class Equilibrium(TypedDict):
    theta: FloatArray
    q: FloatArray
    tensions: FloatArray
    slack: List[bool]
    residual: float
    iterations: int

class Model:
    """The validated, immutable model (layout + parameters); ValueError names a bad parameter."""

    def __init__(self, params: Optional[Params] = None) -> None: ...
    @staticmethod
    def prototype() -> Model: ...
    @property
    def params(self) -> Params: ...
    @property
    def layout(self) -> Layout: ...
    @property
    def n_tendons(self) -> int: ...
    @property
    def rest_lengths(self) -> FloatArray:
        """L0_n (m), eq. 2."""
    def static_forward_kinematics(self, h: ArrayLike, tau_ext: Optional[ArrayLike] = None, *,
                                  torque_tolerance: float = 1e-12, max_iterations: int = 200) -> Equilibrium:
        """The stable equilibrium A(R) t(R) + tau_ext + tau_g(R) = 0 for actuator positions h (m)
        and tau_ext (N.m, F); RuntimeError when it does not converge or is unstable."""
    def open_loop_command(self, theta: ArrayLike, t_min: float = 0.0) -> FloatArray:
        """h = h_kin + K^-1 t (m): eqs. 1-2, and with t_min > 0 the stretch of the
        minimum-pretension tensions (eqs. 9-10): (N,) or (M, N)."""
    def derivatives(self, y: ArrayLike, h: ArrayLike, tau_ext: Optional[ArrayLike] = None) -> FloatArray:
        """Model exchange: dy/dt of y = [q_w, q_x, q_y, q_z, omega_x, omega_y, omega_z] (eq. 7)."""

class Simulator:
    """A running simulation for the user's own loop, from theta0 (rad) or q0 and omega0 (rad/s, F)."""

    def __init__(self, model: Model, theta0: Optional[ArrayLike] = None, omega0: Optional[ArrayLike] = None, *,
                 q0: Optional[ArrayLike] = None) -> None: ...
    def step(self, dt: float, h: ArrayLike, tau_ext: Optional[ArrayLike] = None) -> None:
        """Advances by dt (s), h (m) and tau_ext (N.m, F) held over the step (eq. 7, the FMU's
        doStep); on error the state is unchanged."""
    def reset(self, theta0: Optional[ArrayLike] = None, omega0: Optional[ArrayLike] = None, *,
              q0: Optional[ArrayLike] = None) -> None: ...
    @property
    def time(self) -> float: ...
    @property
    def theta(self) -> FloatArray: ...
    @property
    def q(self) -> FloatArray: ...
    @property
    def omega(self) -> FloatArray: ...
    @property
    def tensions(self) -> FloatArray:
        """t_n (N) at the state, with the last inputs."""
    @property
    def arc_lengths(self) -> FloatArray: ...
    @property
    def singularity_margin(self) -> float: ...

class Run(TypedDict, total=False):
    time: FloatArray  # (K,) s
    theta_ref: FloatArray  # (K, 3) rad (scenarios only)
    theta: FloatArray  # (K, 3) rad
    omega: FloatArray  # (K, 3) rad/s, F
    q: FloatArray  # (K, 4)
    t: FloatArray  # (K, N) N, tensions
    L: FloatArray  # (K, N) m, arc lengths (eq. 1)
    h: FloatArray  # (K, N) m, the actuator positions held over the next step

def simulate(model: Model, scenario: Optional[str] = "sine", *, h: Optional[ArrayLike] = None,
             tau_ext: Optional[ArrayLike] = None, axis: int = 1, amplitude: float = ...,
             frequency: float = 0.5, theta: Optional[ArrayLike] = None, duration: float = 10.0,
             dt: float = 1e-3, t_min: float = 0.0, theta0: Optional[ArrayLike] = None,
             omega0: Optional[ArrayLike] = None, smooth: bool = False, sample: float = 0.01) -> Run:
    """A run, as ``tendon-joint simulate`` computes it. ``scenario="sine"``: theta_axis =
    amplitude sin(2 pi frequency t) (amplitude in rad, default 20 deg; the paper's Figs. 4-5);
    ``"step"``: to ``theta``; from rest at the reference, the open-loop command (eqs. 1-2, plus
    t_min of eqs. 9-10) held over steps of dt, one sample per step. ``smooth=True``: the command as
    a C1 signal, sampled every ``sample`` s (``tendon-joint bench``). ``h`` of shape (K + 1, N)
    (with ``scenario=None``): row k held over [k dt, (k + 1) dt), from theta0/omega0, with
    ``tau_ext`` (3,) or (K + 1, 3). At most 1e7 steps."""

class SmoothCommand:
    """A scenario's open-loop command (eqs. 1-2, plus t_min of eqs. 9-10) as a C1 signal (cubic
    Hermite through the command every dt), computed once: the command of ``simulate(...,
    smooth=True)``, to run on many models without computing it again (the work ``tendon-joint
    bench`` times). The scenario arguments are those of :func:`simulate`."""

    def __init__(self, model: Model, scenario: Optional[str] = "sine", *, axis: int = 1,
                 amplitude: float = ..., frequency: float = 0.5, theta: Optional[ArrayLike] = None,
                 duration: float = 10.0, dt: float = 1e-3, t_min: float = 0.0) -> None: ...
    def run(self, model: Model, sample: float = 0.01) -> Run:
        """The run of ``model`` (as many tendons as the command's) from rest at the reference,
        sampled every ``sample`` s: ``simulate(model, ..., smooth=True, sample=sample)``, bit for
        bit, when ``model`` is the one the command was computed for."""
    def h(self, t: ArrayLike) -> FloatArray:
        """h_n(t) (m): (N,) for one time, (M, N) for M times (s)."""
    @property
    def duration(self) -> float: ...

class TensionBounds:
    """Wrench feasibility: tensions in [t_min, t_max] (N) balance load (N.m, F) plus gravity on the
    link (link_mass kg, com m in M, gravity m/s2 in F)."""

    def __init__(self, t_min: float, t_max: float, load: Optional[ArrayLike] = None, *, link_mass: float = 0.0,
                 com: Optional[ArrayLike] = None, gravity: Optional[ArrayLike] = None) -> None: ...

class Volumes(TypedDict):
    grid: int
    samples: int
    feasible_samples: int
    connected_samples: int
    feasible_fraction: float
    connected_fraction: float
    home_feasible: bool
    max_tilt: float
    available_fraction: float

class WorkspaceGrid(TypedDict):
    axis: FloatArray  # (g,) rotation-vector coordinate (rad) of each grid index
    sampled: BoolArray  # (g, g, g): |v| <= pi
    feasible: BoolArray  # force closure (eq. 8), within the tilt limit and tension bounds
    connected: BoolArray  # the part connected to home (section II.C)
    volumes: Volumes

def workspace_grid(layout: Layout, grid: int = 61, max_tilt: float = ..., tension_bounds: Optional[TensionBounds] = None) -> WorkspaceGrid:
    """The force-closure workspace (eq. 8) on a grid^3 rotation-vector grid (grid odd), Haar-weighted
    fractions of SO(3), link tilt limited to max_tilt (rad, default pi/2)."""

class TiltMaps(TypedDict):
    extent: float
    centres: FloatArray  # (cells,) tilt coordinate of each cell (rad)
    bands: FloatArray  # (B, 2) roll bands (rad)
    values: FloatArray  # (B, cells, cells) [band, iy, ix]; NaN outside the disc of radius extent

def tilt_maps(layout: Layout, bands: Sequence[Tuple[float, float]] = ..., extent: float = ..., cells: int = 91,
              rolls_per_band: int = 5, tension_bounds: Optional[TensionBounds] = None) -> TiltMaps:
    """Fraction of the rolls of each band with force closure over the tilt plane (section II.C)."""
def tilt_cone(layout: Layout, roll: float = ..., *, roll_samples: int = 9, azimuths: int = 72, tilt_step: float = ...,
              max_tilt: float = ..., tension_bounds: Optional[TensionBounds] = None) -> Optional[float]:
    """The largest tilt cone (rad) in the workspace for every roll in [-roll, roll]; None if home's
    roll range already fails."""
def workspace_fraction_monte_carlo(layout: Layout, samples: int = 1_000_000, seed: int = 1,
                                   tension_bounds: Optional[TensionBounds] = None) -> Tuple[float, float]:
    """(fraction of SO(3) with force closure, standard error) from uniform random orientations."""

class Evaluation(TypedDict):
    objective: float
    closure_margin_home: float
    singularity_margin_home: float
    tension_ratio_home: float
    feasible: bool
    violations: List[str]

def evaluate_layout(layout: Layout, *, grid: int = 41, min_singularity_margin: float = 0.25,
                    max_tension_ratio: float = 3.0, max_tilt: float = ..., workspace_singularity_margin: float = 0.1,
                    workspace_closure_margin: float = 0.05) -> Evaluation:
    """The layout search's objective: the fraction of tilt <= max_tilt orientations with force
    closure (and margins) connected to home, and the constraints at home."""

class Optimized(TypedDict):
    best: Layout
    best_eval: Evaluation
    start_eval: Evaluation
    history: FloatArray
    evaluations: int
    invalid: int

def optimize_layout(start: Layout, *, generations: int = 200, population: int = 16, grid: int = 41, seed: int = 1,
                    min_singularity_margin: float = 0.25, max_tension_ratio: float = 3.0,
                    origin_polar: Tuple[float, float] = ..., insertion_polar: Tuple[float, float] = ...,
                    initial_step: float = ..., max_tilt: float = ..., workspace_singularity_margin: float = 0.1,
                    workspace_closure_margin: float = 0.05) -> Optimized:
    """The seeded (1 + lambda) evolution strategy of ``tendon-joint layout optimize`` (angles in
    rad); the same seed gives the same layout on any number of cores."""
def sensitivity(model: Model, error: float = 1e-3, *, duration: float = 10.0, dt: float = 1e-3, t_min: float = 5.0,
                axis: int = 1, amplitude: float = ..., frequency: float = 0.5, directions: int = 8, refine: int = 6,
                t_max: float = 100.0) -> Dict[str, Any]:
    """``tendon-joint sensitivity``: the open-loop trajectory error when one origin or insertion is
    off by ``error`` (m) in its worst tangent direction (section III), as the report's JSON."""

class MonteCarloResult(TypedDict):
    seed: npt.NDArray[np.uint64]
    max_error_rad: FloatArray
    rms_error_rad: FloatArray
    min_tension: FloatArray
    max_tension: FloatArray

class SensitivityMonteCarlo:
    """Plants whose every origin and insertion is off by ``error`` (m) in a random tangent direction
    (one seed a plant), driven by the nominal open-loop command of a sine (section III) and
    compared with the nominal plant. Pickles as its model and options (for Dask)."""

    def __init__(self, model: Model, error: float = 1e-3, *, duration: float = 10.0, dt: float = 1e-3,
                 t_min: float = 5.0, axis: int = 1, amplitude: float = ..., frequency: float = 0.5) -> None: ...
    def sample(self, seeds: Sequence[int]) -> MonteCarloResult:
        """One plant per seed, in order, on all cores; a pure function of each seed."""

class Command(TypedDict):
    h: FloatArray
    h_kin: FloatArray
    tensions: FloatArray

class OpenLoop:
    """The open-loop controller h = h_kin + K^-1 t (eqs. 1-2, 9-10); t_max = None: the paper's
    minimum pretension, else the bounded minimal-norm distribution t_min <= t <= t_max (N)."""

    def __init__(self, t_min: float = 0.0, t_max: Optional[float] = None) -> None: ...
    @property
    def t_min(self) -> float: ...
    @property
    def t_max(self) -> Optional[float]: ...
    def tensions(self, layout: Layout, theta: ArrayLike, load: Optional[ArrayLike] = None) -> FloatArray: ...
    def command(self, model: Model, theta_ref: ArrayLike, load: Optional[ArrayLike] = None) -> Command: ...

class LoadCompensation:
    """Load compensation (eq. 11) with gain 0 <= kg < 1 (kg >= 1 is refused: unstable)."""

    def __init__(self, open_loop: OpenLoop, kg: float) -> None: ...
    @property
    def kg(self) -> float: ...
    def command(self, model: Model, theta_ref: ArrayLike, t_obs: ArrayLike) -> Command: ...

class VisualServo:
    """The visual servo (eq. 12): PI in tendon space, the paper's gains unless given (kp, ki_neg,
    ki_pos; integral limits in m s; sample_period in s)."""

    def __init__(self, n_tendons: int = 4, open_loop: Optional[OpenLoop] = None, *, kp: Optional[float] = None,
                 ki_neg: Optional[float] = None, ki_pos: Optional[float] = None, integral_min: Optional[float] = None,
                 integral_max: Optional[float] = None, sample_period: Optional[float] = None) -> None: ...
    def update(self, model: Model, theta_ref: ArrayLike, q_vis: ArrayLike) -> FloatArray:
        """One frame; returns the correction h_t (m)."""
    def command(self, model: Model, theta_ref: ArrayLike) -> FloatArray: ...
    def reset(self) -> None: ...
    @property
    def integral(self) -> FloatArray: ...
    @property
    def correction(self) -> FloatArray: ...
    @property
    def saturated(self) -> List[bool]: ...

class Frame(TypedDict):
    seq: int
    t_capture: float
    t_available: float
    theta: FloatArray
    q: FloatArray

class OpticalTracker:
    """The seeded optical tracker (sections II.F, III): noisy angles at ``rate`` Hz after
    ``latency`` s; the paper's noise unless given."""

    def __init__(self, seed: int = 0, *, rate: Optional[float] = None, latency: Optional[float] = None,
                 position_error: Optional[float] = None, roll_lever_arm: Optional[float] = None,
                 tilt_lever_arm: Optional[float] = None, coverage: Optional[float] = None) -> None: ...
    @property
    def sigmas(self) -> FloatArray: ...
    @property
    def next_capture_time(self) -> float: ...
    def capture(self, time: float, q_true: ArrayLike) -> bool: ...
    def deliver(self, time: float) -> List[Frame]: ...

class LoopRun(TypedDict):
    time: FloatArray
    theta_ref: FloatArray
    theta: FloatArray
    theta_meas: FloatArray  # NaN until the first frame arrives
    error: FloatArray
    h: FloatArray
    t: FloatArray

def run_visual_servo(plant: Model, controller: Model, servo: VisualServo, tracker: OpticalTracker, *,
                     theta_ref: Optional[ArrayLike] = None, axis: int = 1, amplitude: float = ...,
                     frequency: float = 0.5, servo_on: bool = True, dt: float = 1e-3,
                     duration: float = 10.0) -> LoopRun:
    """Servo, tracker and plant together (section II.E): a constant theta_ref, or the sine."""
