"""The calibrated twin on the paper's sine (docs/calibration.md): a virtual rig runs a hidden truth
(`rig --truth TRUTH --rate 1000`, no friction), Python drives it with 4 s of the paper's open-loop
sine, and `tendon-joint twin` shadows it with the FMU's nominal parameters, with `--params RIG`
and with `--params TRUTH` (the floor), each without and with the paper's tracker noise (`--seed
3`). The calibrated twin and the floor's shadow the same rig session side by side (the same
commands, samples, noise and span), so that their ratio is not the difference between two live
sessions; the nominal twin runs a session of its own. Prints the twin's residual, RMS per angle,
in deg, and the calibrated twin's against the floor's. A measurement script, not a test:

    .venv/bin/python tests/python/calibrated_twin.py truth.toml rig.toml
"""

from __future__ import annotations

import math
import sys

from test_zenoh import twin_against_rig, twins_against_rig


def rms_deg(summary: dict) -> list[float]:
    return [round(math.degrees(a["rms"]), 3) for a in summary["residual"]]


def main() -> None:
    truth, rig = sys.argv[1], sys.argv[2]
    rig_args = ["--truth", truth, "--seed", "3"]
    for noise in (True, False):
        label = "noise" if noise else "no noise"
        nominal = twin_against_rig(rig_args, seconds=4.0, noise=noise)
        print(f"{label} nominal: {rms_deg(nominal)} deg RMS", flush=True)
        calibrated, floor = twins_against_rig(rig_args, [("--params", rig), ("--params", truth)], seconds=4.0,
                                              noise=noise)
        print(f"{label} calibrated: {rms_deg(calibrated)} deg RMS", flush=True)
        print(f"{label} truth: {rms_deg(floor)} deg RMS", flush=True)
        ratio = [round(c["rms"] / f["rms"], 3) for c, f in zip(calibrated["residual"], floor["residual"])]
        print(f"{label} calibrated / truth: {ratio}", flush=True)


if __name__ == "__main__":
    main()
