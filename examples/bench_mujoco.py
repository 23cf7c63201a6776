"""The library against MuJoCo on the bench scenario, in one run: realtime factors at equal accuracy.

    .venv/bin/python examples/bench_mujoco.py [--bin target/release/tendon-joint] [--repeat 5]

The scenario is `tendon-joint bench`'s: the paper's open-loop sine (theta1 = 20 deg sin(pi t), 10 s,
t_min = 5 N), as a command held over 1 ms steps (the FMU's case) and as a smooth command. MuJoCo
runs the joint as `tendon-joint export mjcf` writes it (ball joint, four spatial tendons wrapped
on the sphere, the same stiffness, damping, inertia and gravity; RK4), natively through
`mujoco.rollout`, so no Python runs per step. For each case the script finds the largest MuJoCo
step (a divisor of 1 ms) whose largest angle error, against MuJoCo's own solution at a 1e-5 s
step, is at most 1e-6 rad, times it (median of --repeat), and prints both realtime factors and
their ratio as JSON. The library is measured the same way: `tendon-joint bench --json --only CASE`
at the loosest tolerance of a ladder (rtol 1e-1 down to 1e-5, atol = rtol / 100 as in `bench`'s
default) whose largest angle error against its own 1e-12 reference is at most 1e-6 rad, run in
the same process (`--library-rtol R` fixes it instead; 1e-3 is `bench`'s default).

In the smooth case MuJoCo's control is held over each of its steps (it has no other), sampled at
the step's midpoint, which keeps the sampling error second order in the step.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np
import tendon_joint as tj
from mujoco import rollout

ROOT = Path(__file__).resolve().parents[1]
TARGET = Path(os.environ.get("CARGO_TARGET_DIR", Path.home() / ".cache/tendon-joint/target"))
DURATION = 10.0
HOLD = 1e-3
T_MIN = 5.0
TOLERANCE = 1e-6  # rad, the accuracy
REFERENCE_STEP = 1e-5
# divisors of 1 ms, largest first: MuJoCo RK4 is unstable on the fastest tendon mode above ~8e-4 s
STEPS = [1e-3, 5e-4, 2.5e-4, 2e-4, 1.25e-4, 1e-4, 5e-5, 4e-5, 2.5e-5, 2e-5]
# the library's tolerances, loosest first (atol = rtol / 100)
RTOLS = [1e-1, 1e-2, 3e-3, 1e-3, 1e-4, 1e-5]


def controls(case: str, dt: float, held: np.ndarray, smooth: tj.SmoothCommand) -> np.ndarray:
    """MuJoCo's ctrl for each of its steps over the run, (1, nstep, 4)."""
    n = round(DURATION / dt)
    if case == "held":
        sub = round(HOLD / dt)
        return np.repeat(held[:-1], sub, axis=0)[None, :n]
    return smooth.h((np.arange(n) + 0.5) * dt)[None]


def run(m: mujoco.MjModel, dt: float, ctrl: np.ndarray) -> tuple[np.ndarray, float]:
    """theta (rad) every 1 ms from rest at home, and the rollout's wall time (s)."""
    m.opt.timestep = dt
    d = mujoco.MjData(m)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    x0 = np.empty(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, d, x0, spec)
    t0 = time.perf_counter()
    state, _ = rollout.rollout(m, d, x0[None], ctrl)
    wall = time.perf_counter() - t0
    sub = round(HOLD / dt)
    # FULLPHYSICS = [time, qpos (4), qvel (3), ...]; the state after steps sub, 2 sub, ...
    q = state[0, sub - 1 :: sub, 1:5]
    return tj.angles_from_quaternion(q), wall


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bin", default=str(TARGET / "release" / "tendon-joint"))
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--library-rtol", type=float, default=None,
                    help="the library's rtol (atol = rtol / 100) instead of the loosest within 1e-6 rad")
    args = ap.parse_args()
    if args.repeat < 1:
        sys.exit("--repeat must be at least 1")

    with tempfile.TemporaryDirectory() as tmp:
        xml = Path(tmp) / "joint.xml"
        subprocess.run([args.bin, "export", "mjcf", "--out", str(xml)], check=True, capture_output=True)
        m = mujoco.MjModel.from_xml_path(str(xml))
    model = tj.Model.prototype()
    held = tj.simulate(model, "sine", t_min=T_MIN, dt=HOLD, duration=DURATION)["h"]
    smooth = tj.SmoothCommand(model, "sine", t_min=T_MIN, dt=HOLD, duration=DURATION)

    out: dict = {"scenario": "paper open-loop sine, 10 s, t_min = 5 N", "tolerance_rad": TOLERANCE,
                 "mujoco_version": mujoco.__version__, "reference_step_s": REFERENCE_STEP, "mujoco": {}}
    for case in ["held", "smooth"]:
        ref, _ = run(m, REFERENCE_STEP, controls(case, REFERENCE_STEP, held, smooth))
        tried = []
        best = None
        for dt in STEPS:
            theta, _ = run(m, dt, controls(case, dt, held, smooth))
            err = float(np.abs(theta - ref).max()) if np.isfinite(theta).all() else float("inf")
            tried.append({"step_s": dt, "max_angle_error_rad": err})
            if err <= TOLERANCE:
                best = dt
                break
        if best is None:
            sys.exit(f"{case}: no MuJoCo step down to {STEPS[-1]} s reached {TOLERANCE} rad: {tried}")
        ctrl = controls(case, best, held, smooth)
        walls = sorted(run(m, best, ctrl)[1] for _ in range(args.repeat))
        wall = walls[len(walls) // 2]
        out["mujoco"][case] = {"step_s": best, "tried": tried, "wall_s": wall,
                               "realtime_factor": DURATION / wall}

    def bench(case: str, rtol: float) -> dict:
        cmd = [args.bin, "bench", "--json", "--repeat", str(args.repeat), "--only", case,
               "--rtol", str(rtol), "--atol", str(rtol / 100)]
        b = json.loads(subprocess.run(cmd, check=True, capture_output=True, text=True).stdout)
        r = b["held_1ms"] if case == "held" else b
        return {"rtol": rtol, "realtime_factor": r["realtime_factor"],
                "max_angle_error_rad": r["max_angle_error_rad"]}

    lib = {}
    for case in ["held", "smooth"]:
        tried = []
        for rtol in [args.library_rtol] if args.library_rtol else RTOLS:
            r = bench(case, rtol)
            tried.append(r)
            if args.library_rtol or r["max_angle_error_rad"] <= TOLERANCE:
                break
        else:
            sys.exit(f"{case}: no library tolerance down to {RTOLS[-1]} reached {TOLERANCE} rad: {tried}")
        lib[case] = {**tried[-1], "tried": tried}
    out["library"] = lib
    out["ratio"] = {case: lib[case]["realtime_factor"] / out["mujoco"][case]["realtime_factor"]
                    for case in ["held", "smooth"]}
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
