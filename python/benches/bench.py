"""Benchmarks of the Python package against the library's own (prints JSON).

* Force closure (eq. 8) over 1,000,000 poses called from Python, against the Rust criterion bench
  `cargo bench --bench core -- "force closure"` (4096 precomputed rotations, one core, one pose at
  a time, and 8 at a time through `statics::force_closure_lanes`, the kernel the package calls): its
  rates are read from criterion's estimates under $CARGO_TARGET_DIR/criterion when present. Measured on one
  core (RAYON_NUM_THREADS=1, like the criterion bench) from rotation matrices (the bench's own
  input), quaternions and angles, and on all cores.
* `simulate` of the paper's sine (theta1 = 20 deg sin(2 pi 0.5 t), 10 s, t_min = 5 N, rtol 1e-3,
  atol 1e-5: the scenario of `tendon-joint bench`), the smooth command sampled every 10 ms and the
  command held over 1 ms steps, against `tendon-joint bench --json` run here (its `wall_s` and
  `held_1ms.wall_s`). The CLI times the integrator under a command computed before; the same work
  from Python is `SmoothCommand.run` and `simulate(model, h=...)`, which the ratios compare. The
  whole `simulate` calls, which compute the command too, are reported beside them.

* `--dask N`: the layout-error Monte Carlo of tendon_joint.sweep over N seeds (1 mm, 2 s runs) on
  a LocalCluster of 1 and then 2 single-threaded worker processes on loopback: wall times and the
  speed-up of 2 workers over 1 (cluster start-up excluded, the nominal run's broadcast included).

Run: .venv/bin/python python/benches/bench.py [--cli PATH] [--repeat 9] [--dask 200]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

POSES = 1_000_000


def best(f, repeat: int) -> float:
    walls = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        walls.append(time.perf_counter() - t0)
    return min(walls)


def median(f, repeat: int) -> float:
    walls = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        walls.append(time.perf_counter() - t0)
    return float(np.median(walls))


def closure_rates(repeat: int) -> dict:
    """Poses per second of force_closure over 1M poses in this process."""
    import tendon_joint as tj

    layout = tj.Layout.prototype()
    rng = np.random.default_rng(0)
    theta = rng.uniform([-1.05, -1.05, -0.7], [1.05, 1.05, 0.7], size=(POSES, 3))
    q = tj.quaternion_from_angles(theta)
    r = tj.rotation_matrix(theta)
    tj.force_closure(layout, q=q)  # warm up (thread pool, pages)
    return {
        "from_rotation_per_s": POSES / best(lambda: tj.force_closure(layout, rotation=r), repeat),
        "from_q_per_s": POSES / best(lambda: tj.force_closure(layout, q=q), repeat),
        "from_theta_per_s": POSES / best(lambda: tj.force_closure(layout, theta), repeat),
    }


def criterion_rate(bench: str = "4096 poses, one core") -> float | None:
    target = Path(os.environ.get("CARGO_TARGET_DIR", Path.home() / ".cache/tendon-joint/target"))
    est = target / "criterion" / "force closure (eq. 8)" / bench / "new" / "estimates.json"
    if not est.is_file():
        return None
    ns = json.loads(est.read_text())["mean"]["point_estimate"]
    return 4096 / (ns * 1e-9)


def simulate_walls(repeat: int) -> dict:
    import tendon_joint as tj

    model = tj.Model(tj.Params(rtol=1e-3, atol=1e-5))
    smooth = lambda: tj.simulate(model, "sine", duration=10.0, t_min=5.0, smooth=True, sample=0.01)
    held = lambda: tj.simulate(model, "sine", duration=10.0, t_min=5.0)
    # the work `tendon-joint bench` times: the integrator under a command computed before
    command = tj.SmoothCommand(model, "sine", duration=10.0, t_min=5.0)
    h = held()["h"]
    smooth_only = lambda: command.run(model, sample=0.01)
    held_only = lambda: tj.simulate(model, h=h)
    smooth()
    return {
        "smooth_wall_s": median(smooth, repeat),
        "held_1ms_wall_s": median(held, repeat),
        "smooth_command_given_wall_s": median(smooth_only, repeat),
        "held_1ms_command_given_wall_s": median(held_only, repeat),
    }


def dask_speedup(seeds: int) -> dict:
    """Wall time of the sweep on 1 and on 2 worker processes, each the median of 3."""
    from distributed import Client

    import tendon_joint as tj
    from tendon_joint.sweep import local_cluster, monte_carlo

    mc = tj.SensitivityMonteCarlo(tj.Model.prototype(), 1e-3, duration=2.0)
    out: dict = {"seeds": seeds, "duration_s": 2.0, "error_m": 1e-3}
    results = {}
    for n in (1, 2):
        with local_cluster(n_workers=n) as cluster, Client(cluster) as client:
            client.wait_for_workers(n, timeout=60)
            monte_carlo(client, mc, range(2 * n))  # warm the workers (import, first run)
            walls = []
            for _ in range(3):
                t0 = time.perf_counter()
                results[n] = monte_carlo(client, mc, range(seeds), batch=10)
                walls.append(time.perf_counter() - t0)
        out[f"workers_{n}_wall_s"] = float(np.median(walls))
    out["speedup_2_over_1"] = out["workers_1_wall_s"] / out["workers_2_wall_s"]
    out["bit_identical"] = all(results[1][k].tobytes() == results[2][k].tobytes() for k in results[1])
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=9)
    ap.add_argument("--cli", default=None, help="tendon-joint binary (default: $CARGO_TARGET_DIR/release)")
    ap.add_argument("--dask", type=int, default=0, metavar="N", help="also time the Dask sweep over N seeds")
    ap.add_argument("--child", choices=["closure"], help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.child == "closure":
        print(json.dumps(closure_rates(a.repeat)))
        return
    one = subprocess.run(
        [sys.executable, __file__, "--child", "closure", "--repeat", str(a.repeat)],
        # one core for the library, and none for numpy's OpenBLAS threads, which otherwise spin
        # beside it after numpy's own work
        env={**os.environ, "RAYON_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"},
        check=True, capture_output=True, text=True,
    )
    one_core = json.loads(one.stdout)
    all_cores = closure_rates(a.repeat)
    crit = criterion_rate()
    lanes = criterion_rate("4096 poses, one core, 8 at a time")
    out: dict = {
        "force_closure": {
            "poses": POSES,
            "one_core": one_core,
            "all_cores": all_cores,
            "criterion_one_core_per_s": crit,
            "criterion_one_core_8_at_a_time_per_s": lanes,
        }
    }
    if crit:
        # the criterion bench's own form: rotation matrices computed before
        out["force_closure"]["ratio_one_core_from_rotation"] = one_core["from_rotation_per_s"] / crit
        out["force_closure"]["ratio_one_core_from_q"] = one_core["from_q_per_s"] / crit
        out["force_closure"]["ratio_one_core_from_theta"] = one_core["from_theta_per_s"] / crit
        out["force_closure"]["ratio_all_cores_from_theta"] = all_cores["from_theta_per_s"] / crit
        out["force_closure"]["ratio_all_cores_from_rotation"] = all_cores["from_rotation_per_s"] / crit
    if lanes:
        # the kernel the package calls, in cache (4096 poses), against 1M streamed and checked
        out["force_closure"]["ratio_one_core_from_rotation_vs_8_at_a_time"] = one_core["from_rotation_per_s"] / lanes
    sim = simulate_walls(a.repeat)
    out["simulate"] = sim
    target = Path(os.environ.get("CARGO_TARGET_DIR", Path.home() / ".cache/tendon-joint/target"))
    cli = Path(a.cli) if a.cli else target / "release" / "tendon-joint"
    if cli.is_file():
        b = json.loads(subprocess.run([str(cli), "bench", "--json", "--repeat", str(a.repeat)],
                                      check=True, capture_output=True, text=True).stdout)
        sim["cli_bench_wall_s"] = b["wall_s"]
        sim["cli_bench_held_1ms_wall_s"] = b["held_1ms"]["wall_s"]
        # the same work: the run under a given command, against the CLI's timed part
        sim["ratio_smooth"] = sim["smooth_command_given_wall_s"] / b["wall_s"]
        sim["ratio_held_1ms"] = sim["held_1ms_command_given_wall_s"] / b["held_1ms"]["wall_s"]
        # the whole call, computing the command (10,001 open-loop commands) included
        sim["ratio_smooth_with_command"] = sim["smooth_wall_s"] / b["wall_s"]
        sim["ratio_held_1ms_with_command"] = sim["held_1ms_wall_s"] / b["held_1ms"]["wall_s"]
    if a.dask:
        out["dask"] = dask_speedup(a.dask)
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
