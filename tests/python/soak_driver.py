"""The soak's driver: TendonJoint.fmu in drive mode under fmpy, stepped by its own doStep loop at
1 kHz in real time (the FMU's `realtime` parameter paces each doStep to the wall clock).

    soak_driver.py --connect tcp/127.0.0.1:PORT --config client.json5 --seconds 600

It commands a slow antagonistic sine (1 mm, 0.5 Hz: at most 3.2 mm/s, far inside the rig's
position and rate limits) and runs until SIGTERM / SIGINT or --seconds (a bounded count of steps).
On exit it prints one JSON line: the steps (= commands published on cmd/tendon, seq 0..steps-1),
the steps after which rig_alive was false, the largest meas_age and the worst lateness of a step
against the wall clock."""

from __future__ import annotations

import argparse
import json
import math
import signal
import sys
import time

from conftest import Plant

DT = 1e-3
AMPLITUDE = 1e-3  # m
FREQUENCY = 0.5  # Hz


def command(t: float) -> dict[str, float]:
    s = AMPLITUDE * math.sin(2 * math.pi * FREQUENCY * t)
    c = AMPLITUDE * (math.cos(2 * math.pi * FREQUENCY * t) - 1.0)
    return {"h1": s, "h2": c, "h3": -s, "h4": -c}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--connect", required=True)
    ap.add_argument("--config", default="")
    ap.add_argument("--seconds", type=float, required=True, help="upper bound of the run (wall clock)")
    ap.add_argument("--version", default="2.0", choices=["2.0", "3.0"])
    args = ap.parse_args(argv)

    stop = {"flag": False}

    def on_signal(signum, frame):
        stop["flag"] = True

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)

    plant = Plant(args.version, name="soak-driver")
    plant.init(zenoh_mode="drive", zenoh_connect=args.connect, zenoh_config=args.config, realtime=True,
               rig_timeout=5.0)
    print("driver ready", flush=True)
    steps = 0
    not_alive = 0
    max_age = 0.0
    worst_late = 0.0
    started = time.monotonic()
    n_max = int(args.seconds / DT)
    while steps < n_max and not stop["flag"]:
        plant.set(**command(plant.time))
        plant.step(DT)
        steps += 1
        late = time.monotonic() - started - steps * DT
        worst_late = max(worst_late, late)
        if steps % 10 == 0:
            age = plant.get("meas_age")[0]
            max_age = max(max_age, age)
            if not plant.get_bool("rig_alive")[0]:
                not_alive += 10
    plant.fmu.terminate()
    plant.free()
    print(json.dumps({"steps": steps, "wall_s": time.monotonic() - started, "rig_not_alive_steps": not_alive,
                      "max_meas_age": max_age, "worst_lateness_s": worst_late}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
