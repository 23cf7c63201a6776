"""Run: .venv/bin/python examples/fmu_budget.py (after cargo xtask dist).

Wall time of a doStep that uses the default work budget (max_steps = 1e5) and is refused:
the fuzzer's slow input (h4 = 0.1591 m, one 5.89 s step from rest), through fmpy."""
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "python"))
from conftest import Plant
from fmpy.fmi1 import FMICallException
out = {}
for version in ["2.0", "3.0"]:
    walls = []
    for _ in range(5):
        p = Plant(version, logging_on=True).init(h4=0.1591)
        t = time.perf_counter()
        try:
            p.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=5.8912)
            refused = False
        except FMICallException:
            refused = True
        walls.append(time.perf_counter() - t)
        msg = [m for s, _, m in p.messages if s >= 3][-1] if refused else ""
        p.free()
    out[version] = {"refused": refused, "wall_s_min": min(walls), "wall_s_max": max(walls), "message": msg}
print(json.dumps(out, indent=1))
