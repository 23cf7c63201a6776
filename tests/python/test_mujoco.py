"""The joint as a MuJoCo model (`tendon-joint export mjcf`), checked by MuJoCo itself (the `mujoco`
package): it loads; its tendon lengths, tendon Jacobian and tensions are the library's over
1,000 random poses; and its dynamics on the paper's sine agree with the library's (the
`tendon_joint` package, at rtol 1e-10), within the tolerances docs/mujoco.md states and for the
reasons it gives: MuJoCo's constant tendon stiffness, and its fixed step across the kink of a
tendon going slack."""

from __future__ import annotations

import json

import mujoco
import numpy as np
import pytest
import tendon_joint as tj
from zenoh_util import cli

N_POSES = 1000
HOLD = 1e-3  # the FMU's step: h held over 1 ms


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    out = tmp_path_factory.mktemp("mjcf") / "joint.xml"
    r = cli("--json", "export", "mjcf", "--out", str(out))
    assert r.returncode == 0, r.stderr
    return out, json.loads(r.stdout)


def load(path) -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(path))


def reference() -> tj.Model:
    return tj.Model(tj.Params.prototype().replace(rtol=1e-10, atol=1e-12))


def random_quaternions(n: int, seed: int) -> np.ndarray:
    q = np.random.default_rng(seed).normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return q


def test_it_loads_with_a_ball_joint_four_tendons_and_four_actuators(exported):
    path, out = exported
    m = load(path)
    assert (m.njnt, m.nq, m.nv) == (1, 4, 3)
    assert m.jnt_type[0] == mujoco.mjtJoint.mjJNT_BALL
    assert (m.ntendon, m.nu) == (4, 4)
    names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, i) for i in range(m.nu)]
    assert names == ["h1", "h2", "h3", "h4"]
    p = tj.Params.prototype()
    l0 = tj.Model.prototype().rest_lengths
    assert out["stiffness"] == pytest.approx(list(p.ea / (p.l_route + l0)), rel=1e-15)
    assert np.array_equal(m.opt.gravity, p.gravity)
    assert m.dof_damping == pytest.approx(list(p.damping), rel=1e-15)
    # the stiffness is the one thing MuJoCo says otherwise, and the file says so
    assert any(d.startswith("stiffness: constant") for d in out["differences"])
    assert "stiffness: constant" in path.read_text()


def test_its_tendon_lengths_jacobian_and_tensions_are_the_librarys_over_random_poses(exported):
    path, out = exported
    m = load(path)
    d = mujoco.MjData(m)
    layout = tj.Layout.prototype()
    l0 = tj.Model.prototype().rest_lengths
    k = np.array(out["stiffness"])
    qs = random_quaternions(N_POSES, seed=7)
    lib_l = tj.arc_lengths(layout, q=qs)
    lib_a = tj.moment_arms(layout, q=qs)
    rot = tj.rotation_matrix(q=qs)
    rng = np.random.default_rng(8)
    worst_l = worst_j = worst_t = 0.0
    for i, q in enumerate(qs):
        # actuator positions about the inextensible ones, some tendons taut and some slack
        h = l0 - lib_l[i] + rng.uniform(-2e-4, 4e-4, size=4)
        d.qpos[:] = q
        d.ctrl[:] = h
        mujoco.mj_forward(m, d)
        worst_l = max(worst_l, np.abs(d.ten_length - lib_l[i]).max())
        assert np.array_equal(d.sensordata[:4], d.ten_length)
        # dL/dt = -dh/dt = -A^T omega_F, and MuJoCo's ball qvel is omega in M: J = -A^T R
        worst_j = max(worst_j, np.abs(d.ten_J.reshape(4, 3) + lib_a[i].T @ rot[i]).max())
        # the actuator force is -t_n = -k max(0, h - (L0 - L)): unilateral, from the library's L
        t = k * np.maximum(0.0, h - (l0 - lib_l[i]))
        worst_t = max(worst_t, np.abs(-d.actuator_force - t).max())
    print(f"\nover {N_POSES} poses: |L - L_lib| <= {worst_l:.2e} m, |J + A^T R| <= {worst_j:.2e} m, "
          f"|t - t_lib| <= {worst_t:.2e} N")
    assert worst_l <= 1e-9
    assert worst_j <= 1e-9
    assert worst_t <= 1e-9 * k.max()


def run_mujoco(path, h: np.ndarray, timestep: float, stiffness_per_hold: bool) -> np.ndarray:
    """theta (rad) at every hold of MuJoCo's run from rest at home, h[k] held over the k-th 1 ms;
    with stiffness_per_hold, the actuators' constants are set each hold to the model's
    k_n = EA / (L_route + L0_n - h_n)."""
    m = load(path)
    m.opt.timestep = timestep
    d = mujoco.MjData(m)
    sub = round(HOLD / timestep)
    p = tj.Params.prototype()
    l0 = tj.Model.prototype().rest_lengths
    theta = [tj.angles_from_quaternion(d.qpos.copy())]
    for row in h[:-1]:
        if stiffness_per_hold:
            k = p.ea / (p.l_route + l0 - row)
            m.actuator_gainprm[:, 0] = -k
            m.actuator_biasprm[:, 0] = k * l0
            m.actuator_biasprm[:, 1] = -k
        d.ctrl[:] = row
        for _ in range(sub):
            mujoco.mj_step(m, d)
        theta.append(tj.angles_from_quaternion(d.qpos.copy()))
    return np.array(theta)


def test_its_dynamics_on_the_paper_sine_agree_and_the_difference_is_the_constant_stiffness(exported):
    path, _ = exported
    lib = tj.simulate(reference(), "sine", t_min=5.0, dt=HOLD, duration=10.0)
    as_exported = np.abs(run_mujoco(path, lib["h"], 1e-4, False) - lib["theta"]).max()
    matched = np.abs(run_mujoco(path, lib["h"], 1e-4, True) - lib["theta"]).max()
    print(f"\npaper's sine, MuJoCo RK4 at 1e-4 s: as exported {as_exported:.3e} rad, "
          f"with the model's stiffness per hold {matched:.3e} rad")
    # docs/mujoco.md: as exported within 1e-3 rad (0.06 deg of a 20 deg sine) ...
    assert as_exported <= 1e-3
    # ... and with the model's stiffness MuJoCo is the library's model: inertia, damping,
    # gravity, the gyroscopic term and the tendons' torques agree to within RK4's error
    assert matched <= 1e-8
    assert matched <= as_exported / 1000


def test_through_slack_tendons_it_converges_at_its_fixed_steps_order(exported):
    path, _ = exported
    # without pretension the command is the inextensible one: some tendon is slack at every pose
    lib = tj.simulate(reference(), "sine", t_min=0.0, dt=HOLD, duration=10.0)
    assert (lib["t"] == 0.0).any(axis=1).mean() > 0.9
    coarse = np.abs(run_mujoco(path, lib["h"], 1e-4, True) - lib["theta"]).max()
    fine = np.abs(run_mujoco(path, lib["h"], 2.5e-5, True) - lib["theta"]).max()
    print(f"\nsine without pretension, MuJoCo RK4 with the model's stiffness: {coarse:.3e} rad at "
          f"1e-4 s, {fine:.3e} rad at 2.5e-5 s")
    assert coarse <= 1e-6
    # RK4 crosses the kink of max(0, s) without locating it: at least first order, not fourth
    assert fine <= coarse / 4


def test_a_params_file_with_offsets_and_friction_exports_its_own_geometry(tmp_path):
    truth = tmp_path / "truth.json"
    r = cli("truth", "--seed", "3", "--out", str(truth))
    assert r.returncode == 0, r.stderr
    out = tmp_path / "truth.xml"
    r = cli("--json", "--params", str(truth), "export", "mjcf", "--out", str(out))
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    params = tj.Params.from_json(truth.read_text())
    model = tj.Model(params)
    # the actuator offsets are folded into the rest lengths, as the model folds them
    assert summary["rest_lengths"] == pytest.approx(list(model.rest_lengths), rel=1e-15)
    assert any(d.startswith("friction: left out") for d in summary["differences"])
    m = load(out)
    d = mujoco.MjData(m)
    qs = random_quaternions(200, seed=9)
    lib = tj.arc_lengths(params.layout, q=qs)
    worst = 0.0
    for q, want in zip(qs, lib):
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        mujoco.mj_tendon(m, d)
        worst = max(worst, np.abs(d.ten_length - want).max())
    assert worst <= 1e-9


def test_what_mujoco_cannot_hold_is_an_error_that_names_the_parameter(tmp_path):
    params = tmp_path / "aniso.json"
    params.write_text(tj.Params.prototype().replace(damping=[2e-3, 2e-3, 4e-3]).to_json())
    out = tmp_path / "never.xml"
    r = cli("--params", str(params), "export", "mjcf", "--out", str(out))
    assert r.returncode != 0
    assert "damping" in r.stderr, r.stderr
    assert not out.exists()
    r = cli("export", "mjcf", "--timestep", "nan", "--out", str(out))
    assert r.returncode != 0 and "timestep" in r.stderr, r.stderr


def test_it_can_be_included_in_a_robot_and_attached_to_its_link(exported, tmp_path):
    path, _ = exported
    robot = tmp_path / "robot.xml"
    robot.write_text(f"""<mujoco model="robot">
  <include file="{path}"/>
  <worldbody><body name="arm" pos="0 0 0.5"><joint type="hinge"/><geom type="box" size="0.05 0.05 0.05"/></body></worldbody>
</mujoco>""")
    m = load(robot)
    assert (m.ntendon, m.nu) == (4, 4)
    spec = mujoco.MjSpec.from_string("""<mujoco><worldbody><body name="arm" pos="0 0 1">
  <joint type="hinge" axis="1 0 0"/><geom type="box" size=".05 .05 .05"/><site name="mount" pos="0 0 .1"/>
</body></worldbody></mujoco>""")
    spec.site("mount").attach_body(mujoco.MjSpec.from_file(str(path)).body("socket"), "wrist_", "")
    m = spec.compile()
    names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, i) for i in range(m.nu)]
    assert names == ["wrist_h1", "wrist_h2", "wrist_h3", "wrist_h4"]
    # on a turned parent the tendon lengths are still the arcs of the ball's own orientation
    d = mujoco.MjData(m)
    q = random_quaternions(1, seed=11)[0]
    d.qpos[0] = 0.7  # the arm's hinge
    d.qpos[1:5] = q
    mujoco.mj_forward(m, d)
    want = tj.arc_lengths(tj.Layout.prototype(), q=q)
    assert np.abs(d.ten_length - want).max() <= 1e-9
