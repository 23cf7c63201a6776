"""A short co-simulation master for the FMUs of dist/, through fmpy.

Two loops, both at a fixed communication step `dt`, every FMU stepped from t to t + dt with its
inputs held:

* open loop:  TendonJointController -> TendonJoint
      theta_ref(t) -> controller.theta_ref1..3;  controller.h1..4 -> plant.h1..4
      (with load compensation, Kg > 0: plant.t1..4 of the previous step -> controller.t_obs1..4)
* visual servo:  TendonJoint -> OpticalTracker -> TendonJointServo -> TendonJoint
      plant.q_w..q_z -> tracker.q_w..q_z;  tracker.theta_meas1..3 -> servo.theta_meas1..3;
      tracker.t_capture -> servo.t_meas;  theta_ref(t) -> servo.theta_ref1..3;
      servo.h1..4 -> plant.h1..4
      (the t_capture -> t_meas wire makes the servo update once per new frame against the reference
      at the frame's capture time, the library's loop for any tracker latency; without it the servo
      samples on its own clock, the same loop only for latency 0)

At each communication point the master sets inputs and reads outputs in data-flow order (the
plant's orientation does not depend on its inputs at the same instant, so there is no algebraic
loop), records the plant's outputs, then steps every FMU. This is the order of the library's own
loops (`tendon_joint::scenario::run`, `tendon_joint::control::run_visual_servo`), which the tests
compare with (dist/paper_sine_library.csv, dist/servo_loop_library.csv,
dist/servo_loop_latency_library.csv).

Run directly for a quick look:  .venv/bin/python tests/python/cosim.py [2.0|3.0]
"""

from __future__ import annotations

import math
import sys

import numpy as np

from conftest import Plant

THETA_REF = ["theta_ref1", "theta_ref2", "theta_ref3"]
THETA_MEAS = ["theta_meas1", "theta_meas2", "theta_meas3"]
H = ["h1", "h2", "h3", "h4"]
T = ["t1", "t2", "t3", "t4"]
Q = ["q_w", "q_x", "q_y", "q_z"]
THETA = ["theta1", "theta2", "theta3"]


def paper_sine(t: float) -> list[float]:
    """The paper's open-loop sine (tendon_joint::scenario::Scenario::paper_sine): theta1 = 20 deg
    sin(2 pi 0.5 t)."""
    return [math.radians(20.0) * math.sin(2.0 * math.pi * 0.5 * t), 0.0, 0.0]


def _init(fmus: list[Plant], params: dict[Plant, dict[str, float]]):
    for f in fmus:
        f.enter_init()
        if params.get(f):
            f.set(**params[f])
        f.exit_init()


def open_loop(version: str, duration: float, dt: float = 1e-3, reference=paper_sine,
              t_min: float = 5.0, kg: float = 0.0) -> np.ndarray:
    """Controller + plant. Rows: t, theta1..3, t1..4, h1..4 (the plant's outputs after its inputs
    are set at t)."""
    plant = Plant(version, name="plant")
    ctrl = Plant(version, name="controller", model="TendonJointController")
    rows = []
    try:
        _init([plant, ctrl], {ctrl: {"t_min": t_min, "Kg": kg}})
        t_obs = [0.0] * 4
        for k in range(round(duration / dt)):
            t = k * dt
            ctrl.set(**dict(zip(THETA_REF, reference(t))))
            if kg > 0.0:
                ctrl.set(**dict(zip(["t_obs1", "t_obs2", "t_obs3", "t_obs4"], t_obs)))
            h = ctrl.get(*H)
            plant.set(**dict(zip(H, h)))
            out = plant.get(*THETA, *T)
            t_obs = out[3:]
            rows.append([t, *out, *h])
            for f in (plant, ctrl):
                f.step(dt)
    finally:
        plant.free()
        ctrl.free()
    return np.array(rows)


def servo_loop(version: str, duration: float, dt: float = 1e-3, reference=paper_sine,
               seed: float = 0.0, latency: float = 0.0, t_meas: bool = True) -> np.ndarray:
    """Tracker (with this latency, s) + servo + plant. `t_meas`: wire tracker.t_capture ->
    servo.t_meas (False: the servo on its own clock). Rows: t, theta1..3, h1..4, theta_meas1..3,
    t_capture."""
    plant = Plant(version, name="plant")
    tracker = Plant(version, name="tracker", model="OpticalTracker")
    servo = Plant(version, name="servo", model="TendonJointServo")
    rows = []
    try:
        _init([plant, tracker, servo], {tracker: {"seed": seed, "latency": latency}})
        for k in range(round(duration / dt)):
            t = k * dt
            tracker.set(**dict(zip(Q, plant.get(*Q))))
            *meas, t_capture = tracker.get(*THETA_MEAS, "t_capture")
            servo.set(**dict(zip(THETA_REF, reference(t))), **dict(zip(THETA_MEAS, meas)))
            if t_meas:
                servo.set(t_meas=t_capture)
            h = servo.get(*H)
            plant.set(**dict(zip(H, h)))
            rows.append([t, *plant.get(*THETA), *h, *meas, t_capture])
            for f in (plant, tracker, servo):
                f.step(dt)
    finally:
        for f in (plant, tracker, servo):
            f.free()
    return np.array(rows)


if __name__ == "__main__":
    v = sys.argv[1] if len(sys.argv) > 1 else "2.0"
    ol = open_loop(v, 1.0)
    sv = servo_loop(v, 1.0)
    print(f"open loop, t = 1 s: theta1 = {math.degrees(ol[-1, 1]):.3f} deg "
          f"(reference {math.degrees(paper_sine(ol[-1, 0])[0]):.3f} deg)")
    print(f"servo loop, t = 1 s: theta1 = {math.degrees(sv[-1, 1]):.3f} deg")
