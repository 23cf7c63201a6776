"""`tendon-joint replay run.mcap`: a recording of a live session (a virtual rig driven with the
paper's sine, a twin shadowing it, `record`) is played back on Zenoh; a fresh twin shadowing the
replay predicts what the live twin predicted, sample by sample at the same rig time; and the
replay in ROS 2 publishes the recorded measurements as JointState."""

from __future__ import annotations

import json
import struct
import subprocess
import time

import pytest
import zenoh
from mcap.reader import make_reader
from rosbags.typesys import Stores, get_typestore

from conftest import fmu_path, read_inputs
from zenoh_util import RIG_BIN, Collector, Rig, Service, client_session, free_port, keys, pace, put, stop_all

K = keys()
SECONDS = 2.0


def twin(ep: str, client, seconds: float, *extra: str) -> subprocess.Popen:
    return subprocess.Popen([str(RIG_BIN), "twin", "--fmu", str(fmu_path("2.0")), "--connect", ep, "--config",
                             str(client), "--duration", str(seconds), "--json", *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


@pytest.fixture(scope="module")
def live(tmp_path_factory):
    d = tmp_path_factory.mktemp("replay")
    client = d / "client.json5"
    client.write_text('{ mode: "client" }\n')
    ep = f"tcp/127.0.0.1:{free_port()}"
    out = d / "live.mcap"
    u = read_inputs()[: int(SECONDS * 1000)]
    procs = []
    try:
        procs.append(Service("router", "--listen", ep, "--duration", "60", "--json"))
        procs.append(Rig("--connect", ep, "--config", str(client), "--rate", "1000", "--no-tracker-noise",
                         "--mu-s", "0", "--mu-k", "0", duration=30))
        procs.append(rec := Service("record", "--connect", ep, "--config", str(client), "--out", str(out),
                                    "--duration", "30"))
        tw = twin(ep, client, SECONDS + 2.5)
        s = client_session(ep)
        time.sleep(1.0)
        pub = s.declare_publisher(K["cmd"], congestion_control=zenoh.CongestionControl.BLOCK)
        pace(len(u), 1e-3,
             lambda k: put(pub, {"seq": k, "t": k * 1e-3, "h": [float(u[f"h{j}"][k]) for j in range(1, 5)]}))
        tw_out, tw_err = tw.communicate(timeout=30)
        assert tw.returncode == 0, tw_err[-2000:]
        time.sleep(0.3)
        rec_summary = rec.last_json()
        s.close()
    finally:
        stop_all(procs)
    assert rec_summary["dropped"] == 0, rec_summary
    return d, client, out, json.loads(tw_out)


def recorded(path, topic: str) -> list[dict]:
    with open(path, "rb") as f:
        return [json.loads(m.data) for _, _, m in make_reader(f).iter_messages(topics=[topic])]


def test_a_twin_on_the_replay_predicts_what_the_live_twin_did(live):
    d, client, out, live_summary = live
    assert live_summary["error"] is None and live_summary["fresh_steps"] > 1500, live_summary
    measured = recorded(out, K["mtendon"])
    span = measured[-1]["t"] - measured[0]["t"]
    ep = f"tcp/127.0.0.1:{free_port()}"
    procs = []
    try:
        procs.append(Service("router", "--listen", ep, "--duration", "60", "--json"))
        s = client_session(ep)
        states = Collector(s, K["state"])
        tw = twin(ep, client, span + 3.0)
        time.sleep(1.0)
        r = subprocess.run([str(RIG_BIN), "replay", str(out), "--connect", ep, "--config", str(client)],
                           capture_output=True, text=True, timeout=60, check=False)
        assert r.returncode == 0, r.stderr
        summary = json.loads(r.stdout.strip().splitlines()[-1])
        tw_out, tw_err = tw.communicate(timeout=30)
        assert tw.returncode == 0, tw_err[-2000:]
        s.close()
    finally:
        stop_all(procs)
    assert summary["published"][K["mtendon"]] == len(measured), summary
    assert summary["published"][K["mjoint"]] == len(recorded(out, K["mjoint"])), summary
    # the replay keeps the recording's timing: its wall time is its rig-time span
    assert summary["duration"] == pytest.approx(span, abs=0.25), summary
    replayed = {round(p["t"], 6): p["theta"] for p in states.snapshot()}
    original = {round(p["t"], 6): p["theta"] for p in recorded(out, K["state"])}
    common = sorted(set(replayed) & set(original))
    assert len(common) > 1500, (len(common), len(replayed), len(original))
    worst = max(max(abs(a - b) for a, b in zip(replayed[t], original[t])) for t in common)
    moved = max(abs(original[t][0]) for t in common)
    print(f"\n{len(common)} predictions at the same rig time: largest difference {worst:.3e} rad "
          f"(theta1 reached {moved:.3f} rad)")
    assert moved > 0.2
    assert worst <= 1e-9


def test_the_replay_in_ros2_publishes_the_recorded_measurements(live):
    d, client, out, _ = live
    store = get_typestore(Stores.ROS2_JAZZY)
    h = store.hash_rihs01("sensor_msgs/msg/JointState")
    key = f"0/rig0/joint_states/sensor_msgs::msg::dds_::JointState_/{h}"
    joints = recorded(out, K["mjoint"])
    ep = f"tcp/127.0.0.1:{free_port()}"
    got: list[tuple[bytes, bytes]] = []
    procs = []
    try:
        procs.append(Service("router", "--listen", ep, "--duration", "60", "--json"))
        s = client_session(ep)
        sub = s.declare_subscriber(key, lambda x: got.append((bytes(x.payload.to_bytes()),
                                                             bytes(x.attachment.to_bytes()))))
        time.sleep(0.3)
        r = subprocess.run([str(RIG_BIN), "replay", str(out), "--connect", ep, "--config", str(client),
                            "--protocol", "ros2", "--speed", "4"],
                           capture_output=True, text=True, timeout=60, check=False)
        assert r.returncode == 0, r.stderr
        time.sleep(0.3)
        sub.undeclare()
        s.close()
    finally:
        stop_all(procs)
    summary = json.loads(r.stdout.strip().splitlines()[-1])
    span = joints[-1]["t"] - joints[0]["t"]
    assert summary["duration"] == pytest.approx(span / 4, abs=0.25), summary  # four times faster
    assert len(got) == len(joints)
    by_t = sorted(joints, key=lambda p: p["t"])
    for (data, att), p in zip(got, by_t):
        m = store.deserialize_cdr(data, "sensor_msgs/msg/JointState")
        assert list(m.position) == p["theta"]
        assert m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 == pytest.approx(p["t"], abs=1e-9)
        assert len(att) == 33
    assert [struct.unpack("<q", a[:8])[0] for _, a in got] == list(range(1, len(got) + 1))
