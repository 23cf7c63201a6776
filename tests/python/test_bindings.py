"""The Python package tendon_joint against the library's own command line (the same inputs give
the CLI's JSON and CSV), its vectorised calls against one-at-a-time calls, its exceptions for bad
input, and the GIL released (and Ctrl-C honoured) during long calls."""

from __future__ import annotations

import json
import os
import pickle
import signal
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import tendon_joint as tj

TARGET = Path(os.environ.get("CARGO_TARGET_DIR", Path.home() / ".cache/tendon-joint/target"))
CLI = TARGET / "release" / "tendon-joint"


def cli(*args: str) -> dict:
    if not CLI.is_file():
        pytest.fail(f"{CLI} is missing: build it with `cargo build --release -p tendon_joint_cli`")
    out = subprocess.run([str(CLI), *args, "--json"], check=True, capture_output=True, text=True)
    return json.loads(out.stdout)


@pytest.fixture(scope="module")
def six_file(tmp_path_factory) -> Path:
    """A 6-tendon layout written by Python, read by the CLI."""
    layout = tj.Layout.symmetric(0.0125, 6, np.radians(105), np.radians(40), np.radians(40))
    path = tmp_path_factory.mktemp("layouts") / "six.toml"
    layout.save(str(path))
    return path


POSES = [[0.0, 0.0, 0.0], [0.31, -0.22, 0.17], [-0.5, 0.4, -0.3]]


@pytest.mark.parametrize("theta", POSES)
@pytest.mark.parametrize("six", [False, True])
def test_inverse_kinematics_equals_the_cli(theta, six, six_file):
    layout = tj.Layout.load(str(six_file)) if six else tj.Layout.prototype()
    extra = ["--layout", str(six_file)] if six else []
    ref = cli("ik", "--theta", *map(str, theta), *extra)
    got = tj.inverse_kinematics(layout, theta)
    for key in ["theta", "q", "L", "h", "moment_arms", "P", "singularity_margin"]:
        np.testing.assert_array_equal(got[key], np.array(ref[key]), err_msg=key)


@pytest.mark.parametrize("theta", POSES)
def test_closure_and_pretension_equal_the_cli(theta):
    layout = tj.Layout.prototype()
    ref = cli("closure", "--theta", *map(str, theta), "--t-min", "2.5", "--torque", "0.01", "-0.02", "0.005")
    assert bool(tj.force_closure(layout, theta)) == ref["force_closure"]
    assert tj.closure_margin(layout, theta) == ref["closure_margin"]
    if ref["force_closure"]:
        t = tj.min_pretension(layout, theta, 2.5, [0.01, -0.02, 0.005])
        np.testing.assert_array_equal(t, ref["tensions"])


def test_static_forward_kinematics_equals_the_cli():
    model = tj.Model.prototype()
    h = model.open_loop_command([0.2, -0.1, 0.05], 3.0)
    ref = cli("fk", "--h", *[repr(float(v)) for v in h], "--torque", "0.001", "0", "0")
    got = model.static_forward_kinematics(h, [0.001, 0.0, 0.0])
    assert ref["converged"]
    np.testing.assert_array_equal(got["theta"], ref["theta"])
    np.testing.assert_array_equal(got["tensions"], ref["tensions"])
    assert got["slack"] == ref["slack"] and got["iterations"] == ref["iterations"]


def test_layout_files_and_the_cli_agree(tmp_path, six_file):
    ref = cli("layout", "--layout", str(six_file))
    layout = tj.Layout.load(str(six_file))
    assert layout.radius == ref["radius"]
    np.testing.assert_array_equal(layout.origins, ref["origins"])
    np.testing.assert_array_equal(layout.insertions, ref["insertions"])
    assert tj.Layout.from_json(layout.to_json()) == layout
    assert tj.Layout.from_toml(layout.to_toml()) == layout
    p = tmp_path / "six.json"
    layout.save(str(p))
    assert tj.Layout.load(str(p)) == layout


@pytest.mark.parametrize("scenario", ["sine", "step"])
def test_simulate_equals_the_cli_csv(scenario, tmp_path):
    csv = tmp_path / "run.csv"
    args = ["simulate", "--duration", "0.5", "--t-min", "2", "--csv", str(csv)]
    kw = dict(duration=0.5, t_min=2.0)
    if scenario == "step":
        args += ["--scenario", "step", "--theta", "0.1", "-0.05", "0.02"]
        kw.update(theta=[0.1, -0.05, 0.02])
    else:
        args += ["--axis", "3", "--amplitude", "15", "--frequency", "2"]
        kw.update(axis=3, amplitude=np.radians(15), frequency=2.0)
    cli(*args)
    ref = np.genfromtxt(csv, delimiter=",", names=True)
    got = tj.simulate(tj.Model.prototype(), scenario, **kw)
    assert len(ref) == len(got["time"]) == 501
    # the CSV holds 10 significant digits
    close = dict(rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(got["time"], ref["t"], **close)
    for i in range(3):
        np.testing.assert_allclose(got["theta"][:, i], ref[f"theta{i + 1}"], **close)
        np.testing.assert_allclose(got["theta_ref"][:, i], ref[f"theta_ref{i + 1}"], **close)
        np.testing.assert_allclose(got["omega"][:, i], ref[f"omega_{'xyz'[i]}"], **close)
    for i, c in enumerate("wxyz"):
        np.testing.assert_allclose(got["q"][:, i], ref[f"q_{c}"], **close)
    for n in range(4):
        for key, col in [("t", "t"), ("L", "L"), ("h", "h")]:
            np.testing.assert_allclose(got[key][:, n], ref[f"{col}{n + 1}"], **close)


def random_poses(m: int, seed: int = 3) -> np.ndarray:
    return np.random.default_rng(seed).uniform([-1.2, -1.2, -0.8], [1.2, 1.2, 0.8], size=(m, 3))


@pytest.mark.parametrize(
    "f", [tj.arc_lengths, tj.actuator_positions, tj.moment_arms, tj.tendon_jacobian, tj.singularity_margin,
          tj.force_closure, tj.closure_margin]
)
def test_vectorised_calls_equal_one_at_a_time(f):
    layout = tj.Layout.prototype()
    # more than one chunk of the parallel path
    theta = random_poses(40_000)
    many = f(layout, theta)
    assert many.shape[0] == len(theta)
    for i in range(0, len(theta), 997):
        np.testing.assert_array_equal(many[i], f(layout, theta[i]))
    # the same poses as quaternions
    q = tj.quaternion_from_angles(theta)
    by_q = f(layout, q=q)
    if f is not tj.tendon_jacobian:  # P is defined on the angles, which q gives back to 1e-15
        np.testing.assert_allclose(by_q, many, rtol=1e-12, atol=1e-12)
    # and as rotation matrices: the same matrices the angles give, so the same values, bit for bit
    by_r = f(layout, rotation=tj.rotation_matrix(theta))
    if f is not tj.tendon_jacobian:
        np.testing.assert_array_equal(by_r, many)


@pytest.mark.parametrize("n_tendons", [4, 6])
def test_force_closure_in_lanes_equals_one_at_a_time_and_names_the_first_bad_matrix(n_tendons):
    # force_closure runs 8 poses at a time (statics::force_closure_lanes), and checks rotation
    # matrices there: a count that leaves a short last block, and bad poses in a block of the
    # second chunk, in the last short block, and two in one chunk (the first is named)
    layout = (tj.Layout.prototype() if n_tendons == 4
              else tj.Layout.symmetric(0.0125, 6, np.radians(105), np.radians(40), np.radians(40)))
    theta = random_poses(40_003, seed=11)
    r = tj.rotation_matrix(theta)
    many = tj.force_closure(layout, rotation=r)
    assert many.dtype == bool and 0 < many.sum() < len(many)
    for i in list(range(0, len(theta), 611)) + list(range(len(theta) - 9, len(theta))):
        assert many[i] == tj.force_closure(layout, theta[i]), i
    np.testing.assert_array_equal(tj.force_closure(layout, theta), many)
    for ks in ([20_001], [40_002], [16_390, 16_388], [5, 3]):
        bad = r.copy()
        for k in ks:
            bad[k] *= 1.001
        with pytest.raises(ValueError, match=rf"rotation\[{min(ks)}\] is not a rotation matrix"):
            tj.force_closure(layout, rotation=bad)


def test_rotation_matrices_in_and_out():
    theta = random_poses(2000)
    r = tj.rotation_matrix(theta)
    assert r.shape == (2000, 3, 3) and tj.rotation_matrix(theta[5]).shape == (3, 3)
    np.testing.assert_allclose(r @ r.transpose(0, 2, 1), np.broadcast_to(np.eye(3), r.shape), atol=1e-15)
    np.testing.assert_allclose(tj.rotation_matrix(q=tj.quaternion_from_angles(theta)), r, atol=1e-15)
    # R = Rz(theta2) Ry(theta1) Rx(theta3): a pure theta1 turns about y
    c, s = np.cos(0.3), np.sin(0.3)
    np.testing.assert_allclose(tj.rotation_matrix([0.3, 0.0, 0.0]), [[c, 0, s], [0, 1, 0], [-s, 0, c]], atol=1e-16)
    layout = tj.Layout.prototype()
    bad = r.copy()
    bad[7] *= 1.001
    with pytest.raises(ValueError, match=r"rotation\[7\] is not a rotation matrix: max \|R R\^T - I\| = 2.001e-3 \(at most 1e-9\)"):
        tj.force_closure(layout, rotation=bad)
    mirror = r.copy()
    mirror[3, 0] *= -1.0
    with pytest.raises(ValueError, match=r"rotation\[3\].*det R = -1"):
        tj.arc_lengths(layout, rotation=mirror)
    with pytest.raises(ValueError, match=r"rotation must have shape \(3, 3\) or \(M, 3, 3\)"):
        tj.force_closure(layout, rotation=r.reshape(-1, 9))
    with pytest.raises(ValueError, match="one of the three"):
        tj.force_closure(layout, theta, rotation=r)
    # values that are not finite are named as such, in every pose form, in any chunk
    for k in (2, 1500):
        nan_r = r.copy()
        nan_r[k, 1, 0] = np.nan
        with pytest.raises(ValueError, match=rf"rotation\[{k}, 1, 0\] = NaN is not finite"):
            tj.force_closure(layout, rotation=nan_r)
        inf_q = tj.quaternion_from_angles(theta)
        inf_q[k, 2] = np.inf
        with pytest.raises(ValueError, match=rf"q\[{k}, 2\] = inf is not finite"):
            tj.force_closure(layout, q=inf_q)
    with pytest.raises(ValueError, match=r"q\[1\] is too large to normalise"):
        tj.force_closure(layout, q=[[1.0, 0, 0, 0], [1e200, 0, 0, 0]])
    with pytest.raises(ValueError, match=r"q\[0\] has zero norm"):
        tj.force_closure(layout, q=[0.0, 0, 0, 0])
    # a non-contiguous array is read too (copied), with the same result
    np.testing.assert_array_equal(tj.force_closure(layout, rotation=r[::2]), tj.force_closure(layout, theta[::2]))


def test_vectorised_pretension_and_commands_equal_one_at_a_time():
    layout = tj.Layout.prototype()
    model = tj.Model.prototype()
    theta = random_poses(3000) * 0.4
    assert tj.force_closure(layout, theta).all()
    t = tj.min_pretension(layout, theta, 1.5, [0.0, 0.002, 0.0])
    h = model.open_loop_command(theta, 2.0)
    for i in range(0, len(theta), 101):
        np.testing.assert_array_equal(t[i], tj.min_pretension(layout, theta[i], 1.5, [0.0, 0.002, 0.0]))
        np.testing.assert_array_equal(h[i], model.open_loop_command(theta[i], 2.0))
    np.testing.assert_allclose(tj.angles_from_quaternion(tj.quaternion_from_angles(theta)), theta, atol=1e-14)


def test_simulator_steps_and_simulate_of_the_same_inputs_are_the_same_run():
    model = tj.Model.prototype()
    run = tj.simulate(model, "sine", duration=0.3, t_min=3.0)
    again = tj.simulate(model, None, h=run["h"])
    for key in ["time", "theta", "omega", "q", "t", "L", "h"]:
        np.testing.assert_array_equal(again[key], run[key], err_msg=key)
    assert "theta_ref" not in again
    sim = tj.Simulator(model)
    for k in range(len(run["time"]) - 1):
        sim.step(1e-3, run["h"][k])
        np.testing.assert_array_equal(sim.q, run["q"][k + 1])
    # a torque input changes the run
    pushed = tj.simulate(model, None, h=run["h"], tau_ext=[0.0, 0.01, 0.0])
    assert np.abs(pushed["theta"][-1] - run["theta"][-1]).max() > 1e-3


def test_smooth_simulate_and_the_controllers_run():
    model = tj.Model(tj.Params(rtol=1e-3, atol=1e-5))
    r = tj.simulate(model, "sine", duration=1.0, t_min=5.0, smooth=True, sample=0.01)
    assert r["time"].shape == (101,) and np.abs(r["theta"] - r["theta_ref"]).max() < 0.01
    ol = tj.OpenLoop(2.0)
    c = ol.command(model, [0.1, 0.0, 0.0])
    np.testing.assert_array_equal(c["h"], tj.Model.prototype().open_loop_command([0.1, 0.0, 0.0], 2.0))
    assert min(c["tensions"]) == pytest.approx(2.0)
    lc = tj.LoadCompensation(ol, 0.5)
    assert lc.command(model, [0.1, 0.0, 0.0], c["tensions"])["h"].shape == (4,)
    servo, tracker = tj.VisualServo(), tj.OpticalTracker(seed=4)
    loop = tj.run_visual_servo(model, model, servo, tracker, theta_ref=[0.1, 0.0, 0.05], duration=0.5)
    assert loop["theta"].shape == (500, 3)
    # no latency: the frame of t = 0 is delivered at once, and every sample has a measurement
    assert np.isfinite(loop["theta_meas"]).all() and servo.integral.shape == (4,)


def test_a_smooth_command_computed_once_runs_as_simulate_does():
    model = tj.Model(tj.Params(rtol=1e-3, atol=1e-5))
    r = tj.simulate(model, "sine", duration=0.5, t_min=5.0, smooth=True, sample=0.01)
    cmd = tj.SmoothCommand(model, "sine", duration=0.5, t_min=5.0)
    again = cmd.run(model, sample=0.01)
    for key in ["time", "theta_ref", "theta", "omega", "q", "t", "L", "h"]:
        np.testing.assert_array_equal(again[key], r[key], err_msg=key)
    # the signal passes through the open-loop command at the samples, and between them varies
    # smoothly (one row a time)
    np.testing.assert_allclose(cmd.h(0.25), model.open_loop_command([np.radians(20) * np.sin(np.pi / 4), 0, 0], 5.0),
                               rtol=0, atol=1e-12)
    assert cmd.h([0.0, 0.1, 0.2]).shape == (3, 4)
    # another plant under the same command: a stiffer tendon gives another run
    stiff = tj.Model(tj.Params(rtol=1e-3, atol=1e-5, ea=2 * tj.Params().ea))
    other = cmd.run(stiff, sample=0.01)
    assert np.abs(other["theta"] - again["theta"]).max() > 0
    with pytest.raises(ValueError, match="command drives 4 actuators; the model has 6 tendons"):
        cmd.run(tj.Model(tj.Params(tj.Layout.symmetric(0.0125, 6, np.radians(105), np.radians(40), np.radians(40)))))
    with pytest.raises(ValueError, match=r"t\[1\]"):
        cmd.h([0.0, float("nan")])


def test_bad_input_raises_value_error_with_the_librarys_message():
    layout = tj.Layout.prototype()
    with pytest.raises(ValueError, match=r"O1 \(the origin of tendon 1\) is 0.02.* not on the ball"):
        tj.Layout(0.0125, layout.origins * 2, layout.insertions)
    o = layout.origins.copy()
    o[2, 1] = np.nan
    with pytest.raises(ValueError, match=r"origins\[2, 1\] = NaN is not finite"):
        tj.Layout(0.0125, o, layout.insertions)
    with pytest.raises(ValueError, match="at least 4 tendons"):
        tj.Layout(0.0125, layout.origins[:3], layout.insertions[:3])
    with pytest.raises(ValueError, match=r"theta\[1, 2\] = inf is not finite"):
        tj.force_closure(layout, [[0, 0, 0], [0, 0, np.inf]])
    with pytest.raises(ValueError, match=r"shape \(3,\) or \(M, 3\)"):
        tj.arc_lengths(layout, [1.0, 2.0])
    with pytest.raises(ValueError, match="parameter EA = -1 is invalid"):
        tj.Model(tj.Params(ea=-1.0))
    with pytest.raises(ValueError, match="parameter J_xx"):
        tj.Model(tj.Params(inertia=np.diag([1e-6, 1e-9, 1e-9])))
    with pytest.raises(ValueError, match="no force closure at home"):
        tj.Model(tj.Params(layout=tj.Layout.symmetric(0.0125, 4, np.radians(100), np.radians(39), 0.0)))
    model = tj.Model.prototype()
    with pytest.raises(ValueError, match=r"h must have shape \(4,\)"):
        tj.Simulator(model).step(1e-3, [0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match=r"h\[1\] = NaN is not finite"):
        tj.Simulator(model).step(1e-3, [0.0, np.nan, 0.0, 0.0])
    with pytest.raises(ValueError, match="step size dt = -0.001"):
        tj.Simulator(model).step(-1e-3, [0.0] * 4)
    with pytest.raises(RuntimeError, match="budget of max_steps = 5 internal steps"):
        tj.Simulator(tj.Model(tj.Params(max_steps=5))).step(0.1, [1e-3, 0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="parameter max_steps = 0"):
        tj.Model(tj.Params(max_steps=0))
    assert tj.Params().max_steps == 10_000_000
    with pytest.raises(ValueError, match="Kg = 1.2 is refused"):
        tj.LoadCompensation(tj.OpenLoop(), 1.2)
    with pytest.raises(ValueError, match="pose 1: no force closure"):
        tj.min_pretension(layout, [[0, 0, 0], [0, 0, 1.5]], 1.0)
    with pytest.raises(ValueError, match='scenario = "circle"'):
        tj.simulate(model, "circle")
    with pytest.raises(ValueError, match="must round to"):
        tj.simulate(model, "sine", duration=1e9)
    with pytest.raises(ValueError, match="--grid = 8"):
        tj.optimize_layout(layout, grid=8)
    with pytest.raises(ValueError, match="max tilt"):
        tj.workspace_grid(layout, 11, max_tilt=4.0)
    with pytest.raises(OSError, match="nowhere.toml"):
        tj.Layout.load("/nonexistent/nowhere.toml")
    with pytest.raises(ValueError, match="missing field"):
        tj.Layout.from_toml("radius = 0.0125")
    # every tendon slack and a weightless link: no unique equilibrium (with the link's weight, the
    # solver settles to where it has fallen until two tendons hold it: tests/statics.rs)
    weightless = tj.Model(tj.Params(gravity=[0.0, 0.0, 0.0]))
    with pytest.raises(RuntimeError, match="not stable|did not converge"):
        weightless.static_forward_kinematics([-0.004, -0.004, -0.004, -0.004])


def test_objects_pickle_to_equal_objects():
    layout = tj.Layout.symmetric(0.0125, 5, np.radians(110), np.radians(45), np.radians(30))
    assert pickle.loads(pickle.dumps(layout)) == layout
    params = tj.Params(layout=layout, ea=5000.0, mu_static=0.3, mu_kinetic=0.2, method="rodas4")
    assert pickle.loads(pickle.dumps(params)) == params
    model = pickle.loads(pickle.dumps(tj.Model(params)))
    assert model.params == params
    mc = tj.SensitivityMonteCarlo(tj.Model.prototype(), 1e-3, duration=0.2)
    a, b = mc.sample([1, 2]), pickle.loads(pickle.dumps(mc)).sample([1, 2])
    np.testing.assert_array_equal(a["max_error_rad"], b["max_error_rad"])
    bounds = tj.TensionBounds(1.0, 50.0, [0.0, 0.001, 0.0], link_mass=0.01, com=[0.03, 0, 0], gravity=[-9.81, 0, 0])
    g1 = tj.workspace_grid(layout, 11, tension_bounds=bounds)
    g2 = tj.workspace_grid(layout, 11, tension_bounds=pickle.loads(pickle.dumps(bounds)))
    np.testing.assert_array_equal(g1["connected"], g2["connected"])


def test_analyses_return_arrays_a_user_can_plot():
    layout = tj.Layout.prototype()
    g = tj.workspace_grid(layout, 21)
    assert g["feasible"].shape == (21, 21, 21) and g["connected"].sum() <= g["feasible"].sum()
    assert g["volumes"]["home_feasible"] and 0 < g["volumes"]["connected_fraction"] < 1
    m = tj.tilt_maps(layout, [(-0.1, 0.1), (0.2, 0.4)], cells=15, rolls_per_band=3)
    assert m["values"].shape == (2, 15, 15) and np.nanmax(m["values"]) == 1.0
    assert 0.5 < tj.tilt_cone(layout, 0.2, roll_samples=3, azimuths=12, tilt_step=0.02) < 1.5
    p, se = tj.workspace_fraction_monte_carlo(layout, 20_000, seed=2)
    assert 0.1 < p < 0.4 and se < 0.01
    e = tj.evaluate_layout(layout, grid=15)
    assert 0 < e["objective"] < 1
    r = tj.optimize_layout(layout, generations=2, population=2, grid=11)
    assert r["history"].shape == (2,) and isinstance(r["best"], tj.Layout)
    s = tj.sensitivity(tj.Model.prototype(), 1e-3, duration=0.3, directions=3, refine=0)
    assert len(s["points"]) == 8 and s["points"][s["worst"]]["max_error_rad"] > 0


def _interrupt_after(seconds: float) -> threading.Timer:
    timer = threading.Timer(seconds, lambda: os.kill(os.getpid(), signal.SIGINT))
    timer.start()
    return timer


@pytest.mark.parametrize("call", ["simulate", "optimize", "poses"])
def test_long_calls_stop_on_ctrl_c(call):
    model = tj.Model.prototype()
    layout = tj.Layout.prototype()
    work = {
        # each of these takes far longer than the 0.3 s after which SIGINT arrives
        "simulate": lambda: tj.simulate(model, "sine", duration=2000.0, t_min=5.0),
        "optimize": lambda: tj.optimize_layout(layout, generations=100_000, population=64, grid=41),
        "poses": lambda: [tj.closure_margin(layout, random_poses(3_000_000)) for _ in range(20)],
    }[call]
    start = time.perf_counter()
    timer = _interrupt_after(0.3)
    try:
        with pytest.raises(KeyboardInterrupt):
            work()
    finally:
        timer.cancel()
    # promptly: the work stops at its next check, well within a second of the signal
    assert time.perf_counter() - start < 5.0


def test_the_gil_is_released_during_a_long_call():
    model = tj.Model.prototype()
    ticks = 0
    running = threading.Event()
    done = threading.Event()

    def count():
        nonlocal ticks
        running.set()
        while not done.is_set():
            ticks += 1
            time.sleep(0.001)

    thread = threading.Thread(target=count)
    thread.start()
    running.wait()
    before = ticks
    start = time.perf_counter()
    tj.simulate(model, "sine", duration=60.0, t_min=5.0)
    elapsed = time.perf_counter() - start
    during = ticks - before
    done.set()
    thread.join()
    # a thread that sleeps 1 ms between ticks ticks hundreds of times in the call's 0.3-1 s; with
    # the GIL held by the call it could not tick at all
    assert elapsed > 0.1 and during > 0.2 * elapsed / 0.002, (during, elapsed)


def test_the_stubs_declare_every_public_name():
    import ast
    import tendon_joint._native as native

    # the installed package ships its stubs (and py.typed)
    stub = Path(tj.__file__).with_name("_native.pyi")
    assert stub.is_file() and stub.with_name("py.typed").is_file()
    tree = ast.parse(stub.read_text())
    declared = {x.name: x for x in tree.body if isinstance(x, (ast.FunctionDef, ast.ClassDef))}
    public = {k for k in dir(native) if not k.startswith("_")}
    assert public - set(declared) == set(), "not in _native.pyi"
    for name, node in declared.items():
        if isinstance(node, ast.ClassDef) and hasattr(native, name):
            members = {y.name for y in node.body if isinstance(y, ast.FunctionDef)}
            members |= {y.target.id for y in node.body if isinstance(y, ast.AnnAssign)}
            missing = {k for k in dir(getattr(native, name)) if not k.startswith("_")} - members
            assert missing == set(), f"{name}: {missing} not in _native.pyi"
