"""The Zenoh rig bridge of TendonJoint through fmpy and eclipse-zenoh.

Everything runs on 127.0.0.1 with multicast and gossip scouting off, on free ports, and every wait
and loop is bounded in count and time."""

from __future__ import annotations

import json
import math
import os
import random
import re
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import zenoh
from fmpy import simulate_fmu

from conftest import OUTPUTS, Plant, fmu_path, read_inputs
from zenoh_util import RIG_BIN, ROOT, Alive, Collector, Rig, free_port, keys, pace, put, session, thread_count, thread_ids

K = keys()
DT = 1e-3


def endpoint(port: int, proto: str = "tcp") -> str:
    return f"{proto}/127.0.0.1:{port}"


def sine(n: int) -> np.ndarray:
    return read_inputs()[:n]


def open_sockets() -> set:
    """The sockets this process holds (as `socket:[inode]`): compare which are new, since
    sockets of earlier tests may close meanwhile."""
    out = set()
    for fd in os.listdir("/proc/self/fd"):
        try:
            link = os.readlink(f"/proc/self/fd/{fd}")
        except OSError:
            continue
        if link.startswith("socket:"):
            out.add(link)
    return out


def drive(version, port, n_steps, extra=None, inputs=None, output=None, **kw):
    start = {"zenoh_mode": "drive", "zenoh_connect": endpoint(port), "rig_timeout": 2.0}
    start.update(extra or {})
    return simulate_fmu(
        str(fmu_path(version)),
        fmi_type="CoSimulation",
        start_values=start,
        stop_time=n_steps * DT,
        step_size=DT,
        output_interval=DT,
        input=inputs,
        output=output or ["h1", "h2", "h3", "h4", "theta1", "theta2", "theta3", "meas_theta1", "meas_theta2",
                          "meas_theta3", "meas_h1", "meas_h2", "meas_h3", "meas_h4", "meas_age", "rig_alive"],
        **kw,
    )


class Publisher(threading.Thread):
    """Publishes fixed measured/joint and measured/tendon samples at ~500 Hz until stopped (bounded)."""

    def __init__(self, s, theta, q, h, limit_s=30.0):
        super().__init__(daemon=True)
        self.s, self.theta, self.q, self.h = s, theta, q, h
        self.stop_flag = threading.Event()
        self.limit_s = limit_s

    def run(self):
        pj = self.s.declare_publisher(K["mjoint"])
        pt = self.s.declare_publisher(K["mtendon"])
        t0 = time.monotonic()
        seq = 0
        while not self.stop_flag.is_set() and time.monotonic() - t0 < self.limit_s:
            t = time.monotonic() - t0
            put(pj, {"seq": seq, "t": t, "q": self.q, "theta": self.theta})
            put(pt, {"seq": seq, "t": t, "h": self.h})
            seq += 1
            time.sleep(0.002)


# ---------------------------------------------------------------- parameters and off mode


def test_off_mode_opens_no_socket_and_starts_no_thread(version):
    before_sockets, before_threads = open_sockets(), thread_ids()
    p = Plant(version)
    p.init()
    assert p.get_string("zenoh_mode") == ["off"]
    for _ in range(10):
        p.step(DT)
    assert open_sockets() - before_sockets == set(), "the FMU opened a socket"
    assert thread_ids() - before_threads == set(), "the FMU started a thread"
    assert p.get("meas_age", "meas_theta1") == [0.0, 0.0]
    assert p.get_bool("rig_alive") == [False]
    p.fmu.terminate()
    p.free()


def test_bad_bridge_parameters_are_refused_by_name(version):
    p = Plant(version)
    with pytest.raises(Exception):
        p.set(zenoh_mode="fly")
    assert "zenoh_mode" in p.errors() and "off, drive or shadow" in p.errors()
    p.free()
    p = Plant(version, kind="ME")
    p.enter_init()
    p.set(zenoh_mode="drive")
    with pytest.raises(Exception):
        p.exit_init()
    assert "co-simulation" in p.errors()
    p.free()
    p = Plant(version)
    p.enter_init()
    p.set(zenoh_mode="drive", rig_id="a/b")
    with pytest.raises(Exception):
        p.exit_init()
    assert "rig_id" in p.errors()
    p.free()


def test_unreachable_endpoint_fails_initialization_in_bounded_time(version):
    port = free_port()  # nobody listens there
    p = Plant(version)
    p.enter_init()
    p.set(zenoh_mode="drive", zenoh_connect=endpoint(port), rig_timeout=0.5)
    t0 = time.monotonic()
    with pytest.raises(Exception):
        p.exit_init()
    elapsed = time.monotonic() - t0
    assert elapsed < 5.0, elapsed
    assert "could not open a zenoh session" in p.errors(), p.errors()
    assert endpoint(port) in p.errors()
    p.free()


# ---------------------------------------------------------------- drive


def test_drive_every_command_arrives_once_in_order_with_the_inputs(version):
    port = free_port()
    s = session(listen=[endpoint(port)])
    try:
        token = s.liveliness().declare_token(K["alive_rig"])
        cmds = Collector(s, K["cmd"])
        driver = Alive(s, K["alive_driver"])
        theta, q, h = [0.1, -0.2, 0.3], [0.9, 0.1, 0.2, 0.3742], [1e-3, -1e-3, 2e-3, -2e-3]
        pub = Publisher(s, theta, q, h)
        pub.start()
        n = 300
        u = sine(n + 1)
        res = drive(version, port, n, inputs=u)
        pub.stop_flag.set()
        pub.join(5)
        assert cmds.wait_count(n, timeout=5), len(cmds.items)
        got = cmds.snapshot()
        assert len(got) == n, "each step's command arrives once"
        assert [c["seq"] for c in got] == list(range(n))
        t = np.array([c["t"] for c in got])
        np.testing.assert_allclose(t, np.arange(n) * DT, atol=1e-12)
        hs = np.array([c["h"] for c in got])
        expect = np.column_stack([np.interp(t, u["time"], u[f"h{k}"]) for k in range(1, 5)])
        np.testing.assert_allclose(hs, expect, rtol=0, atol=1e-15)
        assert abs(hs).max() > 1e-4, "the sine moves the commands"
        # the measured values appear in the outputs
        last = res[-1]
        assert [last["meas_theta1"], last["meas_theta2"], last["meas_theta3"]] == theta
        assert [last[f"meas_h{k}"] for k in range(1, 5)] == h
        assert bool(last["rig_alive"])
        assert 0 <= last["meas_age"] < 0.5
        assert driver.events and driver.events[0] is True and driver.wait(False, 5), "driver token withdrawn at free"
        del token
    finally:
        s.close()


def test_drive_against_the_virtual_rig(version):
    port = free_port()
    with Rig("--listen", endpoint(port), "--rate", "500", duration=30) as rig:
        s = session(connect=[endpoint(port)])
        try:
            joint = Collector(s, K["mjoint"])
            n = 600
            u = sine(n + 1)
            res = drive(version, port, n, inputs=u, extra={"realtime": True})
            assert joint.wait_count(10, timeout=5)
        finally:
            s.close()
        out, err = rig.stop()
    last = res[-1]
    assert bool(last["rig_alive"])
    assert last["meas_age"] < 0.1
    # the rig holds the last accepted command: the FMU sees one of the commands it sent lately
    sent = np.column_stack([np.interp(np.arange(n) * DT, u["time"], u[f"h{k}"]) for k in range(1, 5)])
    meas_h = np.array([last[f"meas_h{k}"] for k in range(1, 5)])
    recent = sent[-200:]
    assert np.min(np.abs(recent - meas_h).max(axis=1)) < 1e-15, (meas_h, recent[-1])
    # the rig's joint moves with the commands, roughly like the model (friction, noise differ)
    moved = max(abs(r["meas_theta1"]) for r in res)
    assert moved > math.radians(2), moved
    assert abs(last["meas_theta1"] - last["theta1"]) < math.radians(10)


def test_drive_survives_a_rig_restart_with_the_gap_in_meas_age_and_rig_alive(version):
    port = free_port()
    rig = Rig("--listen", endpoint(port), "--rate", "200", duration=30)
    result = {}

    def run():
        result["res"] = drive(version, port, 2500, extra={"realtime": True})

    th = threading.Thread(target=run)
    th.start()
    time.sleep(0.6)
    rig.stop()
    time.sleep(0.5)
    rig2 = Rig("--listen", endpoint(port), "--rate", "200", duration=30)
    th.join(20)
    rig2.stop()
    assert not th.is_alive()
    res = result["res"]
    alive = res["rig_alive"].astype(bool)
    assert alive[100], "alive before the restart"
    assert not alive.all(), "the restart shows in rig_alive"
    assert alive[-1], "alive again after the restart"
    assert res["meas_age"].max() > 0.3, "the gap shows in meas_age"
    assert res["meas_age"][-1] < 0.1


def test_malformed_measurements_crash_nobody(version):
    port = free_port()
    s = session(listen=[endpoint(port)])
    try:
        theta, q, h = [0.01, 0.02, 0.03], [1.0, 0.0, 0.0, 0.0], [1e-4, 0.0, 0.0, 0.0]
        pj = s.declare_publisher(K["mjoint"])
        pt = s.declare_publisher(K["mtendon"])
        stop = threading.Event()

        def garbage():
            bad = [b"{not json", b'{"seq":1,"t":0,"h":[1,2,3]}', b'{"seq":1,"t":0,"h":[NaN,0,0,0]}',
                   b'{"seq":1,"t":0,"q":[1,0,0],"theta":[0,0,0]}', b"\xff\xfe", b""]
            good = 0
            t0 = time.monotonic()
            while not stop.is_set() and time.monotonic() - t0 < 20:
                for b in bad:
                    pj.put(b)
                    pt.put(b)
                put(pj, {"seq": good, "t": 0.0, "q": q, "theta": theta})
                put(pt, {"seq": good, "t": 0.0, "h": h})
                good += 1
                time.sleep(0.002)

        g = threading.Thread(target=garbage, daemon=True)
        g.start()
        # paced to the wall clock: valid samples (every 2 ms) surely arrive within the 0.3 s run
        res = drive(version, port, 300, extra={"realtime": True})
        stop.set()
        g.join(5)
    finally:
        s.close()
    last = res[-1]
    assert [last["meas_theta1"], last["meas_theta2"], last["meas_theta3"]] == theta
    assert last["meas_h1"] == h[0]


# ---------------------------------------------------------------- shadow


def play(s, samples, joints=None, wait_twin=True):
    """Publish a recorded stream once the twin's token is up (bounded)."""
    if wait_twin:
        assert Alive(s, K["alive_twin"]).wait(True, 10), "the twin never declared its token"
    pt = s.declare_publisher(K["mtendon"], congestion_control=zenoh.CongestionControl.BLOCK)
    pj = s.declare_publisher(K["mjoint"], congestion_control=zenoh.CongestionControl.BLOCK)
    joints = joints or {}
    for k, smp in enumerate(samples):
        if k in joints:
            put(pj, joints[k])
        put(pt, smp)


def shadow_run(version, port, n_steps, **extra):
    start = {"zenoh_mode": "shadow", "zenoh_connect": endpoint(port), "rig_timeout": 5.0}
    start.update(extra)
    return simulate_fmu(str(fmu_path(version)), fmi_type="CoSimulation", start_values=start,
                        stop_time=n_steps * DT, step_size=DT, output_interval=DT,
                        output=OUTPUTS + ["meas_age", "rig_alive", "meas_h1"])


def shadow_against_joints(version, n, **extra):
    """A shadow run of `n` samples of the paper's sine with measured/joint every 10th sample, an
    arbitrary orientation and angles (a residual is their difference from the prediction at that
    sample's time). Returns (samples, joints by sample index, twin/state, twin/residual, the FMU's
    outputs)."""
    u = sine(n)
    samples = [{"seq": k, "t": 5.0 + k * DT, "h": [float(u[f"h{j}"][k]) for j in range(1, 5)]} for k in range(n)]
    rng = np.random.default_rng(1)
    joints = {}
    for k in range(10, n, 10):
        qv = rng.normal(size=4)
        qv /= np.linalg.norm(qv)
        joints[k] = {"seq": k // 10, "t": 5.0 + k * DT, "q": qv.tolist(), "theta": rng.normal(scale=0.1, size=3).tolist()}
    port = free_port()
    s = session(listen=[endpoint(port)])
    try:
        states = Collector(s, K["state"])
        residuals = Collector(s, K["residual"])
        player = threading.Thread(target=play, args=(s, samples, joints))
        player.start()
        shadow = shadow_run(version, port, n - 1, **extra)
        player.join(10)
        assert states.wait_count(n - 1, 5)
        assert residuals.wait_count(len(joints), 5), len(residuals.items)
        st = states.snapshot()
        rs = residuals.snapshot()
    finally:
        s.close()
    assert [r["seq"] for r in rs] == list(range(len(joints)))
    return samples, joints, st, rs, shadow


def offline_of(version, samples):
    """The same FMU, bridge off, fed the stream `samples` as inputs at the same times."""
    n = len(samples)
    offline_in = np.array([(k * DT, *smp["h"]) for k, smp in enumerate(samples)],
                          dtype=[("time", "f8"), ("h1", "f8"), ("h2", "f8"), ("h3", "f8"), ("h4", "f8")])
    return simulate_fmu(str(fmu_path(version)), fmi_type="CoSimulation", stop_time=(n - 1) * DT, step_size=DT,
                        output_interval=DT, input=offline_in, output=OUTPUTS)


def test_shadow_twin_state_equals_an_offline_simulation_and_residuals_are_right(version):
    n = 400
    samples, joints, st, rs, shadow = shadow_against_joints(version, n)
    offline = offline_of(version, samples)
    assert [x["seq"] for x in st] == list(range(n - 1))
    np.testing.assert_allclose([x["t"] for x in st], 5.0 + DT * np.arange(1, n), atol=1e-9)
    pred = {round(x["t"] - 5.0, 9): x for x in st}
    for name, key, idx in [("theta", "theta", ["theta1", "theta2", "theta3"]),
                           ("omega", "omega", ["omega_x", "omega_y", "omega_z"]),
                           ("q", "q", ["q_w", "q_x", "q_y", "q_z"]),
                           ("tension", "tension", ["t1", "t2", "t3", "t4"]),
                           ("L", "L", ["L1", "L2", "L3", "L4"])]:
        twin = np.array([x[key] for x in st])
        ref = np.column_stack([offline[c][1:] for c in idx])
        np.testing.assert_array_equal(twin, ref, err_msg=name)
        # the FMU's own outputs in shadow mode are the same prediction
        np.testing.assert_array_equal(np.column_stack([shadow[c][1:] for c in idx]), ref, err_msg=name)
    assert np.abs(np.array([x["theta"] for x in st])).max() > 0.05, "the stream moves the twin"
    # residuals: measured minus the prediction at the joint sample's time
    for r, (k, j) in zip(rs, sorted(joints.items())):
        assert r["t"] == j["t"]
        p = pred[round(k * DT, 9)]
        np.testing.assert_allclose(r["dtheta"], np.array(j["theta"]) - np.array(p["theta"]), rtol=0, atol=1e-15)
        dot = abs(float(np.dot(j["q"], p["q"])))
        assert r["angle"] == pytest.approx(2 * math.acos(min(1.0, dot)), abs=1e-7)


def quat_mul(a, b):
    """The Hamilton product of quaternions [w, x, y, z]."""
    (w1, x1, y1, z1), (w2, x2, y2, z2) = a, b
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


def quat_of_rotation_vector(v):
    angle = float(np.linalg.norm(v))
    return np.concatenate([[math.cos(angle / 2)], math.sin(angle / 2) * np.asarray(v) / angle])


def angles_of(q):
    """theta1..3 of contracts.md section 1 (R = Rz(theta2) Ry(theta1) Rx(theta3)) of a unit q."""
    w, x, y, z = q
    r20 = 2 * (x * z - w * y)
    r21, r22 = 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)
    r10, r00 = 2 * (x * y + w * z), 1 - 2 * (y * y + z * z)
    return np.array([math.asin(-r20), math.atan2(r10, r00), math.atan2(r21, r22)])


def test_shadow_residuals_compare_the_measurements_with_the_prediction_through_the_registration(version):
    # reg_base_* and reg_marker_* (rotation vectors A and B): the tracker reports A R B, so the
    # residual is measured/joint minus the prediction's A q B; twin/state and the outputs stay in
    # F and M, the same as without a registration
    n = 200
    base, marker = np.array([0.03, -0.05, 0.02]), np.array([-0.01, 0.04, 0.06])
    reg = {f"reg_{w}_{a}": float(v[i]) for w, v in (("base", base), ("marker", marker))
           for i, a in enumerate("xyz")}
    samples, joints, st, rs, _ = shadow_against_joints(version, n, **reg)
    offline = offline_of(version, samples)
    np.testing.assert_array_equal(np.array([x["q"] for x in st]),
                                  np.column_stack([offline[c][1:] for c in ["q_w", "q_x", "q_y", "q_z"]]))
    a, b = quat_of_rotation_vector(base), quat_of_rotation_vector(marker)
    pred = {round(x["t"] - 5.0, 9): x for x in st}
    worst = 0.0
    for r, (k, j) in zip(rs, sorted(joints.items())):
        seen = quat_mul(quat_mul(a, np.array(pred[round(k * DT, 9)]["q"])), b)
        np.testing.assert_allclose(r["dtheta"], np.array(j["theta"]) - angles_of(seen), rtol=0, atol=1e-12)
        joint = np.array(j["theta"]) - np.array(pred[round(k * DT, 9)]["theta"])
        worst = max(worst, float(np.abs(np.array(r["dtheta"]) - joint).max()))
        dot = abs(float(np.dot(j["q"], seen)))
        assert r["angle"] == pytest.approx(2 * math.acos(min(1.0, dot)), abs=1e-7)
    # and it is not the residual in the joint's frames
    assert worst > 0.02, worst


def test_shadow_holds_through_a_gap_and_follows_a_restarted_stream(version):
    n1, n2 = 100, 150
    port = free_port()
    s = session(listen=[endpoint(port)])

    def stream():
        assert Alive(s, K["alive_twin"]).wait(True, 10)
        pt = s.declare_publisher(K["mtendon"], congestion_control=zenoh.CongestionControl.BLOCK)
        token = s.liveliness().declare_token(K["alive_rig"])
        for k in range(n1):
            put(pt, {"seq": k, "t": k * DT, "h": [1e-3, 0, 0, 0]})
        time.sleep(0.6)  # the gap: longer than rig_timeout
        token.undeclare()
        time.sleep(0.3)
        token = s.liveliness().declare_token(K["alive_rig"])
        for k in range(n2):  # restarted: seq and t from 0 again
            put(pt, {"seq": k, "t": k * DT, "h": [2e-3, 0, 0, 0]})
        time.sleep(1.0)
        token.undeclare()

    try:
        th = threading.Thread(target=stream)
        th.start()
        res = shadow_run(version, port, n1 + 120, rig_timeout=0.2)
        th.join(10)
    finally:
        s.close()
    assert res["meas_h1"][50] == 1e-3
    assert res["meas_h1"][-1] == 2e-3, "the restarted stream is followed"
    assert res["meas_age"].max() > 0.15, "the gap shows in meas_age"
    assert not res["rig_alive"].astype(bool).all()


def live_stream(s, seconds, restart_at=None, replay_at=None, limit_s=20.0):
    """A rig's measured/tendon stream at 1 kHz on the wall clock, with h = 1 mm * seq / 1000 so
    that each sample says where it came from; at sample `restart_at` it restarts at once (seq and t
    from 0, no gap), at `replay_at` a stranger's session replays 30 older samples out of order."""
    assert Alive(s, K["alive_twin"]).wait(True, 10), "the twin never declared its token"
    pt = s.declare_publisher(K["mtendon"], congestion_control=zenoh.CongestionControl.BLOCK)
    stranger = s.declare_publisher(K["mtendon"])
    sent, seq, t0 = [], 0, time.monotonic()
    for k in range(int(seconds / DT)):
        if time.monotonic() - t0 > limit_s:
            break
        if k == restart_at:
            seq, t0 = 0, time.monotonic()
        d = {"seq": seq, "t": seq * DT, "h": [1e-6 * seq, 0.0, 0.0, 0.0]}
        put(pt, d)
        sent.append(d)
        if k == replay_at:
            for old in random.Random(3).sample(sent[-800:-10], 30):
                put(stranger, old)
        seq += 1
        delay = t0 + seq * DT - time.monotonic()
        if delay > 0:
            time.sleep(delay)


def shadow_live(version, seconds, **stream):
    """The shadow FMU stepped by hand at 1 ms against `live_stream`: twin/state's t, the meas_h1
    held after each step, the log, the wall time."""
    port = free_port()
    s = session(listen=[endpoint(port)])
    states = Collector(s, K["state"])
    plant = Plant(version, logging_on=True)
    try:
        th = threading.Thread(target=live_stream, args=(s, seconds + 0.5), kwargs=stream, daemon=True)
        th.start()
        plant.init(zenoh_mode="shadow", zenoh_connect=endpoint(port), rig_timeout=1.0)
        t0 = time.monotonic()
        held = []
        for _ in range(int(seconds / DT)):
            plant.step(DT)
            held.append(plant.get("meas_h1")[0])
        wall = time.monotonic() - t0
        plant.fmu.terminate()
        th.join(10)
    finally:
        plant.free()
        s.close()
    notes = [m for _, c, m in plant.messages if c != "logCalls"]
    return [d["t"] for d in states.snapshot()], held, notes, wall


def test_shadow_follows_a_rig_that_restarts_at_once(version):
    # regression (soak): the restarted stream's first samples queued behind the old stream's last
    # one, the twin looked only at the front of the queue and crawled at one step per rig_timeout
    # until the new stream's time reached the old one's
    t, _, notes, wall = shadow_live(version, 3.0, restart_at=1500)
    assert any("stream restarted" in n for n in notes), notes
    assert not any("holding the last sample" in n for n in notes), notes
    assert wall < 4.0, f"3 s of stream took {wall:.2f} s"
    # re-anchored: twin/state follows the restarted stream's time, which starts from 0
    assert t[-1] < 2.0, t[-1]


def test_shadow_ignores_replayed_and_out_of_order_measurements(version):
    # regression (soak): a replayed older sample looked like a rig restart and re-anchored the twin
    t, held, notes, wall = shadow_live(version, 2.0, replay_at=1000)
    assert not any("stream restarted" in n for n in notes), notes
    # never held: h grows with seq, so a replayed sample taking effect would show as a step back
    assert all(b >= a for a, b in zip(held, held[1:])), "a replayed sample was held"
    assert all(b > a for a, b in zip(t, t[1:])), "twin/state t goes back"
    assert wall < 3.0, wall


# ---------------------------------------------------------------- lifecycle

CYCLE_SCRIPT = textwrap.dedent(
    """
    import json, sys, tempfile
    sys.path.insert(0, {tests!r})
    from fmpy import extract, simulate_fmu
    from zenoh_util import session, thread_count
    port, path, cycles, fresh = {port}, {path!r}, {cycles}, {fresh}
    s = session(listen=["tcp/127.0.0.1:%d" % port])
    unzipped = extract(path, tempfile.mkdtemp())
    counts = []
    for i in range(cycles):
        # fmpy loads the library, runs, frees the instance and unloads (dlclose) the library
        where = extract(path, tempfile.mkdtemp()) if fresh else unzipped
        simulate_fmu(where, fmi_type="CoSimulation", stop_time=0.02, step_size=1e-3,
                     start_values={{"zenoh_mode": "drive", "zenoh_connect": "tcp/127.0.0.1:%d" % port}})
        counts.append(thread_count())
    s.close()
    print(json.dumps(counts))
    """
)


def cycles(version, n, fresh=False):
    script = CYCLE_SCRIPT.format(tests=str(ROOT / "tests" / "python"), port=free_port(),
                                 path=str(fmu_path(version)), cycles=n, fresh=fresh)
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=240)
    assert r.returncode == 0, r.stderr[-3000:]
    counts = json.loads(r.stdout.strip().splitlines()[-1])
    assert len(counts) == n
    return counts


@pytest.mark.parametrize("n", [20, 100])
def test_load_run_free_unload_cycles_in_one_process(version, n):
    """fmpy unloads the shared library after every freeInstance (dlclose) and loads it again for the
    next run. zenoh's runtime threads outlive a session, so the library is linked -z nodelete: the
    unload leaves it mapped, the next load gets the same copy, and its threads serve the next session.
    20 cycles must not crash, and 100 drive-mode cycles must leave no threads behind."""
    counts = cycles(version, n)
    # a few pooled blocking threads come and go (tokio keeps idle ones for 10 s); a leak of even one
    # thread per cycle would pass this bound within 5 cycles
    assert max(counts) <= counts[0] + 4, counts


def test_each_fresh_copy_of_the_library_keeps_one_runtime(version):
    """An importer that extracts the FMU anew for every run loads a distinct copy of the library each
    time; a copy can never be unmapped (nodelete), so each keeps its zenoh runtime. That costs a fixed
    number of threads per copy (documented), and must not crash."""
    counts = cycles(version, 5, fresh=True)
    per_copy = [b - a for a, b in zip(counts, counts[1:])]
    # measured: 6 or 7 threads per copy (zenoh's runtimes; +-1 pooled blocking thread)
    assert all(0 < d <= 10 for d in per_copy), counts


# ---------------------------------------------------------------- security


def write(path, text):
    path.write_text(textwrap.dedent(text))
    return str(path)


def driver_config(tmp_path, name, user=None, password=None, ca=None):
    auth = ""
    if user:
        auth = f'auth: {{ usrpwd: {{ user: "{user}", password: "{password}" }} }},'
    tls = f'link: {{ tls: {{ root_ca_certificate: "{ca}" }} }},' if ca else ""
    return write(tmp_path / name, f"{{ transport: {{ {auth} {tls} }} }}")


def try_init(version, port, config, proto="tcp"):
    p = Plant(version)
    p.enter_init()
    p.set(zenoh_mode="drive", zenoh_connect=endpoint(port, proto), zenoh_config=config, rig_timeout=1.0)
    t0 = time.monotonic()
    try:
        p.exit_init()
        ok = True
    except Exception:
        ok = False
    elapsed = time.monotonic() - t0
    errors = p.errors()
    if ok:
        p.step(DT)
        p.fmu.terminate()
    p.free()
    return ok, elapsed, errors


def test_a_rig_with_user_password_refuses_wrong_credentials(version, tmp_path):
    dictionary = write(tmp_path / "users.txt", "driver:s3cret\ntwin:tw1n\n")
    rig_conf = write(tmp_path / "rig.json5", f"""
        {{ transport: {{ auth: {{ usrpwd: {{ user: "rig", password: "r1g", dictionary_file: "{dictionary}" }} }} }} }}
    """)
    port = free_port()
    with Rig("--listen", endpoint(port), "--config", rig_conf):
        ok, elapsed, errors = try_init(version, port, driver_config(tmp_path, "bad.json5", "driver", "wrong"))
        assert not ok and elapsed < 6, (ok, elapsed)
        assert "could not open a zenoh session" in errors
        ok, _, errors = try_init(version, port, driver_config(tmp_path, "none.json5"))
        assert not ok, "no credentials at all"
        ok, _, errors = try_init(version, port, driver_config(tmp_path, "good.json5", "driver", "s3cret"))
        assert ok, errors


def make_certs(d):
    def run(*args):
        subprocess.run(["openssl", *args], check=True, capture_output=True, cwd=d)

    for ca in ["ca", "other_ca"]:
        run("req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout", f"{ca}.key", "-out", f"{ca}.pem",
            "-days", "2", "-subj", f"/CN={ca}")
    run("req", "-newkey", "rsa:2048", "-nodes", "-keyout", "rig.key", "-out", "rig.csr", "-subj", "/CN=127.0.0.1")
    (d / "ext.cnf").write_text("subjectAltName=IP:127.0.0.1\n")
    run("x509", "-req", "-in", "rig.csr", "-CA", "ca.pem", "-CAkey", "ca.key", "-CAcreateserial", "-out", "rig.pem",
        "-days", "2", "-extfile", "ext.cnf")


def test_a_rig_that_requires_tls_refuses_plain_and_untrusted_drivers(version, tmp_path):
    make_certs(tmp_path)
    rig_conf = write(tmp_path / "rig.json5", f"""
        {{ transport: {{ link: {{ tls: {{ listen_certificate: "{tmp_path / 'rig.pem'}", listen_private_key: "{tmp_path / 'rig.key'}" }} }} }} }}
    """)
    port = free_port()
    with Rig("--listen", endpoint(port, "tls"), "--config", rig_conf):
        ok, elapsed, errors = try_init(version, port, "", proto="tcp")
        assert not ok and elapsed < 6, "plain TCP to a TLS rig"
        ok, _, errors = try_init(version, port, driver_config(tmp_path, "other.json5", ca=tmp_path / "other_ca.pem"), "tls")
        assert not ok, "a certificate from another CA"
        ok, _, errors = try_init(version, port, driver_config(tmp_path, "good.json5", ca=tmp_path / "ca.pem"), "tls")
        assert ok, errors


ACL_RIG = """
{{
  transport: {{ auth: {{ usrpwd: {{ user: "rig", password: "r1g", dictionary_file: "{dictionary}" }} }} }},
  access_control: {{
    enabled: true,
    default_permission: "deny",
    rules: [
      {{ id: "observe", permission: "allow", flows: ["ingress", "egress"],
         messages: ["put", "declare_subscriber", "liveliness_token", "liveliness_query", "declare_liveliness_subscriber"],
         key_exprs: ["tendonjoint/rig0/measured/**", "tendonjoint/rig0/twin/**", "tendonjoint/rig0/fault", "tendonjoint/rig0/alive/**"] }},
      {{ id: "command", permission: "allow", flows: ["ingress", "egress"],
         messages: ["put", "declare_subscriber"],
         key_exprs: ["tendonjoint/rig0/cmd/tendon"] }},
    ],
    subjects: [
      {{ id: "anyone", usernames: ["driver", "twin"] }},
      {{ id: "driver", usernames: ["driver"] }},
    ],
    policies: [
      {{ rules: ["observe"], subjects: ["anyone"] }},
      {{ rules: ["command"], subjects: ["driver"] }},
    ],
  }},
}}
"""


def test_acl_lets_only_the_driver_put_on_cmd_tendon(version, tmp_path):
    dictionary = write(tmp_path / "users.txt", "driver:s3cret\ntwin:tw1n\n")
    rig_conf = write(tmp_path / "rig.json5", ACL_RIG.format(dictionary=dictionary))
    port = free_port()
    with Rig("--listen", endpoint(port), "--config", rig_conf, "--rate", "200", "--json-summary") as rig:
        stranger = session(connect=[endpoint(port)], config=driver_config(tmp_path, "twin.json5", "twin", "tw1n"))
        try:
            tendon = Collector(stranger, K["mtendon"])
            # the twin user puts a command the rig must never apply
            for k in range(50):
                put(stranger, K["cmd"], {"seq": k, "t": k * 0.01, "h": [3e-3, 0.0, 0.0, 0.0]})
                time.sleep(0.002)
            assert tendon.wait_count(20, 5), "the twin user may observe"
            # the driver's commands are applied
            u = np.zeros(301, dtype=[("time", "f8"), ("h1", "f8"), ("h2", "f8"), ("h3", "f8"), ("h4", "f8")])
            u["time"] = np.arange(301) * DT
            u["h1"] = 1e-3
            res = drive(version, port, 300, inputs=u,
                        extra={"zenoh_config": driver_config(tmp_path, "driver.json5", "driver", "s3cret"), "realtime": True})
            time.sleep(0.1)
            hs = [x["h"][0] for x in tendon.snapshot()]
        finally:
            stranger.close()
        out, _ = rig.stop()
    assert 3e-3 not in hs, "a stranger moved the rig"
    assert 1e-3 in hs, "the driver moves the rig"
    assert res["meas_h1"][-1] == 1e-3
    summary = json.loads(out.strip().splitlines()[-1])
    assert summary["commands_received"] == 300, summary


# ---------------------------------------------------------------- the twin service


def twin_against_rig(rig_args: list[str], seconds: float = 2.0, version: str = "2.0",
                     twin_args: tuple[str, ...] = (), noise: bool = False) -> dict:
    """`tendon-joint twin` (with the FMI `version` FMU, and `twin_args`) shadows a virtual rig that
    a Python driver steers with the paper's sine; the rig's tracker noise only with `noise`."""
    return twins_against_rig(rig_args, [twin_args], seconds, version, noise)[0]


def twins_against_rig(rig_args: list[str], twin_arg_sets: list[tuple[str, ...]], seconds: float = 2.0,
                      version: str = "2.0", noise: bool = False) -> list[dict]:
    """[`twin_against_rig`] with one twin per entry of `twin_arg_sets`, all shadowing the same rig
    session side by side (the same commands, the same samples and tracker noise, the same span):
    their summaries, in that order."""
    port = free_port()
    u = sine(int(seconds * 1000))
    quiet = [] if noise else ["--no-tracker-noise"]
    with Rig("--listen", endpoint(port), "--rate", "1000", *quiet, "--mu-s", "0", "--mu-k", "0",
             *rig_args, duration=30):
        twins = [subprocess.Popen([str(RIG_BIN), "twin", "--fmu", str(fmu_path(version)), "--connect", endpoint(port),
                                   "--duration", str(seconds + 1.5), "--json", *args],
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
                 for args in twin_arg_sets]
        s = session(connect=[endpoint(port)])
        ends = []
        try:
            # peers do not forward between other peers, so the twins' tokens are not visible here
            # (each talks to the rig only): give the twins time to open their sessions
            time.sleep(1.0)
            for twin in twins:
                assert twin.poll() is None, twin.stderr.read()
            pub = s.declare_publisher(K["cmd"], congestion_control=zenoh.CongestionControl.BLOCK)
            pace(len(u), DT,
                 lambda k: put(pub, {"seq": k, "t": k * DT, "h": [float(u[f"h{j}"][k]) for j in range(1, 5)]}))
            ends = [twin.communicate(timeout=30) for twin in twins]
        finally:
            s.close()
            for twin in twins:
                if twin.poll() is None:
                    twin.kill()
    summaries = []
    for twin, (out, err) in zip(twins, ends):
        assert twin.returncode == 0, err[-2000:]
        summaries.append(json.loads(out))
    return summaries


def test_the_twin_service_follows_the_rig_and_sees_its_layout_error():
    exact = twin_against_rig([])
    off = twin_against_rig(["--layout-error", "0.001", "--seed", "3"])
    for summary in (exact, off):
        assert summary["error"] is None, summary
        assert summary["fresh_steps"] > 1500, summary
        assert summary["rig_not_alive_steps"] == 0, summary
    rms = lambda s: max(a["rms"] for a in s["residual"])  # noqa: E731
    # the same model on both sides: the residual is timing only; a 1 mm layout error shows
    assert rms(exact) < math.radians(0.2), exact
    assert rms(off) > 3 * rms(exact), (rms(off), rms(exact))


def test_the_twin_service_runs_the_fmi3_fmu_as_well():
    # the fmi crate's importer reads dist/3.0 unmodified, so the twin takes either standard
    fmi2 = twin_against_rig([])
    fmi3 = twin_against_rig([], version="3.0")
    for summary in (fmi2, fmi3):
        assert summary["error"] is None, summary
        assert summary["fresh_steps"] > 1500, summary
        assert summary["rig_not_alive_steps"] == 0, summary
    rms = lambda s: max(a["rms"] for a in s["residual"])  # noqa: E731
    assert rms(fmi3) < math.radians(0.2), fmi3


def hidden_truth(tmp_path, *extra: str) -> Path:
    """`tendon-joint truth --seed 3` without friction (and `extra`): points off by up to 1 mm,
    offsets up to 0.5 mm, EA -30 %, B x2."""
    truth = tmp_path / "truth.toml"
    r = subprocess.run([str(RIG_BIN), "truth", "--seed", "3", "--friction", "0", "0", *extra, "--out", str(truth)],
                       capture_output=True, text=True, timeout=60, check=False)
    assert r.returncode == 0, r.stderr
    return truth


def twin_rms(truth: Path, params: Path | None) -> float:
    """The largest per-angle RMS residual of a twin (with `--params params`, or the FMU's own)
    shadowing a virtual rig that runs `truth`."""
    summary = twin_against_rig(["--truth", str(truth)], twin_args=("--params", str(params)) if params else ())
    assert summary["error"] is None, summary
    assert summary["fresh_steps"] > 1500, summary
    return max(a["rms"] for a in summary["residual"])


def test_the_twin_with_the_rigs_params_file_predicts_it(tmp_path):
    # `twin --params` sets the rig's hidden truth in the FMU
    truth = hidden_truth(tmp_path)
    nominal, told = twin_rms(truth, None), twin_rms(truth, truth)
    assert told < math.radians(0.2), told
    assert nominal > 5 * told, (nominal, told)


def test_the_twin_compares_through_the_params_files_registration(tmp_path):
    # the virtual rig's tracker sees the joint through a registration (base and marker each turned
    # by 4 deg about a random axis): `twin --params` sets it in the FMU (reg_base_*, reg_marker_*),
    # and both the FMU's twin/residual and the twin's summary compare measured/joint with the
    # prediction as the tracker sees it
    truth = hidden_truth(tmp_path, "--registration", "4")
    # the same rig without the registration: the layout, offsets, EA and B, in the joint's frames
    unregistered = tmp_path / "unregistered.toml"
    unregistered.write_text(re.sub(r"(?ms)^\[registration\].*?(?=^\[|\Z)", "", truth.read_text()))
    assert "registration" in truth.read_text() and "registration" not in unregistered.read_text()
    told, blind = twin_rms(truth, truth), twin_rms(truth, unregistered)
    assert told < math.radians(0.2), told
    # 4 deg at each end: the registration alone is degrees of residual
    assert blind > math.radians(1.0), blind
