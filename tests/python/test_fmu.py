"""The TendonJoint FMUs (FMI 2.0 and 3.0) through fmpy: their variables, units, state, errors and results."""

from __future__ import annotations

import ctypes
import math
import threading
from pathlib import Path

import numpy as np
import pytest
from fmpy import instantiate_fmu, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from conftest import OUTPUTS, Plant, fmu_path, read_inputs, read_library_reference, staircase, unzipped

STEP = 1e-3


def home_pretension() -> dict[str, float]:
    """The open-loop command at home (t = 0 of the paper sine): every tendon under pretension."""
    row = read_inputs()[0]
    return {f"h{n}": float(row[f"h{n}"]) for n in range(1, 5)}


# ------------------------------------------------------------------ validation and the default experiment


def test_validate_fmu_reports_no_problem(version):
    assert validate_fmu(str(fmu_path(version))) == []


@pytest.mark.parametrize("model", ["TendonJoint", "TendonJointController", "TendonJointServo", "OpticalTracker"])
def test_fmi3_units_resolve_through_declared_types_as_fmi2_declares_them(model):
    """FMI 3.0 gives a Float64's unit, display unit and nominal by declaredType (a Float64Type of
    TypeDefinitions); fmpy resolves every one to what the FMI 2.0 description writes on the variable."""
    md2 = read_model_description(str(fmu_path("2.0", model)))
    md3 = read_model_description(str(fmu_path("3.0", model)))
    fmi2 = {v.name: v for v in md2.modelVariables}
    with_unit = 0
    for v in md3.modelVariables:
        if v.type != "Float64":
            continue
        expected = fmi2[v.name]
        t = v.declaredType
        resolved = (v.unit or (t.unit if t else None), v.displayUnit or (t.displayUnit if t else None),
                    v.nominal or (t.nominal if t else None))
        nominal = lambda x: None if x is None else float(x)
        assert (resolved[0], resolved[1], nominal(resolved[2])) == (
            expected.unit, expected.displayUnit, nominal(expected.nominal)), v.name
        if expected.unit is not None:
            assert t is not None and t.unit == expected.unit, v.name
            with_unit += 1
    assert with_unit > 0


def test_fmu_holds_both_interfaces_and_true_capabilities(version):
    md = read_model_description(str(fmu_path(version)))
    assert md.coSimulation is not None and md.modelExchange is not None
    for i in (md.coSimulation, md.modelExchange):
        assert i.canGetAndSetFMUstate and i.canSerializeFMUstate
    assert md.coSimulation.canHandleVariableCommunicationStepSize
    de = md.defaultExperiment
    assert (float(de.startTime), float(de.stopTime), float(de.stepSize)) == (0.0, 10.0, 1e-3)
    names = {v.name for v in md.modelVariables}
    for n in OUTPUTS + ["h1", "h4", "tau_ext_z", "r", "O4_z", "I1_x", "EA", "gyroscopic", "omega_z_0"]:
        assert n in names
    assert len(md.derivatives) == 7


@pytest.mark.parametrize("fmi_type", ["CoSimulation", "ModelExchange"])
def test_default_experiment_without_inputs_stays_at_home(version, fmi_type):
    r = simulate_fmu(str(fmu_path(version)), fmi_type=fmi_type, output_interval=STEP)
    assert r["time"][-1] == pytest.approx(10.0)
    assert len(r) == 10001
    # no input, start values: all tendons at zero stretch, gravity along the link: at rest at home
    for n in ("theta1", "theta2", "theta3", "omega_x", "t1"):
        assert np.all(np.abs(r[n]) < 1e-9), n
    assert np.all(r["q_w"] == 1.0)


def test_default_experiment_with_sine_inputs_matches_the_library(version):
    inputs = read_inputs()
    ref = read_library_reference()
    r = simulate_fmu(str(fmu_path(version)), fmi_type="CoSimulation", input=inputs, output_interval=STEP)
    assert len(r) == len(ref) == 10001
    np.testing.assert_allclose(r["time"], ref["time"], atol=1e-9)
    # the joint follows the 20 deg sine (open loop, so not exactly) ...
    assert np.max(np.abs(r["theta1"])) == pytest.approx(math.radians(20), rel=0.2)
    # ... and the FMU agrees with the library called directly on the same held inputs
    for n in ("theta1", "theta2", "theta3"):
        assert np.max(np.abs(r[n] - ref[n])) < 1e-6, n
    # (tensions: fmpy samples the outputs right after doStep, before it sets the next input, so its
    # tensions are those of the previous command; the exact comparison is the next test)
    assert np.all(r["t1"] >= 0.0)


def test_outputs_after_setting_the_inputs_equal_the_library_samples(version):
    """Set h_k, read the outputs, step: exactly the library's scenario loop."""
    inputs = read_inputs()
    ref = read_library_reference()
    p = Plant(version).init()
    worst = {n: 0.0 for n in ("theta1", "theta2", "theta3", "t1", "t2", "t3", "t4")}
    for k in range(2000):
        p.set(**{f"h{j}": float(inputs[k][f"h{j}"]) for j in range(1, 5)})
        got = dict(zip(worst, p.get(*worst)))
        for n in worst:
            worst[n] = max(worst[n], abs(got[n] - ref[n][k]))
        p.step(STEP)
    p.free()
    for n, w in worst.items():
        assert w < 1e-9, (n, w)


@pytest.mark.parametrize("fmi_type", ["CoSimulation", "ModelExchange"])
def test_default_experiment_with_held_sine_inputs_matches_the_library(version, fmi_type):
    """The whole default experiment, inputs held between samples; model exchange through CVODE."""
    ref = read_library_reference()
    r = simulate_fmu(str(fmu_path(version)), fmi_type=fmi_type, input=staircase(read_inputs()),
                     output_interval=STEP, relative_tolerance=1e-7, record_events=False)
    assert len(r) == len(ref)
    for n in ("theta1", "theta2", "theta3"):
        assert np.max(np.abs(r[n] - ref[n])) < 1e-6, n


def test_model_exchange_matches_co_simulation(version):
    """Released from theta1 = 0.2 rad with the home pretension held: an oscillation in which tendons
    go slack and taut (event indicators). CVODE (model exchange) against the FMU's own integrator."""
    start = dict(home_pretension(), theta1_0=0.2, theta3_0=-0.05)
    kw = dict(start_values=start, output_interval=STEP, stop_time=2.0, record_events=False)
    cs = simulate_fmu(str(fmu_path(version)), fmi_type="CoSimulation",
                      **dict(kw, start_values=dict(start, rtol=1e-7, atol=1e-9)))
    me = simulate_fmu(str(fmu_path(version)), fmi_type="ModelExchange", solver="CVode",
                      relative_tolerance=1e-9, **kw)
    assert len(cs) == len(me)
    assert np.max(np.abs(cs["theta1"])) > 0.05  # something happens
    # within the integrators' tolerances (CS rtol 1e-7, CVODE 1e-9), relative to each signal's range
    for n in ("theta1", "theta2", "theta3", "omega_x", "omega_y", "omega_z", "t1", "t2", "t3", "t4"):
        scale = max(1.0, float(np.max(np.abs(cs[n]))))
        assert np.max(np.abs(cs[n] - me[n])) < 1e-5 * scale, n


def test_how_a_run_is_cut_into_steps_changes_nothing_beyond_tolerance(version):
    start = dict(home_pretension(), theta1_0=0.2)
    results = []
    for dt in (1e-5, 1e-3, 0.1):
        p = Plant(version).init(**start)
        n = round(0.2 / dt)
        for _ in range(n):
            p.step(dt)
        results.append(p.get("theta1", "theta2", "theta3", "omega_y"))
        p.free()
    for r in results[1:]:
        np.testing.assert_allclose(r, results[0], atol=1e-6)


# ------------------------------------------------------------------ FMU state


def run_steps(p: Plant, n: int, sine: bool = True) -> list[list[float]]:
    inputs = read_inputs()
    out = []
    for _ in range(n):
        k = round(p.time / STEP)
        if sine:
            row = inputs[k]
            p.set(**{f"h{j}": float(row[f"h{j}"]) for j in range(1, 5)})
        p.step(STEP)
        out.append(p.get(*OUTPUTS))
    return out


def test_rollback_gives_the_same_outputs_bit_for_bit(version):
    p = Plant(version).init(**home_pretension())
    run_steps(p, 300)
    s = p.get_state()
    t = p.time
    first = run_steps(p, 200)
    p.set_state(s)
    p.time = t
    second = run_steps(p, 200)
    assert first == second  # exact float equality
    assert first[-1] != first[0]
    p.free_state(s)
    p.free()


def test_serialize_and_deserialize_into_a_fresh_instance_continues_identically(version):
    a = Plant(version, name="a").init(**home_pretension())
    run_steps(a, 250)
    blob = a.serialize(a.get_state())
    t = a.time
    expected = run_steps(a, 250)

    b = Plant(version, name="b").init()
    sb = b.deserialize(blob)
    b.set_state(sb)
    b.time = t
    assert run_steps(b, 250) == expected
    a.free()
    b.free()


def test_corrupted_truncated_and_foreign_buffers_are_rejected(version):
    p = Plant(version).init(**home_pretension())
    run_steps(p, 10)
    blob = p.serialize(p.get_state())
    before = p.get(*OUTPUTS)
    bad = [
        blob[: len(blob) // 2],  # truncated
        blob[:-1],
        blob + b"\0",
        bytes(len(blob)),  # zeros
        b"\x89PNG\r\n\x1a\n" + blob[8:],  # foreign magic
        blob[:40] + bytes([blob[40] ^ 0x10]) + blob[41:],  # one bit flipped
    ]
    for b in bad:
        p.messages.clear()
        with pytest.raises(FMICallException):
            p.deserialize(b)
        assert "refused" in p.errors(), p.messages
    # a state of the other FMI version is foreign too: a well-formed buffer of another kind of
    # instance is refused already when deserialized, as setting it would be
    other = Plant("3.0" if version == "2.0" else "2.0").init()
    ob = other.serialize(other.get_state())
    p.messages.clear()
    with pytest.raises(FMICallException):
        p.deserialize(ob)
    assert "FMI" in p.errors() and "refused" in p.errors(), p.messages
    # the process and the instance survive, untouched
    assert p.get(*OUTPUTS) == before
    run_steps(p, 5)
    other.free()
    p.free()


# ------------------------------------------------------------------ bad values, wrong states


def test_nan_and_infinite_inputs_are_rejected_naming_the_variable(version):
    p = Plant(version).init()
    for name, value in [("h2", float("nan")), ("tau_ext_y", float("inf")), ("h4", -float("inf"))]:
        p.messages.clear()
        with pytest.raises(FMICallException):
            p.set(**{name: value})
        assert name in p.errors(), p.messages
    # not stored: the instance continues with the old values
    assert p.get("h2") == [0.0]
    p.step(STEP)
    p.free()


def test_input_leaving_no_free_tendon_length_is_rejected(version):
    p = Plant(version).init()
    with pytest.raises(FMICallException):
        p.set(h3=10.0)  # 10 m pull: longer than the whole tendon
    assert "h3" in p.errors()
    p.free()


@pytest.mark.parametrize(
    "name,value,expect",
    [("EA", 0.0, "EA"), ("r", -0.01, "r"), ("O1_y", 0.02, "O1"), ("J_yy", -1.0, "J_yy"), ("rtol", 0.5, "rtol"),
     ("mu_k", 0.2, "mu_s"),  # mu_k above the default mu_s = 0
     ("reg_base_z", 4.0, "reg_base_x/y/z")],  # a rotation vector beyond pi rad
)
def test_refused_parameters_fail_loudly_naming_the_parameter(version, name, value, expect):
    p = Plant(version)
    p.enter_init()
    try:
        p.set(**{name: value})
        p.fmu.exitInitializationMode()
    except FMICallException:
        pass
    else:
        pytest.fail(f"{name} = {value} was accepted")
    assert expect in p.errors(), p.messages
    p.free()


def test_simulate_fmu_raises_on_a_bad_parameter_and_the_process_survives(version):
    # fmpy's simulate_fmu does not free the instance it made when it raises: given one, the test
    # frees it (so that the memory checks see only what the FMU loses)
    unzipdir = unzipped(version)
    md = read_model_description(unzipdir)
    fmu = instantiate_fmu(unzipdir, md, fmi_type="CoSimulation")
    try:
        with pytest.raises(Exception, match="Set(Real|Float64)"):
            simulate_fmu(unzipdir, start_values={"EA": -5.0}, stop_time=0.01, fmu_instance=fmu)
    finally:
        fmu.freeInstance()
    r = simulate_fmu(str(fmu_path(version)), stop_time=0.01)
    assert r["time"][-1] == pytest.approx(0.01)


def test_a_do_step_past_the_work_budget_is_refused_and_shorter_steps_go_on(version):
    # a 0.1 s step of a 1 mm pull needs about 360 internal steps, and at most 26 in each 1 ms step
    # (the default tolerance): with max_steps = 40 it is refused by name, at the time it was asked
    # from; the same 0.1 s in 1 ms steps then runs
    p = Plant(version, logging_on=True).init(max_steps=40.0, h1=1e-3)
    theta0 = p.get("theta1")
    with pytest.raises(FMICallException):
        p.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.1)
    assert "max_steps = 40" in p.errors(), p.messages
    assert p.get("theta1") == theta0
    for _ in range(100):
        p.step(1e-3)
    assert p.get("theta1") != theta0
    p.free()


def test_calls_in_the_wrong_state_return_an_error(version):
    p = Plant(version)
    with pytest.raises(FMICallException):
        p.step(STEP)  # before initialization
    assert "not allowed" in p.errors()
    with pytest.raises(FMICallException):
        p.fmu.exitInitializationMode()  # without enterInitializationMode
    p.init()
    p.messages.clear()
    with pytest.raises(FMICallException):
        p.set(EA=5000.0)  # a fixed parameter after initialization
    assert "EA" in p.errors()
    with pytest.raises(FMICallException):
        p.fmu.doStep(currentCommunicationPoint=5.0, communicationStepSize=STEP)  # wrong time
    with pytest.raises(FMICallException):
        p.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=-1.0)
    p.step(STEP)  # still usable
    p.fmu.terminate()
    with pytest.raises(FMICallException):
        p.step(STEP)  # after terminate
    p.free()


def test_model_exchange_functions_check_lengths_and_states(version):
    p = Plant(version, kind="ME").init(**home_pretension())
    x = (ctypes.c_double * 6)()
    with pytest.raises(FMICallException):
        p.fmu.getContinuousStates(x, 6)  # wrong length
    assert "7" in p.errors()
    x = (ctypes.c_double * 7)()
    p.fmu.getContinuousStates(x, 7)
    assert list(x)[:4] == [1.0, 0.0, 0.0, 0.0]
    x[4] = float("nan")
    with pytest.raises(FMICallException):
        p.fmu.setContinuousStates(x, 7)
    assert "omega_x" in p.errors()
    p.free()


# ------------------------------------------------------------------ concurrency and lifetime


def simulate_instance(version: str, theta1_0: float, results: dict, key):
    p = Plant(version, name=f"i{key}")
    p.init(**home_pretension(), theta1_0=theta1_0)
    out = []
    for _ in range(1500):
        p.step(STEP)
        out.append(p.get("theta1", "theta2", "t1"))
    results[key] = out
    p.free()


def test_eight_instances_in_parallel_threads_match_sequential(version):
    angles = [0.02 * (k + 1) for k in range(8)]
    sequential: dict = {}
    for k, a in enumerate(angles):
        simulate_instance(version, a, sequential, k)
    parallel: dict = {}
    threads = [threading.Thread(target=simulate_instance, args=(version, a, parallel, k)) for k, a in enumerate(angles)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert sorted(parallel) == list(range(8))
    for k in range(8):
        assert parallel[k] == sequential[k], k
    assert sequential[0] != sequential[7]


def rss_bytes() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * 4096


class _Mallinfo2(ctypes.Structure):
    _fields_ = [(n, ctypes.c_size_t) for n in
                ("arena", "ordblks", "smblks", "hblks", "hblkhd", "usmblks", "fsmblks", "uordblks", "fordblks",
                 "keepcost")]


def malloc_in_use() -> int:
    libc = ctypes.CDLL(None)
    libc.mallinfo2.restype = _Mallinfo2
    m = libc.mallinfo2()
    return m.uordblks + m.hblkhd


def test_two_hundred_instantiate_free_cycles_leak_nothing(version):
    p = Plant(version)  # loads the library once; cycles reuse it
    p.fmu.fmi2FreeInstance(p.fmu.component) if version == "2.0" else p.fmu.fmi3FreeInstance(p.fmu.component)
    p.freed_by_the_test()

    def cycle():
        if version == "2.0":
            p.fmu.instantiate(callbacks=p._callbacks)
        else:
            p.fmu.instantiate(logMessage=p._log3)
        p.time = 0.0
        p.init(**home_pretension(), theta1_0=0.1)
        for _ in range(5):
            p.step(STEP)
        s = p.get_state()
        blob = p.serialize(s)
        p.free_state(s)
        s2 = p.deserialize(blob)
        p.set_state(s2)
        p.free_state(s2)
        p.get_state()  # left for freeInstance to free (FMI: it frees all the instance allocated)
        p.fmu.terminate()
        if version == "2.0":
            p.fmu.fmi2FreeInstance(p.fmu.component)
        else:
            p.fmu.fmi3FreeInstance(p.fmu.component)

    for _ in range(30):  # warm up allocator and Python caches
        cycle()
    rss0, heap0 = rss_bytes(), malloc_in_use()
    for _ in range(200):
        cycle()
    rss1, heap1 = rss_bytes(), malloc_in_use()
    # one leaked instance (values, model, state buffers) is several kB: 200 would be > 400 kB, and
    # 200 states left unfreed about 120 kB
    assert heap1 - heap0 < 64 * 1024, (heap0, heap1)
    # under AddressSanitizer (scripts/memcheck.sh) freed memory waits in its quarantine, so the
    # resident size grows without a leak; LeakSanitizer checks the leaks there
    if "libasan" not in Path("/proc/self/maps").read_text():
        assert rss1 - rss0 < 1024 * 1024, (rss0, rss1)
    p.fmu.freeLibrary()


# ------------------------------------------------------------------ container


def test_fmpy_container_fmu_holding_the_plant_runs(tmp_path):
    from fmpy.container_fmu.cli import create_container_fmu
    from fmpy.container_fmu.config import Component, Configuration
    from fmpy.model_description import CoSimulation, DefaultExperiment, ModelDescription, ModelVariable

    plant_path = fmu_path("3.0")
    plant_md = read_model_description(str(plant_path))
    pv = {v.name: v for v in plant_md.modelVariables}

    def var(name, causality):
        if causality == "input":
            return ModelVariable(type="Float64", variability="continuous", causality="input", name=name, start="0")
        return ModelVariable(type="Float64", variability="continuous", causality="output", initial="calculated",
                             name=name)

    ins = [var(f"h{n}", "input") for n in range(1, 5)]
    outs = [var(n, "output") for n in ("theta1", "theta2", "t1")]
    md = ModelDescription(
        fmiVersion="3.0",
        modelName="TendonJointContainer",
        instantiationToken="",
        defaultExperiment=DefaultExperiment(stopTime="2", stepSize=str(STEP)),
        coSimulation=CoSimulation(fixedInternalStepSize=STEP),
        modelVariables=[ModelVariable(type="Float64", variability="continuous", causality="independent", name="time")]
        + ins + outs,
    )
    plant = Component(name="plant", filename=plant_path, modelDescription=plant_md)
    config = Configuration(
        parallelDoStep=False,
        modelDescription=md,
        components=[plant],
        connections=[],
        variableMappings={v: [(plant, pv[v.name])] for v in ins + outs},
    )
    container = tmp_path / "TendonJointContainer.fmu"
    (tmp_path / "build").mkdir()
    create_container_fmu(config, tmp_path / "build", container)

    inputs = read_inputs()[:2001]
    r = simulate_fmu(str(container), input=inputs, output_interval=STEP, stop_time=2.0)
    direct = simulate_fmu(str(plant_path), fmi_type="CoSimulation", input=inputs, output_interval=STEP, stop_time=2.0)
    assert len(r) == len(direct)
    assert np.max(np.abs(r["theta1"])) > 0.1
    # the container samples its inputs at its own step: allow one step of delay
    assert np.max(np.abs(r["theta1"] - direct["theta1"])) < 2e-2


def test_friction_parameters_hold_the_joint_below_the_stiction_bound(version):
    """mu_s, mu_k (off by default): with friction a small torque at rest leaves the pose exactly
    unchanged (true sticking); without friction the same torque turns the joint."""
    md = read_model_description(str(fmu_path(version)))
    starts = {v.name: float(v.start) for v in md.modelVariables if v.name in ("mu_s", "mu_k")}
    assert starts == {"mu_s": 0.0, "mu_k": 0.0}
    moved = {}
    for mu in (0.0, 0.5):
        p = Plant(version).init(mu_s=mu, mu_k=0.8 * mu)
        p.set(tau_ext_y=0.005, **home_pretension())
        for _ in range(100):
            p.step(STEP)
        moved[mu] = p.get("theta1", "theta2", "theta3")
        p.free()
    assert all(v == 0.0 for v in moved[0.5]), moved[0.5]
    assert max(abs(v) for v in moved[0.0]) > 1e-4, moved[0.0]


def test_model_exchange_refuses_dry_friction_by_name(version):
    """Model exchange declares no stick/slip events, and CVODE gave up 10 ms into a run with mu_s
    0.3 at the joint's first stop ("mxstep steps taken before reaching tout", measured on
    2026-12-25): the FMU refuses friction there at exitInitializationMode, naming mu_s and mu_k
    and pointing to co-simulation, and takes the frictionless model as before."""
    p = Plant(version, kind="ME")
    p.enter_init()
    p.set(mu_s=0.3, mu_k=0.25)
    with pytest.raises(Exception):
        p.exit_init()
    assert "mu_s = 0.3, mu_k = 0.25" in p.errors() and "needs co-simulation" in p.errors(), p.messages
    p.free()
    p = Plant(version, kind="ME").init(mu_s=0.0, mu_k=0.0, **home_pretension())
    p.free()


def test_plain_coulomb_friction_breaks_away_and_slides(version):
    """mu_s = mu_k (plain Coulomb friction, which mu_k <= mu_s allows), at the default tolerance:
    from rest at home, the positions of the default `excite` at 0.554 s (its first breakaway) held
    over 1 ms doSteps. The torque beyond the stiction bound is then a small fraction of mu_k r N;
    until 2026-12-25 the first doStep failed ("step size fell to 1e-14 s";
    docs/integrator-study.md). Every doStep must succeed and the joint move."""
    p = Plant(version).init(mu_s=0.3, mu_k=0.3)
    p.set(h1=0.00043027811184494073, h2=0.0011588618024028744, h3=0.0011321280640132119,
          h4=0.0004104771885714807)
    for _ in range(20):
        p.step(STEP)
    theta = p.get("theta1", "theta2", "theta3")
    omega = p.get("omega_x", "omega_y", "omega_z")
    p.free()
    # it slides a little and sticks again: 2.9e-5 rad after 20 ms (measured on 2026-12-25)
    assert max(abs(v) for v in theta) > 1e-6, theta
    assert all(math.isfinite(v) for v in theta + omega), (theta, omega)
