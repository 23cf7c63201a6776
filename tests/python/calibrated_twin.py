"""The calibrated twin on the paper's sine (docs/calibration.md): a virtual rig runs a hidden truth
(`rig --truth TRUTH --rate 1000`, no friction), Python drives it with 4 s of the paper's open-loop
sine, and `tendon-joint twin` shadows it with the FMU's nominal parameters, with `--params RIG`
and with `--params TRUTH` (the floor), each without and with the paper's tracker noise (`--seed
3`, the same noise in each run). Prints the twin's residual, RMS per angle, in deg. A measurement
script, not a test:

    .venv/bin/python tests/python/calibrated_twin.py truth.toml rig.toml
"""

from __future__ import annotations

import math
import sys

from test_zenoh import twin_against_rig


def main() -> None:
    truth, rig = sys.argv[1], sys.argv[2]
    for noise in (True, False):
        for label, params in (("nominal", ()), ("calibrated", ("--params", rig)), ("truth", ("--params", truth))):
            summary = twin_against_rig(["--truth", truth, "--seed", "3"], seconds=4.0, twin_args=params, noise=noise)
            rms = [round(math.degrees(a["rms"]), 3) for a in summary["residual"]]
            print(f"{'noise' if noise else 'no noise'} {label}: {rms} deg RMS", flush=True)


if __name__ == "__main__":
    main()
