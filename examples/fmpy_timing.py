"""Wall time of fmpy simulating the default experiment of both FMUs (run: .venv/bin/python examples/fmpy_timing.py after cargo xtask dist)."""
import time, sys
from fmpy import simulate_fmu
for v in ("2.0", "3.0"):
    for ft in ("CoSimulation", "ModelExchange"):
        best = 1e9
        for _ in range(3):
            t0 = time.perf_counter(); simulate_fmu(f"dist/{v}/TendonJoint.fmu", fmi_type=ft); best = min(best, time.perf_counter() - t0)
        print(f"FMI {v} {ft}: default experiment (0..10 s, step 1e-3) {best:.3f} s wall (best of 3)")
