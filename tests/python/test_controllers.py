"""The controller and sensor FMUs (TendonJointController, TendonJointServo,
OpticalTracker), FMI 2.0 and 3.0 co-simulation, through fmpy: validation, capability flags,
closed loops with the plant against the library's own loops, and bad values rejected by name."""

from __future__ import annotations

import math

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

import cosim
from conftest import DIST, Plant, fmu_path, read_library_reference

MODELS = ["TendonJointController", "TendonJointServo", "OpticalTracker"]


@pytest.mark.parametrize("model", MODELS)
def test_validates_and_declares_its_capabilities(version, model):
    path = str(fmu_path(version, model))
    assert validate_fmu(path) == []
    md = read_model_description(path)
    assert md.modelName == model
    assert md.modelExchange is None
    cs = md.coSimulation
    assert cs.modelIdentifier == model
    assert cs.canGetAndSetFMUstate is False
    assert cs.canSerializeFMUstate is False
    plant = read_model_description(str(fmu_path(version)))
    assert md.guid != plant.guid


@pytest.mark.parametrize("model", MODELS)
def test_fmu_state_is_refused_as_declared(version, model):
    f = Plant(version, name="c", model=model)
    try:
        f.init()
        with pytest.raises(Exception):
            f.get_state()
        assert "does not support FMU state" in f.errors(), f.messages
    finally:
        f.free()


def test_controller_and_plant_agree_with_the_library_open_loop(version):
    """Controller -> plant for 2 s of the paper sine equals the library's scenario run."""
    ol = cosim.open_loop(version, 2.0)
    ref = read_library_reference()
    n = len(ol)
    assert n == 2000
    np.testing.assert_allclose(ol[:, 0], ref["time"][:n], atol=1e-12)
    for j, name in enumerate(["theta1", "theta2", "theta3"]):
        np.testing.assert_allclose(ol[:, 1 + j], ref[name][:n], rtol=0, atol=1e-9)
    for j, name in enumerate(["t1", "t2", "t3", "t4"]):
        np.testing.assert_allclose(ol[:, 4 + j], ref[name][:n], rtol=1e-9, atol=1e-9)
    inputs = np.genfromtxt(DIST / "paper_sine_inputs.csv", delimiter=",", names=True)
    for j in range(4):
        np.testing.assert_allclose(ol[:, 8 + j], inputs[f"h{j + 1}"][:n], rtol=0, atol=1e-12)
    # and the joint really moved: about 20 deg amplitude
    assert ol[:, 1].max() > math.radians(15)


def test_servo_tracker_and_plant_agree_with_the_library_visual_servo(version):
    """Tracker -> servo -> plant for 2 s equals control::run_visual_servo (dist/servo_loop_library.csv)."""
    sv = cosim.servo_loop(version, 2.0)
    lib = np.genfromtxt(DIST / "servo_loop_library.csv", delimiter=",", names=True)
    n = len(sv)
    assert n == len(lib) == 2000
    for j in range(3):
        np.testing.assert_allclose(sv[:, 1 + j], lib[f"theta{j + 1}"], rtol=0, atol=1e-9)
    for j in range(4):
        np.testing.assert_allclose(sv[:, 4 + j], lib[f"h{j + 1}"], rtol=0, atol=1e-12)
    # the servo corrects: its command differs from the open-loop command
    ol = cosim.open_loop(version, 2.0)
    assert np.abs(sv[:, 4:8] - ol[:, 8:12]).max() > 1e-6
    # the tracker adds noise, and is held between frames (20 Hz at 1 ms steps)
    meas = sv[:, 8:11]
    assert np.abs(meas[1:] - meas[:-1]).max() > 0
    changes = np.count_nonzero(np.any(meas[1:] != meas[:-1], axis=1))
    assert 35 <= changes <= 40, changes


# The tracker latency of dist/servo_loop_latency_library.csv (written by `cargo xtask dist`).
LATENCY = 0.02


def test_servo_with_tracker_latency_agrees_with_the_library(version):
    """With a 20 ms tracker latency, tracker -> servo -> plant with tracker.t_capture -> servo.t_meas
    equals control::run_visual_servo (dist/servo_loop_latency_library.csv); without that wire the
    servo samples on its own clock and the loop differs."""
    path = DIST / "servo_loop_latency_library.csv"
    if not path.is_file():
        pytest.fail(f"{path} is missing: run `cargo xtask dist`")
    lib = np.genfromtxt(path, delimiter=",", names=True)
    sv = cosim.servo_loop(version, 2.0, latency=LATENCY)
    n = len(sv)
    assert n == len(lib) == 2000
    for j in range(3):
        np.testing.assert_allclose(sv[:, 1 + j], lib[f"theta{j + 1}"], rtol=0, atol=1e-9)
    for j in range(4):
        np.testing.assert_allclose(sv[:, 4 + j], lib[f"h{j + 1}"], rtol=0, atol=1e-12)
    # the frames show the pose LATENCY earlier: the first arrives at t = LATENCY, captured at 0;
    # before it, t_capture is one frame period (50 ms) before the start time
    t, t_capture = sv[:, 0], sv[:, 11]
    first = np.argmax(t_capture >= 0.0)
    assert abs(t[first] - LATENCY) < 1e-9
    assert np.all(t_capture[:first] == -0.05)
    assert np.all(np.abs(sv[:first, 8:11]) == 0.0)
    assert np.all(t_capture <= t - LATENCY + 1e-9)
    # the latency matters, and the old wiring (no t_meas) is a different loop
    no_latency = np.genfromtxt(DIST / "servo_loop_library.csv", delimiter=",", names=True)
    assert np.abs(lib["theta1"] - no_latency["theta1"]).max() > 1e-4
    old = cosim.servo_loop(version, 2.0, latency=LATENCY, t_meas=False)
    assert np.abs(old[:, 1] - lib["theta1"]).max() > 1e-4


def test_tracker_seed_changes_the_noise(version):
    a = cosim.servo_loop(version, 0.2, seed=0.0)
    b = cosim.servo_loop(version, 0.2, seed=1.0)
    assert np.abs(a[:, 8:11] - b[:, 8:11]).max() > 1e-6
    c = cosim.servo_loop(version, 0.2, seed=0.0)
    assert np.array_equal(a, c)


def test_load_compensation_changes_the_command(version):
    """Kg > 0 feeds the plant's tensions back (eq. 11); Kg = 0 is the plain open loop."""
    off = cosim.open_loop(version, 0.05, dt=2.5e-4, kg=0.0)
    on = cosim.open_loop(version, 0.05, dt=2.5e-4, kg=0.3)
    assert np.abs(on[:, 8:12] - off[:, 8:12]).max() > 1e-7
    assert np.all(np.isfinite(on))


@pytest.mark.parametrize(
    "model, values, name",
    [
        ("TendonJointController", {"theta_ref2": float("nan")}, "theta_ref2"),
        ("TendonJointController", {"t_obs3": -1.0}, "t_obs3"),
        ("TendonJointServo", {"theta_meas1": float("inf")}, "theta_meas1"),
        ("OpticalTracker", {"q_x": float("nan")}, "q_x"),
    ],
)
def test_bad_inputs_are_rejected_naming_the_variable(version, model, values, name):
    f = Plant(version, name="c", model=model)
    try:
        f.init()
        f.messages.clear()
        with pytest.raises(Exception):
            f.set(**values)
        assert name in f.errors(), f.messages
    finally:
        f.free()


def test_zero_quaternion_is_rejected_naming_the_inputs(version):
    f = Plant(version, name="c", model="OpticalTracker")
    try:
        f.init()
        f.set(q_w=0.0, q_x=0.0, q_y=0.0, q_z=0.0)
        f.messages.clear()
        with pytest.raises(Exception):
            f.get("theta_meas1")
        assert "q_w" in f.errors(), f.messages
    finally:
        f.free()


@pytest.mark.parametrize(
    "model, values, name",
    [
        ("TendonJointController", {"Kg": 1.0}, "Kg"),
        ("TendonJointController", {"t_min": -1.0}, "t_min"),
        ("TendonJointServo", {"sample_period": 0.0}, "sample_period"),
        ("OpticalTracker", {"seed": 0.5}, "seed"),
        ("OpticalTracker", {"rate": 0.0}, "rate"),
    ],
)
def test_bad_parameters_are_rejected_naming_the_parameter(version, model, values, name):
    f = Plant(version, name="c", model=model)
    try:
        f.enter_init()
        f.messages.clear()
        with pytest.raises(Exception):
            f.set(**values)
            f.exit_init()
        assert name in f.errors(), f.messages
    finally:
        f.free()
