"""ROS 2 over Zenoh (`rig --protocol ros2`), checked without a ROS installation: this file is a
ROS 2 node written against rmw_zenoh's documented wire format (Jazzy: data key expressions
`<domain>/<topic>/<type>/<RIHS01 hash>`, CDR payloads with their encapsulation header, a
33-byte attachment on every sample, liveliness tokens under `@ros2_lv`), with `rosbags` as the
independent CDR reader and writer and the source of the type hash. It commands the rig on
tendon_commands, reads joint_states and tendon_states, lists the graph as `ros2 topic list`
would, and sends bad samples that must be counted, reported on `fault` and ignored."""

from __future__ import annotations

import json
import struct
import time

import pytest
import zenoh
from rosbags.typesys import Stores, get_typestore

from zenoh_util import Collector, Rig, free_port, keys, session

STORE = get_typestore(Stores.ROS2_JAZZY)
JOINT_STATE = "sensor_msgs/msg/JointState"
HASH = STORE.hash_rihs01(JOINT_STATE)
DDS = "sensor_msgs::msg::dds_::JointState_"
K = keys()


def key(topic: str, domain: int = 0) -> str:
    """rmw_zenoh's data key of a fully qualified topic name."""
    return f"{domain}/{topic.strip('/')}/{DDS}/{HASH}"


def joint_state(names: list[str], position: list[float], t: float) -> bytes:
    Msg = STORE.types[JOINT_STATE]
    Header = STORE.types["std_msgs/msg/Header"]
    Time = STORE.types["builtin_interfaces/msg/Time"]
    import numpy as np

    m = Msg(header=Header(stamp=Time(sec=int(t), nanosec=round((t % 1) * 1e9)), frame_id="driver"),
            name=names, position=np.array(position, dtype=np.float64),
            velocity=np.array([], dtype=np.float64), effort=np.array([], dtype=np.float64))
    return bytes(STORE.serialize_cdr(m, JOINT_STATE))


def attachment(seq: int, gid: bytes = bytes(range(16))) -> bytes:
    return struct.pack("<qq", seq, time.time_ns()) + b"\x10" + gid


class Ros2Collector(Collector):
    """Samples of one ROS 2 key, raw: (CDR payload, attachment or None)."""

    def decode(self, sample):
        att = sample.attachment
        return bytes(sample.payload.to_bytes()), bytes(att.to_bytes()) if att is not None else None


@pytest.fixture
def ros_rig():
    port = free_port()
    rig = Rig("--listen", f"tcp/127.0.0.1:{port}", "--protocol", "ros2", "--lockstep", "--json-summary",
              "--no-tracker-noise", "--watchdog", "30", duration=40)
    try:
        assert "ROS 2, domain 0, /rig0" in rig.ready_line, rig.ready_line
        s = session(connect=[f"tcp/127.0.0.1:{port}"])
        yield rig, s
        s.close()
    finally:
        rig.stop()


def test_the_type_hash_is_rosbags(ros_rig):
    # the key the rig uses carries the hash rosbags computes for Jazzy's JointState
    _, s = ros_rig
    replies = list(s.liveliness().get("@ros2_lv/**", timeout=5.0))
    assert replies
    assert all(HASH in str(r.ok.key_expr) for r in replies if "/MP/" in str(r.ok.key_expr))
    assert HASH == "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e"


def test_the_graph_lists_the_node_its_publishers_and_its_subscription(ros_rig):
    _, s = ros_rig
    deadline = time.monotonic() + 5
    tokens: list[str] = []
    while time.monotonic() < deadline and len(tokens) < 4:
        tokens = [str(r.ok.key_expr) for r in s.liveliness().get("@ros2_lv/0/**", timeout=2.0)]
    parts = [t.split("/") for t in tokens]
    nodes = [p for p in parts if p[5] == "NN"]
    assert len(nodes) == 1, tokens
    node = nodes[0]
    # @ros2_lv / domain / zid / nid / id / NN / enclave / namespace / name
    assert len(node) == 9 and node[:2] == ["@ros2_lv", "0"] and node[3] == node[4]
    assert node[6:] == ["%", "%rig0", "tendon_rig"]
    entities = {(p[5], p[9]): p for p in parts if p[5] in ("MP", "MS")}
    assert set(entities) == {("MP", "%rig0%joint_states"), ("MP", "%rig0%tendon_states"),
                             ("MS", "%rig0%tendon_commands")}, tokens
    ids = set()
    for p in entities.values():
        assert len(p) == 13
        assert p[2:4] == node[2:4]  # the node's session and id
        assert p[6:9] == node[6:9]
        assert p[10:12] == [DDS, HASH]
        assert p[12] == "::,10:,:,:,,"  # reliable, volatile, keep last 10
        ids.add(p[4])
    assert len(ids) == 3 and node[4] not in ids


def test_commands_on_tendon_commands_come_back_on_tendon_states_and_joint_states(ros_rig):
    rig, s = ros_rig
    tendon = Ros2Collector(s, key("/rig0/tendon_states"))
    joint = Ros2Collector(s, key("/rig0/joint_states"))
    time.sleep(0.3)
    pub = s.declare_publisher(key("/rig0/tendon_commands"))
    n = 50
    for i in range(n):
        t = 1.0 + 0.001 * i
        h = [2e-5 * i, 0.0, -2e-5 * i, 5e-5]  # 0.02 m/s, within the rate limit
        # names in another order than the rig's: it takes positions by name
        pub.put(joint_state(["h4", "h3", "h2", "h1"], h[::-1], t), attachment=attachment(i + 1))
        time.sleep(0.002)
    assert tendon.wait_count(n) and joint.wait_count(n)
    summary = rig.last_json()
    assert summary["commands_accepted"] == n and summary["malformed"] == 0, summary
    for items in (tendon.items, joint.items):
        gids = set()
        for i, (data, att) in enumerate(items):
            assert att is not None and len(att) == 33 and att[16] == 0x10
            seq, ts = struct.unpack("<qq", att[:16])
            assert seq == i + 1  # rmw_zenoh counts from 1, one per sample
            assert abs(ts - time.time_ns()) < 60e9
            gids.add(att[17:])
            assert data[:4] == b"\x00\x01\x00\x00"
        assert len(gids) == 1
    assert tendon.items[0][1][17:] != joint.items[0][1][17:]  # one GID per publisher
    for i, (data, _) in enumerate(tendon.items):
        m = STORE.deserialize_cdr(data, JOINT_STATE)
        assert list(m.name) == ["h1", "h2", "h3", "h4"] and m.header.frame_id == "socket"
        assert list(m.position) == [2e-5 * i, 0.0, -2e-5 * i, 5e-5]
        assert (m.header.stamp.sec, m.header.stamp.nanosec) == (1, round(1e6 * i))
    prev = None
    for data, _ in joint.items:
        m = STORE.deserialize_cdr(data, JOINT_STATE)
        assert list(m.name) == ["theta1", "theta2", "theta3"] and len(m.position) == 3
        t = m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
        if prev is None:
            assert len(m.velocity) == 0
        else:
            # the backward difference of the positions
            want = [(a - b) / (t - prev[0]) for a, b in zip(m.position, prev[1])]
            assert list(m.velocity) == pytest.approx(want, rel=1e-6, abs=1e-9)
        prev = (t, list(m.position))


def test_bad_samples_on_ros_keys_are_counted_reported_and_ignored(ros_rig):
    rig, s = ros_rig
    faults = Collector(s, K["fault"])
    tendon = Ros2Collector(s, key("/rig0/tendon_states"))
    time.sleep(0.3)
    pub = s.declare_publisher(key("/rig0/tendon_commands"))
    good = lambda i: joint_state(["h1", "h2", "h3", "h4"], [1e-4 * i, 0, 0, 0], 1.0 + 0.01 * i)  # noqa: E731
    seq = 1
    pub.put(good(0), attachment=attachment(seq))
    bad = [
        (json.dumps({"seq": 2, "t": 1.0, "h": [0, 0, 0, 0]}).encode(), attachment(2)),  # JSON on a ROS key
        (good(1), None),  # no attachment
        (good(1), b"\x01\x02\x03"),  # a malformed attachment
        (b"\x00\x01\x00\x00\xff\xff\xff\x7f", attachment(2)),  # malformed CDR
        (joint_state(["h1", "h2", "h3", "h9"], [0, 0, 0, 0], 1.01), attachment(2)),  # an unknown name
        (joint_state(["h1", "h2", "h3"], [0, 0, 0], 1.01), attachment(2)),  # a tendon missing
    ]
    for data, att in bad:
        if att is None:
            pub.put(data)
        else:
            pub.put(data, attachment=att)
        time.sleep(0.01)
    # a valid command, but of another type hash (an older JointState, say): rmw_zenoh would never
    # deliver it; the rig counts it
    wrong = key("/rig0/tendon_commands").replace(HASH, "RIHS01_" + "0" * 64)
    s.put(wrong, good(1), attachment=attachment(2))
    time.sleep(0.01)
    for i in range(1, 4):
        seq += 1
        pub.put(good(i), attachment=attachment(seq))
        time.sleep(0.01)
    assert tendon.wait_count(4)
    time.sleep(0.3)
    summary = rig.last_json()
    assert summary["malformed"] == len(bad) + 1, summary  # the bad ones, and the wrong hash
    assert summary["commands_accepted"] == 4 and summary["lost"] == 0, summary
    # the valid stream is whole: every good command came back
    positions = [list(STORE.deserialize_cdr(d, JOINT_STATE).position)[0] for d, _ in tendon.items]
    assert positions == pytest.approx([0.0, 1e-4, 2e-4, 3e-4])
    kinds = [f["kind"] for f in faults.snapshot()]
    assert "malformed" in kinds, kinds
    details = " ".join(f["detail"] for f in faults.snapshot() if f["kind"] == "malformed")
    assert "tendon_commands" in details, details


def test_the_twin_shadows_a_ros2_rig_and_publishes_on_ros2(tmp_path):
    """rig and twin both --protocol ros2, through a router (each a client, as rmw_zenoh's nodes
    are): this node drives the paper's sine on tendon_commands; the twin (the FMI 2.0 FMU with
    zenoh_protocol = ros2) follows tendon_states and joint_states, and what it publishes on
    twin/joint_states and twin/residual decodes, carries its attachment, and matches the rig."""
    from conftest import fmu_path, read_inputs
    from zenoh_util import RIG_BIN, Service, client_session, pace, stop_all
    import subprocess

    u = read_inputs()[:2000]  # the paper's sine, 2 s at 1 ms
    ep = f"tcp/127.0.0.1:{free_port()}"
    client = tmp_path / "client.json5"
    client.write_text('{ mode: "client" }\n')
    procs = []
    try:
        procs.append(router := Service("router", "--listen", ep, "--duration", "60", "--json"))
        procs.append(rig := Rig("--connect", ep, "--config", str(client), "--protocol", "ros2", "--rate", "1000",
                                "--no-tracker-noise", "--mu-s", "0", "--mu-k", "0", "--json-summary", duration=40))
        twin = subprocess.Popen([str(RIG_BIN), "twin", "--fmu", str(fmu_path("2.0")), "--connect", ep, "--config",
                                 str(client), "--protocol", "ros2", "--duration", "4.5", "--json"],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        s = client_session(ep)
        state = Ros2Collector(s, key("/rig0/twin/joint_states"))
        residual = Ros2Collector(s, key("/rig0/twin/residual"))
        time.sleep(1.5)
        assert twin.poll() is None, twin.stderr.read()
        tokens = [str(r.ok.key_expr) for r in s.liveliness().get("@ros2_lv/0/**", timeout=2.0)]
        twin_tokens = [t.split("/") for t in tokens if "/tendon_twin" in t]
        assert sorted((p[5], p[9]) for p in twin_tokens if len(p) == 13) == [
            ("MP", "%rig0%twin%joint_states"), ("MP", "%rig0%twin%residual"),
            ("MS", "%rig0%joint_states"), ("MS", "%rig0%tendon_states")], tokens
        pub = s.declare_publisher(key("/rig0/tendon_commands"), congestion_control=zenoh.CongestionControl.BLOCK)
        pace(len(u), 1e-3, lambda k: pub.put(
            joint_state(["h1", "h2", "h3", "h4"], [float(u[f"h{j}"][k]) for j in range(1, 5)], 1e-3 * k),
            attachment=attachment(k + 1)))
        out, err = twin.communicate(timeout=30)
        assert twin.returncode == 0, err[-2000:]
        summary = json.loads(out)
        rig_summary = rig.last_json()
        s.close()
    finally:
        stop_all(procs)
    assert rig_summary["commands_accepted"] == len(u) and rig_summary["malformed"] == 0, rig_summary
    assert summary["error"] is None and summary["fresh_steps"] > 1500, summary
    # the same model on both sides, no tracker noise: the residual is timing only (as natively)
    assert max(a["rms"] for a in summary["residual"]) < 0.2 * 3.141592653589793 / 180, summary
    assert state.wait_count(1500, timeout=1) and residual.wait_count(1500, timeout=1)
    for items in (state.items, residual.items):
        seqs = [struct.unpack("<q", att[:8])[0] for _, att in items]
        # every sample since this node subscribed, in order, numbered from 1 by the twin
        assert seqs[0] >= 1 and seqs == list(range(seqs[0], seqs[0] + len(seqs)))
    moved = max(abs(STORE.deserialize_cdr(d, JOINT_STATE).position[0]) for d, _ in state.items)
    assert moved > 0.2  # the sine's 20 deg on theta1 reached the twin
    for d, _ in residual.items[-500:]:
        m = STORE.deserialize_cdr(d, JOINT_STATE)
        assert list(m.name) == ["theta1", "theta2", "theta3"] and max(abs(x) for x in m.position) < 0.02


def test_record_from_a_ros2_rig_writes_native_and_ros2_channels(tmp_path):
    """`record --protocol ros2` on a ROS 2 rig: tendon_states, tendon_commands and joint_states
    come back as measured/tendon, cmd/tendon and measured/joint JSON (q from the angles), beside
    their ROS 2 channels, so that `calibrate` reads the file as a native one."""
    import numpy as np
    import tendon_joint as tj
    from mcap.reader import make_reader
    from zenoh_util import Service, client_session, stop_all

    ep = f"tcp/127.0.0.1:{free_port()}"
    client = tmp_path / "client.json5"
    client.write_text('{ mode: "client" }\n')
    out = tmp_path / "ros.mcap"
    n = 200
    procs = []
    try:
        procs.append(Service("router", "--listen", ep, "--duration", "60", "--json"))
        procs.append(Rig("--connect", ep, "--config", str(client), "--protocol", "ros2", "--lockstep",
                         "--no-tracker-noise", "--watchdog", "30", duration=40))
        procs.append(rec := Service("record", "--connect", ep, "--config", str(client), "--out", str(out),
                                    "--protocol", "ros2", "--duration", "30"))
        s = client_session(ep)
        time.sleep(0.8)
        pub = s.declare_publisher(key("/rig0/tendon_commands"), congestion_control=zenoh.CongestionControl.BLOCK)
        for i in range(n):
            pub.put(joint_state(["h1", "h2", "h3", "h4"], [1e-5 * i, 0, -1e-5 * i, 0], 1.0 + 1e-3 * i),
                    attachment=attachment(i + 1))
            time.sleep(0.002)
        time.sleep(0.8)
        summary = rec.last_json()
        s.close()
    finally:
        stop_all(procs)
    assert summary["dropped"] == 0 and summary["ros2_refused"] == 0, summary
    with open(out, "rb") as f:
        msgs = [(c.topic, m, c.message_encoding) for _, c, m in make_reader(f).iter_messages()]
    count = lambda topic: sum(1 for t, _, _ in msgs if t == topic)  # noqa: E731
    for native, ros in ((K["cmd"], "/rig0/tendon_commands"), (K["mtendon"], "/rig0/tendon_states"),
                        (K["mjoint"], "/rig0/joint_states")):
        assert count(native) == count(ros) == n, (native, count(native), count(ros))
    cmds = [json.loads(m.data) for t, m, _ in msgs if t == K["cmd"]]
    assert [c["seq"] for c in cmds] == list(range(1, n + 1))  # the attachments' sequence numbers
    assert [c["h"][0] for c in cmds] == pytest.approx([1e-5 * i for i in range(n)])
    for t, m, _ in msgs:
        if t == K["mjoint"]:
            p = json.loads(m.data)
            want = tj.quaternion_from_angles(np.array(p["theta"]))
            assert np.allclose(p["q"], want, atol=1e-12) or np.allclose(p["q"], -want, atol=1e-12)


def test_the_fmu_drives_a_ros2_rig_in_both_fmi_versions():
    """The FMU in drive mode with zenoh_protocol = ros2 (under fmpy): its h inputs go out on
    tendon_commands, the ROS 2 rig follows them, and its tendon_states and joint_states come back
    as meas_h and meas_theta."""
    import numpy as np
    from fmpy import simulate_fmu
    from conftest import fmu_path, read_inputs

    n = 600
    u = read_inputs()[: n + 1]
    for version in ("2.0", "3.0"):
        port = free_port()
        rig = Rig("--listen", f"tcp/127.0.0.1:{port}", "--protocol", "ros2", "--rate", "500", "--json-summary",
                  duration=30)
        try:
            res = simulate_fmu(str(fmu_path(version)), fmi_type="CoSimulation", stop_time=n * 1e-3, step_size=1e-3,
                               output_interval=1e-3, input=u,
                               start_values={"zenoh_mode": "drive", "zenoh_connect": f"tcp/127.0.0.1:{port}",
                                             "zenoh_protocol": "ros2", "rig_timeout": 2.0, "realtime": True},
                               output=["theta1", "meas_theta1", "meas_h1", "meas_age", "rig_alive"])
            summary = rig.last_json()
        finally:
            rig.stop()
        assert summary["commands_accepted"] >= n - 1 and summary["malformed"] == 0, (version, summary)
        last = res[-1]
        assert bool(last["rig_alive"]) and last["meas_age"] < 0.1, (version, last)
        sent = np.interp(np.arange(n) * 1e-3, u["time"], u["h1"])
        assert np.min(np.abs(sent[-200:] - last["meas_h1"])) < 1e-15, version
        assert max(abs(r["meas_theta1"]) for r in res) > 0.03, version  # the rig moved with them
