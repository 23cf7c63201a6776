"""The calibrated twin on the paper's sine (docs/calibration.md): a virtual rig runs a hidden truth
(`rig --truth TRUTH --rate 1000`, no friction), Python drives it with 4 s of the paper's open-loop
sine, and `tendon-joint twin` shadows it with the FMU's nominal parameters, with `--params RIG`
and with `--params TRUTH` (the floor), each without and with the paper's tracker noise (`--seed
3`, the same noise in each run). Prints the twin's residual, RMS per angle, in deg. A measurement
script, not a test:

    .venv/bin/python tests/python/calibrated_twin.py truth.toml rig.toml
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time

import zenoh

from conftest import fmu_path
from test_zenoh import DT, endpoint, pace, session, sine
from zenoh_util import RIG_BIN, Rig, free_port, keys, put

K = keys()


def shadow(rig_args: list[str], twin_args: list[str], seconds: float = 4.0) -> dict:
    """The twin's summary after shadowing `seconds` of the paper's sine on a rig with `rig_args`."""
    port = free_port()
    u = sine(int(seconds * 1000))
    with Rig("--listen", endpoint(port), "--rate", "1000", "--mu-s", "0", "--mu-k", "0", *rig_args, duration=40):
        twin = subprocess.Popen([str(RIG_BIN), "twin", "--fmu", str(fmu_path("2.0")), "--connect", endpoint(port),
                                 "--duration", str(seconds + 1.5), "--json", *twin_args],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        s = session(connect=[endpoint(port)])
        try:
            time.sleep(1.0)  # the twin's session opens
            pub = s.declare_publisher(K["cmd"], congestion_control=zenoh.CongestionControl.BLOCK)
            pace(len(u), DT,
                 lambda k: put(pub, {"seq": k, "t": k * DT, "h": [float(u[f"h{j}"][k]) for j in range(1, 5)]}))
            out, err = twin.communicate(timeout=40)
        finally:
            s.close()
    if twin.returncode != 0:
        raise SystemExit(f"twin failed: {err[-2000:]}")
    return json.loads(out)


def main() -> None:
    truth, rig = sys.argv[1], sys.argv[2]
    for noise in ([], ["--no-tracker-noise"]):
        for label, params in (("nominal", []), ("calibrated", ["--params", rig]), ("truth", ["--params", truth])):
            summary = shadow(["--truth", truth, "--seed", "3", *noise], params)
            rms = [round(math.degrees(a["rms"]), 3) for a in summary["residual"]]
            print(f"{'no noise' if noise else 'noise'} {label}: {rms} deg RMS", flush=True)


if __name__ == "__main__":
    main()
