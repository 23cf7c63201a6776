"""`tendon-joint twin --recalibrate` (issue 12): a twin that starts from the nominal parameters
shadows a virtual rig running a hidden truth (points off by up to 1 mm, offsets up to 0.5 mm, EA
-30 %, B x2; no friction; the tracker's noise on) while `drive` plays an excitation on it, refits
every few seconds from the last window of the rig's stream (thinned to the paper's 20 Hz tracker),
and publishes each refit on twin/params. The twin's prediction (twin/state) is compared with the
rig's true pose (truth/joint, at the same rig time)."""

from __future__ import annotations

import json
import math
import subprocess
import threading
import time

import pytest

from conftest import fmu_path
from zenoh_util import RIG_BIN, Service, calibration_session, cli, client_session, keys, stop_all

K = keys()
TRUTH_KEY = "tendonjoint/rig0/truth/joint"
PARAMS_KEY = "tendonjoint/rig0/twin/params"
EVERY = 10.0  # s between the starts of refits (a refit takes longer: the next starts when it ends)
REFITS = 3
DRIVE = 80.0  # s of excitation: enough for 3 refits (about 50 s here) and a stretch after the last


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    # the excitation's earlier amplitudes (15 / 10 deg): the twin's error after the refits grows
    # with the motion, and at the default 30 / 20 deg the fall was 5.8x in one run, too close to
    # the 5x asserted here for a test (docs/calibration.md, "The twin recalibrates itself")
    truth, cmd, ep, client = calibration_session(tmp_path_factory.mktemp("recal"), DRIVE,
                                                 "--tilt", "15", "--roll", "10")
    procs: list[Service] = []
    seen: list[dict] = []
    faults: list[dict] = []
    #: (arrival, t, theta) of every twin/state; theta of every truth/joint by t (ms)
    states: list[tuple[float, float, list[float]]] = []
    truths: dict[int, list[float]] = {}
    params_at: list[float] = []
    lock = threading.Lock()

    def on_params(sample):
        with lock:
            params_at.append(time.monotonic())
            seen.append(json.loads(bytes(sample.payload.to_bytes())))

    def on_state(sample):
        d = json.loads(bytes(sample.payload.to_bytes()))
        with lock:
            states.append((time.monotonic(), d["t"], d["theta"]))

    def on_truth(sample):
        d = json.loads(bytes(sample.payload.to_bytes()))
        with lock:
            truths[round(d["t"] * 1000)] = d["theta"]

    def on_fault(sample):
        with lock:
            faults.append(json.loads(bytes(sample.payload.to_bytes())))

    try:
        procs.append(router := Service("router", "--listen", ep, "--duration", str(DRIVE + 60), "--json"))
        procs.append(Service("rig", "--connect", ep, "--config", str(client), "--truth", str(truth),
                             "--duration", str(DRIVE + 60), "--json-summary"))
        s = client_session(ep)
        subs = [s.declare_subscriber(PARAMS_KEY, on_params), s.declare_subscriber(K["fault"], on_fault),
                s.declare_subscriber(K["state"], on_state), s.declare_subscriber(TRUTH_KEY, on_truth)]
        twin = subprocess.Popen([str(RIG_BIN), "twin", "--fmu", str(fmu_path("2.0")), "--connect", ep, "--config",
                                 str(client), "--recalibrate", str(EVERY), "--duration", str(DRIVE), "--json"],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        drive = cli("drive", str(cmd), "--connect", ep, "--config", str(client), timeout=DRIVE + 60)
        out, err = twin.communicate(timeout=120)
        for sub in subs:
            sub.undeclare()
        s.close()
        router.stop()
    finally:
        stop_all(procs)
    assert drive.returncode == 0, drive.stderr
    assert twin.returncode == 0, err[-3000:]
    # the twin's error against the truth, per stretch between two twin/params arrivals
    stretches: list[list[float]] = [[] for _ in range(len(params_at) + 1)]
    for arrival, t, theta in states:
        true = truths.get(round(t * 1000))
        if true is not None:
            k = sum(1 for a in params_at if a <= arrival)
            stretches[k].append(max(abs(a - b) for a, b in zip(theta, true)))
    error = [math.sqrt(sum(e * e for e in st) / len(st)) if st else math.nan for st in stretches]
    summary = json.loads(out)
    # the twin's log (what each refit did, or why it was skipped) goes with its summary, for the
    # assertions' messages
    summary["stderr_tail"] = err[-3000:]
    return summary, seen, faults, error


def test_the_twin_refits_and_publishes_each_refit(session):
    summary, seen, _, _ = session
    assert summary["error"] is None, summary
    refits = summary["refits"]
    print(f"{len(refits)} refits, fit wall times (s): {[round(r['fit_wall_s'], 1) for r in refits]}")
    assert len(refits) >= REFITS, (refits, summary["stderr_tail"])
    assert len(summary["residual_by_refit"]) == len(refits) + 1
    # one twin/params sample per refit, numbered, with every unknown and the FMU's parameters
    assert [p["refit"] for p in seen] == [r["refit"] for r in refits]
    for p, r in zip(seen, refits):
        assert p["frames"] == r["frames"] > 0
        assert len(p["estimates"]) == r["unknowns"]
        assert sum(e["value"] is not None for e in p["estimates"]) == r["determined"]
        for e in p["estimates"]:
            assert (e["value"] is None) == (e["standard_error"] is None), e
        assert {"EA", "h0_1", "O1_x", "I4_z", "B_x", "mu_s"} <= set(p["values"])
        assert all(math.isfinite(x) for x in p["values"].values())
        # the window's fit does not make its own residual worse (it minimises a Huber loss with a
        # weak prior, not the plain RMS, hence the 2 %)
        assert sum(p["residual_after_deg"]) <= 1.02 * sum(p["residual_before_deg"]), p


def test_every_jump_beyond_the_standard_errors_is_a_fault(session):
    # the rule itself (an estimate the window determined, moved by more than its standard error)
    # is the Rust test recalibrate::tests; here: each refit that found one published one fault
    summary, seen, faults, _ = session
    jumps = [f for f in faults if f["kind"] == "recalibration_jump"]
    with_jumps = [r for r in summary["refits"] if r["jumps"]]
    assert len(jumps) == len(with_jumps), (jumps, with_jumps)
    for f, r in zip(jumps, with_jumps):
        assert f["key"] == PARAMS_KEY and f"refit {r['refit']}:" in f["detail"], f
    for p, r in zip(seen, summary["refits"]):
        moved = [e for e in p["estimates"] if e["value"] is not None
                 and abs(e["value"] - e["previous"]) > e["standard_error"]]
        assert len(moved) == len(r["jumps"]), (moved, r["jumps"])
    # a refit that fails (after its retries: docs/calibration.md) is reported and skipped; the
    # twin goes on with what it runs
    for f in faults:
        if f["kind"] == "recalibration_failed":
            assert f["key"] == PARAMS_KEY and f["detail"].startswith("the refit failed: "), f


def test_the_twins_error_against_the_truth_falls(session):
    _, _, _, error = session
    # the RMS over the rig's true poses of the largest angle error: before the first refit (the
    # nominal model), and after the third (the refitted one)
    assert len(error) > REFITS and all(math.isfinite(e) for e in error[:REFITS + 1]), error
    # shown with pytest -s: the figures of docs/calibration.md's table
    print(f"the twin's error against the truth per stretch between refits (deg): "
          f"{[round(math.degrees(e), 3) for e in error]}, fall after refit {REFITS}: {error[0] / error[REFITS]:.1f}x")
    assert error[REFITS] * RECAL_FACTOR < error[0], [math.degrees(e) for e in error]


#: how much the twin's error against the truth must fall within 3 refits: the issue's 5x. Until
#: 2026-12-24 the twin started each refit's FMU instance at rest, and the transient that followed
#: (up to 1.9 deg, for about 0.5 s) kept the fall between 4.6x and 11.1x in five runs with EA and
#: m c fixed (4.4x to 11.8x in seven more with a 30 s window), so this was 3x. Started where the
#: last instance was, with every unknown free as here, six runs fell 9.8x to 12.1x
#: (docs/calibration.md).
RECAL_FACTOR = 5.0
