"""Shared helpers for the FMU tests: paths, a thin driver over fmpy's low-level FMU classes that
captures the FMU's log messages, and the input signals written by `cargo xtask dist`."""

from __future__ import annotations

import ctypes
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import (
    FMU2Model,
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy.fmi3 import FMU3Model, FMU3Slave

ROOT = Path(__file__).resolve().parents[2]
# the FMUs under test: dist/, or another build of them (scripts/memcheck.sh points this at FMUs
# whose library is built with AddressSanitizer)
DIST = Path(os.environ.get("TENDON_JOINT_DIST", ROOT / "dist"))
VERSIONS = ["2.0", "3.0"]


def fmu_path(version: str, model: str = "TendonJoint") -> Path:
    path = DIST / version / f"{model}.fmu"
    if not path.is_file():
        pytest.fail(f"{path} is missing: run `cargo xtask dist` (scripts/python-tests.sh does)")
    return path


_UNZIPPED: dict[tuple[str, str], str] = {}


def unzipped(version: str, model: str = "TendonJoint") -> str:
    """The FMU extracted once per test session."""
    key = (version, model)
    if key not in _UNZIPPED:
        _UNZIPPED[key] = extract(str(fmu_path(version, model)), tempfile.mkdtemp(prefix=f"tj{version}-"))
    return _UNZIPPED[key]


def pytest_sessionfinish(session, exitstatus):
    for d in _UNZIPPED.values():
        shutil.rmtree(d, ignore_errors=True)


def read_inputs() -> np.ndarray:
    """h1..h4 of the library's open-loop command for the paper's sine (dist/paper_sine_inputs.csv),
    as an fmpy input signal."""
    path = DIST / "paper_sine_inputs.csv"
    if not path.is_file():
        pytest.fail(f"{path} is missing: run `cargo xtask dist`")
    data = np.genfromtxt(path, delimiter=",", names=True)
    return data.astype([("time", "f8"), ("h1", "f8"), ("h2", "f8"), ("h3", "f8"), ("h4", "f8")])


def staircase(signal: np.ndarray) -> np.ndarray:
    """The samples as a piecewise-constant signal (each value held until the next sample): fmpy treats
    the repeated time points as input events, so model exchange sees exactly the zero-order hold that
    co-simulation applies (fmpy interpolates continuous inputs linearly otherwise, and sets them from
    its root function, which makes the right-hand side history-dependent between samples)."""
    n = len(signal)
    out = np.empty(2 * n - 1, dtype=signal.dtype)
    out[0::2] = signal
    out[1::2] = signal[:-1]
    out["time"][1::2] = signal["time"][1:]
    return out


def read_library_reference() -> np.ndarray:
    """The library's own run of the same scenario (dist/paper_sine_library.csv)."""
    return np.genfromtxt(DIST / "paper_sine_library.csv", delimiter=",", names=True)


_libc = ctypes.CDLL(None)
_calloc = _libc.calloc
_calloc.restype = ctypes.c_void_p
_calloc.argtypes = [ctypes.c_size_t, ctypes.c_size_t]
_free = _libc.free
_free.argtypes = [ctypes.c_void_p]


# Plants instantiated and not yet freed: freed after each test (an autouse fixture below), so that
# a test that stops early, or one that leaves its instance on purpose, does not leak it; the memory
# checks (scripts/memcheck.sh) then see only what the FMU itself loses.
_LIVE: list = []


@pytest.fixture(autouse=True)
def _free_leftover_instances():
    yield
    while _LIVE:
        p = _LIVE.pop()
        try:
            p.fmu.freeInstance()
        except Exception:  # noqa: BLE001 - a test may have broken its instance on purpose
            pass


class Plant:
    """One instance of TendonJoint (or of another model of dist/, by model identifier) through
    fmpy's FMU classes, FMI 2.0 or 3.0, CS or ME. Log messages go to `self.messages` as
    (status, category, message)."""

    def __init__(self, version: str, kind: str = "CS", name: str = "plant", logging_on: bool = False,
                 model: str = "TendonJoint"):
        self.version = version
        self.kind = kind
        self.dir = unzipped(version, model)
        self.md = read_model_description(self.dir)
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.messages: list[tuple[int, str, str]] = []
        args = dict(guid=self.md.guid, unzipDirectory=self.dir, modelIdentifier=model, instanceName=name)
        if version == "2.0":
            cls = FMU2Slave if kind == "CS" else FMU2Model
            self.fmu = cls(**args)
            cb = fmi2CallbackFunctions()
            cb.logger = fmi2CallbackLoggerTYPE(self._log2)
            cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(lambda n, s: _calloc(n, s))
            cb.freeMemory = fmi2CallbackFreeMemoryTYPE(lambda p: _free(p))
            self._callbacks = cb
            self.logging_on = logging_on
            self.fmu.instantiate(callbacks=cb, loggingOn=logging_on)
        else:
            cls = FMU3Slave if kind == "CS" else FMU3Model
            self.fmu = cls(**args)
            self.fmu.instantiate(loggingOn=logging_on, logMessage=self._log3)
        # whoever frees it (free(), or fmpy's simulate_fmu given this instance), it leaves _LIVE
        free_instance = self.fmu.freeInstance

        def free_once():
            if self in _LIVE:
                _LIVE.remove(self)
            free_instance()

        self.fmu.freeInstance = free_once
        _LIVE.append(self)
        self.time = 0.0

    # logger callbacks
    def _log2(self, env, instance_name, status, category, message):
        self.messages.append((status, category.decode(), message.decode()))

    def _log3(self, env, status, category, message):
        self.messages.append((status, category.decode(), message.decode()))

    def errors(self) -> str:
        return "\n".join(m for s, _, m in self.messages if s >= 3)

    # the FMI sequence
    def enter_init(self, start_time: float = 0.0):
        if self.version == "2.0":
            self.fmu.setupExperiment(startTime=start_time)
            self.fmu.enterInitializationMode()
        else:
            self.fmu.enterInitializationMode(startTime=start_time)
        self.time = start_time

    def exit_init(self):
        self.fmu.exitInitializationMode()
        if self.kind == "ME":
            if self.version == "2.0":
                self.fmu.newDiscreteStates()
            else:
                self.fmu.updateDiscreteStates()
            self.fmu.enterContinuousTimeMode()

    def init(self, **start_values):
        self.enter_init()
        if start_values:
            self.set(**start_values)
        self.exit_init()
        return self

    def set(self, **values):
        strings = {k: v for k, v in values.items() if isinstance(v, str)}
        if strings:
            vrs = [self.vr[k] for k in strings]
            self.fmu.setString(vrs, list(strings.values()))
        values = {k: v for k, v in values.items() if not isinstance(v, str)}
        bools = {k: v for k, v in values.items() if isinstance(v, bool)}
        reals = {k: v for k, v in values.items() if not isinstance(v, bool)}
        if reals:
            vrs = [self.vr[k] for k in reals]
            if self.version == "2.0":
                self.fmu.setReal(vrs, list(reals.values()))
            else:
                self.fmu.setFloat64(vrs, list(reals.values()))
        if bools:
            self.fmu.setBoolean([self.vr[k] for k in bools], list(bools.values()))

    def get(self, *names) -> list[float]:
        vrs = [self.vr[n] for n in names]
        if self.version == "2.0":
            return list(self.fmu.getReal(vrs))
        return list(self.fmu.getFloat64(vrs))

    def get_bool(self, *names) -> list[bool]:
        return [bool(b) for b in self.fmu.getBoolean([self.vr[n] for n in names])]

    def get_string(self, *names) -> list[str]:
        out = self.fmu.getString([self.vr[n] for n in names])
        return [x.decode() if isinstance(x, bytes) else x for x in out]

    def step(self, dt: float):
        self.fmu.doStep(currentCommunicationPoint=self.time, communicationStepSize=dt)
        self.time += dt

    # FMU state
    def get_state(self):
        return self.fmu.getFMUstate() if self.version == "2.0" else self.fmu.getFMUState()

    def set_state(self, s):
        return self.fmu.setFMUstate(s) if self.version == "2.0" else self.fmu.setFMUState(s)

    def free_state(self, s):
        return self.fmu.freeFMUstate(s) if self.version == "2.0" else self.fmu.freeFMUState(s)

    def serialize(self, s) -> bytes:
        return self.fmu.serializeFMUstate(s) if self.version == "2.0" else self.fmu.serializeFMUState(s)

    def deserialize(self, b: bytes):
        return self.fmu.deSerializeFMUstate(b) if self.version == "2.0" else self.fmu.deserializeFMUState(b)

    def free(self):
        self.fmu.freeInstance()

    def freed_by_the_test(self):
        """The test frees this instance itself, through the raw fmi*FreeInstance (and may make new
        ones on the same library): the fixture must not free it again."""
        if self in _LIVE:
            _LIVE.remove(self)


OUTPUTS = ["theta1", "theta2", "theta3", "omega_x", "omega_y", "omega_z", "q_w", "q_x", "q_y", "q_z",
           "t1", "t2", "t3", "t4", "L1", "L2", "L3", "L4", "singularity_margin"]


@pytest.fixture(params=VERSIONS)
def version(request) -> str:
    return request.param
