//! The mutable state of a run and what is observed of it: everything that changes during a run
//! lives in [`State`] (the model holds the rest), so saving a run is saving one value.

use crate::geometry::rotation::quaternion_from_angles;
use crate::model::Model;
use crate::Vec3;
use nalgebra::UnitQuaternion;

/// The integrated state as one vector: `[q_w, q_x, q_y, q_z, omega_x, omega_y, omega_z]` (q
/// dimensionless, not necessarily of unit norm inside a step; omega in rad/s, in F).
pub(crate) type StateVector = [f64; 7];

/// `[f(0), ..., f(6)]`: a state vector built component by component.
#[inline(always)]
pub(crate) fn comb7(f: impl Fn(usize) -> f64) -> StateVector {
    std::array::from_fn(f)
}

/// Names of the [`StateVector`] components, as the FMU calls them.
pub(crate) const NAMES: [&str; 7] = ["q_w", "q_x", "q_y", "q_z", "omega_x", "omega_y", "omega_z"];

/// The mutable state of a run (everything that changes; the model holds the rest).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct State {
    /// Orientation M to F.
    pub q: UnitQuaternion<f64>,
    /// Angular velocity of M relative to F, in F (rad/s).
    pub omega: Vec3,
    /// Simulation time (s).
    pub time: f64,
    /// Integrator memory: the step size (s) the error control proposes for the next step (0 = none yet).
    pub step_hint: f64,
    /// Integrator memory of [`Method::Exponential`](crate::Method): the linearisation its steps
    /// reuse (`None` = none yet; see [`Linearisation`]).
    pub linearisation: Option<Linearisation>,
}

/// The linearisation the exponential integrator reuses from step to step and call to call: the
/// Jacobian `L = df/dy` of eq. 7 at some earlier state, and the matrix functions of `h L` for the
/// last few step sizes `h` it took with it. The method is exact for `dy/dt = L y + N(y)` and of
/// order 4 with any `L` (a stale `L` costs accuracy, which the error control sees, never
/// consistency), so `L` is formed again only when a step is refused. The matrix functions are a
/// pure function of `L` and `h` (each set formed from `h L` alone, never derived from another
/// step's), and the step sizes the integrator picks depend only on `L`'s last step size, never
/// on which sets are kept: saving a state saves `L` and that step size
/// ([`Linearisation::jacobian`], [`Linearisation::step`]), and a state restored from them
/// ([`Linearisation::from_jacobian`]) continues bit for bit.
#[derive(Clone, Copy)]
pub struct Linearisation {
    /// `L`, row i = component i of f.
    pub(crate) jac: [[f64; 7]; 7],
    /// The step size (s) it was last used with, and so prefers (0 = none yet).
    pub(crate) h: f64,
    /// `L` stored by columns (derived, with the first set of matrix functions).
    pub(crate) jac_columns: [[f64; 7]; 7],
    /// The matrix functions formed so far, for up to [`PHI_SETS`] step sizes (`h = 0`: unused);
    /// a new one replaces the one formed longest ago.
    pub(crate) sets: [PhiSet; PHI_SETS],
    /// The set of the current step, an index into `sets` (`None`: none formed yet).
    pub(crate) current: Option<usize>,
    /// The slot the next set formed goes into (the one formed longest ago).
    pub(crate) next: usize,
    /// The levers where the last call ended, for the next call's first evaluation (derived, and
    /// never saved: see [`CallEnd`]).
    pub(crate) end: CallEnd,
}

/// Tendon n's lever at a rotation matrix `R` (M to F), the part of eq. 7 that the inputs do not
/// change: `w = R I_n x O_n` (the torque direction times `r^2 sin phi`), `|w|`, and the arc
/// length on the ball (m, eq. 1).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Lever {
    pub(crate) w: Vec3,
    pub(crate) wn: f64,
    pub(crate) l: f64,
}

/// The most tendons a [`Levers`] holds. A model with more evaluates eq. 7 in one pass, without
/// keeping its levers.
pub(crate) const LEVERS: usize = 8;

/// Every tendon's [`Lever`] at one orientation (at most [`LEVERS`] tendons): what a second
/// evaluation of eq. 7 there, with other inputs, can start from.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Levers {
    pub(crate) n: usize,
    pub(crate) at: [Lever; LEVERS],
}

impl Levers {
    /// None yet (to be written by `Model::levers_into`).
    pub(crate) const NONE: Levers = Levers {
        n: 0,
        at: [Lever {
            w: Vec3::new(0.0, 0.0, 0.0),
            wn: 0.0,
            l: 0.0,
        }; LEVERS],
    };

    pub(crate) fn each(&self) -> &[Lever] {
        &self.at[..self.n]
    }
}

/// The tendons' levers at the orientation where a call ended (the part of eq. 7 the inputs do not
/// change), for the first evaluation of the next call, whose inputs differ. Kept with the model
/// that formed them and the orientation's bits, and used only where both match: the evaluation
/// from them gives the bits an evaluation from scratch gives, so a state restored without them
/// continues bit for bit.
#[derive(Debug, Clone, Copy)]
pub(crate) struct CallEnd {
    /// [`Model`]'s identity (its `id`).
    pub(crate) model: u64,
    /// The orientation's components' bits, `[q_w, q_x, q_y, q_z]`.
    pub(crate) q: [u64; 4],
    pub(crate) levers: Levers,
}

impl CallEnd {
    /// None yet (matching no model).
    pub(crate) const NONE: CallEnd = CallEnd {
        model: u64::MAX,
        q: [u64::MAX; 4],
        levers: Levers::NONE,
    };

    /// The levers, when they are those of `model` at `y`'s orientation.
    #[inline(always)]
    pub(crate) fn levers_at(&self, model: &Model, y: &StateVector) -> Option<&Levers> {
        (self.model == model.id && self.q == orientation_bits(y)).then_some(&self.levers)
    }
}

/// The bits of `y`'s orientation components.
#[inline(always)]
pub(crate) fn orientation_bits(y: &StateVector) -> [u64; 4] {
    [
        y[0].to_bits(),
        y[1].to_bits(),
        y[2].to_bits(),
        y[3].to_bits(),
    ]
}

/// How many step sizes' matrix functions a [`Linearisation`] keeps: a held step cut into 1, 2,
/// 3 or 4 equal parts finds each part's set formed once for its `L`.
pub(crate) const PHI_SETS: usize = 4;

/// The matrix functions of `h L` for one step size.
#[derive(Clone, Copy)]
pub(crate) struct PhiSet {
    /// The step size (s); 0 = unused.
    pub(crate) h: f64,
    /// The step's matrices (stored by columns): `(h/2) phi_1(hL/2)`, `h phi_2(hL/2)`, `h phi_1(hL)`,
    /// `2h phi_2(hL)`, `h (2 phi_2 - 4 phi_3)(hL)`, `h (4 phi_3 - phi_2)(hL)`, `12 h phi_4(hL)`.
    pub(crate) m: [[[f64; 7]; 7]; 7],
}

impl Linearisation {
    /// A linearisation from its Jacobian (row i = component i of dy/dt) and the step size (s) it
    /// was last used with (0 = none), its matrix functions not yet computed: what a saved state
    /// holds of it ([`Linearisation::jacobian`], [`Linearisation::step`]).
    pub fn from_jacobian(jac: [[f64; 7]; 7], h: f64) -> Linearisation {
        let mut jac_columns = [[0.0; 7]; 7];
        for (i, row) in jac.iter().enumerate() {
            for (j, v) in row.iter().enumerate() {
                jac_columns[j][i] = *v;
            }
        }
        Linearisation {
            jac,
            h,
            jac_columns,
            sets: [PhiSet {
                h: 0.0,
                m: [[[0.0; 7]; 7]; 7],
            }; PHI_SETS],
            current: None,
            next: 0,
            end: CallEnd::NONE,
        }
    }

    /// The Jacobian `L` (row i = component i of dy/dt, on `[q_w, q_x, q_y, q_z, omega_x,
    /// omega_y, omega_z]`).
    pub fn jacobian(&self) -> &[[f64; 7]; 7] {
        &self.jac
    }

    /// The step size (s) it was last used with (0 = none yet).
    pub fn step(&self) -> f64 {
        self.h
    }
}

/// Two linearisations are equal when their Jacobians and step sizes are: the rest is derived
/// from them.
impl PartialEq for Linearisation {
    fn eq(&self, other: &Self) -> bool {
        self.jac == other.jac && self.h.to_bits() == other.h.to_bits()
    }
}

impl std::fmt::Debug for Linearisation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Linearisation")
            .field("jacobian", &self.jac)
            .field("step", &self.h)
            .finish_non_exhaustive()
    }
}

/// The observable quantities at a state.
#[derive(Debug, Clone, PartialEq)]
pub struct Outputs {
    /// `[theta1, theta2, theta3]` (rad), contract section 1.
    pub theta: [f64; 3],
    /// Angular velocity in F (rad/s).
    pub omega: Vec3,
    /// `[w, x, y, z]`, `w >= 0`.
    pub q: [f64; 4],
    /// Tendon tensions (N).
    pub tensions: Vec<f64>,
    /// Arc lengths on the ball L_n (m), eq. 1.
    pub arc_lengths: Vec<f64>,
    /// `min_n sin(phi_n)`.
    pub singularity_margin: f64,
}

/// Why a step or an evaluation was refused. The state is left as it was.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StepError {
    /// An input or state value is NaN or infinite.
    #[error("{name} = {value} is not finite")]
    NotFinite {
        /// Variable name (`h2`, `tau_ext_x`, `q_w`, `omega_y`, `dt`).
        name: String,
        /// Its value.
        value: f64,
    },
    /// Wrong number of actuator positions.
    #[error("expected {expected} actuator positions h, got {got}")]
    WrongLength {
        /// N.
        expected: usize,
        /// What was given.
        got: usize,
    },
    /// An actuator pulled beyond the whole free length of its tendon.
    #[error("h{tendon} = {h} m leaves no free tendon length (L_route + L0 - h = {free} m <= 0)")]
    NoFreeLength {
        /// Tendon number, from 1.
        tendon: usize,
        /// h (m).
        h: f64,
        /// The free length (m).
        free: f64,
    },
    /// dt must be finite and > 0.
    #[error("step size dt = {0} s is invalid: it must be finite and > 0")]
    BadStep(f64),
    /// The quaternion state is zero or not finite.
    #[error(
        "the orientation quaternion has zero norm, or one too small or too large to normalise"
    )]
    ZeroQuaternion,
    /// The error control could not meet the tolerance.
    #[error("the integrator could not meet its tolerance at t = {time} s (step size fell to {step:.3e} s)")]
    StepTooSmall {
        /// Time reached (s).
        time: f64,
        /// Last step size tried (s).
        step: f64,
    },
    /// The call used up its work budget ([`Tolerance::max_steps`](crate::Tolerance)) before it
    /// reached the end of its dt; the state is unchanged.
    #[error("the integrator used its budget of max_steps = {max_steps} internal steps at t = {time} s, {left:.3e} s short of the end of the step (step size {step:.3e} s): take shorter steps, or raise max_steps")]
    TooManySteps {
        /// The budget.
        max_steps: u32,
        /// Time reached (s).
        time: f64,
        /// What remained of the call's dt (s).
        left: f64,
        /// The step size the integrator was on (s).
        step: f64,
    },
}

impl Model {
    /// A state at rest or moving: orientation from `theta = [theta1, theta2, theta3]` (rad), angular
    /// velocity `omega` (rad/s, F), time 0.
    pub fn initial_state(&self, theta: [f64; 3], omega: Vec3) -> State {
        State {
            q: quaternion_from_angles(theta),
            omega,
            time: 0.0,
            step_hint: 0.0,
            linearisation: None,
        }
    }
}

/// The state vector of a state.
pub(crate) fn pack(s: &State) -> StateVector {
    [s.q.w, s.q.i, s.q.j, s.q.k, s.omega.x, s.omega.y, s.omega.z]
}

/// `y`'s orientation projected back onto the unit quaternions, as a call leaves it in the state
/// (dq/dt = 0.5 (0, omega) q preserves |q| exactly, so this removes only the integrator's
/// round-off and truncation drift).
#[inline(always)]
pub(crate) fn unit_orientation(y: &StateVector) -> UnitQuaternion<f64> {
    UnitQuaternion::new_normalize(nalgebra::Quaternion::new(y[0], y[1], y[2], y[3]))
}

/// `y` with its orientation as a call leaves it in the state ([`unit_orientation`]).
#[inline(always)]
pub(crate) fn as_left(y: &StateVector) -> StateVector {
    let q = unit_orientation(y);
    [q.w, q.i, q.j, q.k, y[4], y[5], y[6]]
}

/// Refuses a state vector with a non-finite component (named) or a zero quaternion.
pub(crate) fn check_state(y: &StateVector) -> Result<(), StepError> {
    for (n, v) in NAMES.iter().zip(y) {
        if !v.is_finite() {
            return Err(StepError::NotFinite {
                name: n.to_string(),
                value: *v,
            });
        }
    }
    if !quaternion_normalisable(&[y[0], y[1], y[2], y[3]]) {
        return Err(StepError::ZeroQuaternion);
    }
    Ok(())
}

/// Whether a quaternion's squared norm is a normal floating-point number, so that it can be
/// normalised and its rotation matrix (which divides by it) formed: zero, a norm whose square
/// underflows to a subnormal (1e-160 in each component) or overflows (1e160) is not.
pub fn quaternion_normalisable(q: &[f64; 4]) -> bool {
    let n2: f64 = q.iter().map(|x| x * x).sum();
    n2.is_normal()
}
