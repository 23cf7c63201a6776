"""`tendon-joint record` and `calibrate` on its MCAP file (issue 12): a virtual rig running a hidden
truth (`rig --truth`, lockstep), driven through an excitation (`excite`), recorded into MCAP; the
file is read by the official `mcap` Python reader, and calibrated."""

from __future__ import annotations

import csv
import json
import math
import subprocess
import time
from pathlib import Path

import pytest
from mcap.reader import make_reader

from zenoh_util import RIG_BIN, Rig, Service, calibration_session, cli, client_session, free_port, keys, put, stop_all

K = keys()
TRUTH_KEY = "tendonjoint/rig0/truth/joint"


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    d = tmp_path_factory.mktemp("record")
    truth, cmd, ep, client = calibration_session(d, 8)
    with open(cmd) as f:
        rows = [[float(x) for x in row] for row in list(csv.reader(f))[1:]]
    out = d / "run.mcap"
    procs: list[Service] = []
    try:
        procs.append(router := Service("router", "--listen", ep, "--duration", "120", "--json"))
        procs.append(rig := Service("rig", "--connect", ep, "--config", str(client), "--lockstep", "--truth",
                                    str(truth), "--seed", "5", "--watchdog", "30", "--duration", "120",
                                    "--json-summary"))
        procs.append(rec := Service("record", "--connect", ep, "--config", str(client), "--out", str(out),
                                    "--duration", "120"))
        s = client_session(ep)
        pub = s.declare_publisher(K["cmd"])
        time.sleep(0.5)  # the routes of the recorder and the driver through the router
        for seq, row in enumerate(rows):
            put(pub, {"seq": seq, "t": row[0], "h": row[1:5]})
            if seq % 5 == 0:
                time.sleep(0.005)  # about the rig's 1 kHz: measured/* are Drop, a burst loses many
        time.sleep(1.0)
        summary = rec.last_json()
        rig_summary = rig.last_json()
        s.close()
        router.stop()
    finally:
        stop_all(procs)
    assert rig_summary["commands_accepted"] == len(rows), rig_summary
    return d, truth, out, rows, summary


def test_the_mcap_reader_reads_every_channel_and_message(recording):
    d, _, out, rows, summary = recording
    with open(out, "rb") as f:
        reader = make_reader(f)
        s = reader.get_summary()
        topics = {c.topic: c for c in s.channels.values()}
        for key in (K["cmd"], K["mtendon"], K["mjoint"], TRUTH_KEY, K["state"], K["residual"], K["fault"]):
            assert key in topics, key
            c = topics[key]
            assert c.message_encoding == "json"
            schema = s.schemas[c.schema_id]
            assert schema.encoding == "jsonschema"
            js = json.loads(schema.data)
            assert js["type"] == "object" and "t" in js["properties"] and "seq" in js["required"]
        counts: dict[str, int] = {}
        for schema, channel, message in reader.iter_messages():
            if channel.message_encoding == "cdr":  # the ROS 2 channels: the next test
                counts[channel.topic] = counts.get(channel.topic, 0) + 1
                continue
            p = json.loads(message.data)
            for field in json.loads(schema.data)["required"]:
                assert field in p, (channel.topic, field)
            assert message.publish_time == round(p["t"] * 1e9)
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
    # what the recorder says it wrote is what the reader finds, key by key
    assert counts == summary["written"]
    assert summary["malformed"] == {}
    assert counts[K["cmd"]] == len(rows)  # cmd/tendon is reliable (Block)
    for key in (K["mtendon"], K["mjoint"], TRUTH_KEY):
        assert 0 < counts[key] <= len(rows), key  # one per command in lockstep, Drop under load


ROS2_TOPICS = {  # ROS 2 topic: (the native key it mirrors, its names)
    "/rig0/joint_states": (K["mjoint"], ["theta1", "theta2", "theta3"]),
    "/rig0/tendon_states": (K["mtendon"], ["h1", "h2", "h3", "h4"]),
    "/rig0/tendon_commands": (K["cmd"], ["h1", "h2", "h3", "h4"]),
    "/rig0/twin/joint_states": (K["state"], ["theta1", "theta2", "theta3"]),
    "/rig0/twin/residual": (K["residual"], ["theta1", "theta2", "theta3"]),
}


def test_the_ros2_channels_decode_with_mcap_ros2_and_rosbags_and_mirror_the_json_ones(recording):
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.typesys import Stores, get_typestore

    _, _, out, _, _ = recording
    store = get_typestore(Stores.ROS2_JAZZY)
    factory = DecoderFactory()
    with open(out, "rb") as f:
        reader = make_reader(f)
        s = reader.get_summary()
        ros = {c.topic: c for c in s.channels.values() if c.message_encoding == "cdr"}
        assert set(ros) == set(ROS2_TOPICS)
        for c in ros.values():
            schema = s.schemas[c.schema_id]
            assert (schema.name, schema.encoding) == ("sensor_msgs/msg/JointState", "ros2msg")
        native: dict[tuple[str, int], dict] = {}
        cdr: list[tuple[str, int, bytes, object]] = []
        for schema, channel, message in reader.iter_messages():
            if channel.message_encoding == "json":
                native[(channel.topic, message.publish_time)] = json.loads(message.data)
            else:
                decoded = factory.decoder_for("cdr", schema)(message.data)
                cdr.append((channel.topic, message.publish_time, message.data, decoded))
    seen: dict[str, int] = {}
    last: dict[str, tuple[float, list[float]]] = {}
    for topic, publish_time, data, m in cdr:
        key, names = ROS2_TOPICS[topic]
        p = native[(key, publish_time)]  # every ROS 2 message mirrors a JSON one at the same time
        # the independent reader, rosbags, decodes the same bytes to the same message
        r = store.deserialize_cdr(data, "sensor_msgs/msg/JointState")
        assert list(r.name) == list(m.name) == names
        assert list(r.position) == list(m.position)
        assert m.header.frame_id == "socket"
        assert m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec == publish_time
        want = p["h"] if "h" in p else p["theta"] if "theta" in p else p["dtheta"]
        assert list(m.position) == want
        assert list(m.effort) == []
        if topic.endswith("joint_states"):
            # velocities: the backward difference of the positions (docs/protocol.md)
            if topic in last:
                t0, x0 = last[topic]
                dt = p["t"] - t0
                assert list(m.velocity) == pytest.approx([(x - y) / dt for x, y in zip(want, x0)], rel=1e-9)
            else:
                assert list(m.velocity) == []
            last[topic] = (p["t"], want)
        seen[topic] = seen.get(topic, 0) + 1
    for topic in ("/rig0/joint_states", "/rig0/tendon_states", "/rig0/tendon_commands"):
        key = ROS2_TOPICS[topic][0]
        assert seen[topic] == sum(1 for k, _ in native if k == key) > 0, topic


def test_calibrate_reads_the_mcap_and_fits_the_truth(recording):
    d, truth, out, rows, _ = recording
    plots = [d / "residuals.png", d / "estimates.svg"]
    r = cli("--json", "calibrate", str(out), "--out", str(d / "rig.toml"), "--truth", str(truth),
            "--plot", str(plots[0]), "--plot-estimates", str(plots[1]))
    assert r.returncode == 0, r.stderr
    rep = json.loads(r.stdout)
    # the plots: a PNG of the angles, and an SVG with a row per determined estimate
    assert rep["also_written"] == [str(p) for p in plots]
    assert plots[0].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and plots[0].stat().st_size > 20_000
    svg = plots[1].read_text()
    determined = [e["name"] for e in rep["estimates"] if e["value"] is not None]
    assert svg.startswith("<svg") and all(f"\n{n} (" in svg for n in determined), determined
    with open(out, "rb") as f:
        joints = sum(1 for _ in make_reader(f).iter_messages(topics=[K["mjoint"]]))
    # every measured/joint within the span of the measured/tendon samples is a frame
    assert 0.5 * joints < rep["frames"] <= joints and rep["skipped"] == 0
    for before, after in zip(rep["residual_before_deg"], rep["residual_after_deg"]):
        assert after < before
    # the gravity moment is not seen by this recording: reported, not invented
    mc = next(e for e in rep["estimates"] if e["name"] == "mc_x")
    assert mc["value"] is None and mc["standard_error"] is None
    # EA is reported undetermined, or near its truth. (Until 2026-12-24 it once came out
    # "determined" at 1,772 N against the truth's 4,200, before the solver's Jacobian through
    # Huber's loss was mended: docs/calibration.md, "Where the solver stopped".)
    ea = next(e for e in rep["estimates"] if e["name"] == "EA")
    assert ea["value"] is None or abs(ea["deviation_in_standard_errors"]) <= 3.0, ea
    assert (d / "rig.toml").read_text().startswith("# calibrated by `tendon-joint calibrate")


def test_with_the_stiffness_known_every_determined_estimate_is_within_3_se(recording):
    """With EA, B and m c known (the truth's), the points and offsets the recording determines
    are within 3 standard errors of the truth. With them unknown, the prior that holds them near
    nominal biases the rest (docs/calibration.md), so this is checked with them known."""
    d, truth, out, _, _ = recording
    known = d / "known.toml"  # the prototype with the truth's EA and B, nominal points and offsets
    r = cli("truth", "--point", "0", "--offset", "0", "--ea-factor", "0.7", "--damping-factor", "2",
            "--friction", "0", "0", "--out", str(known))
    assert r.returncode == 0, r.stderr
    r = cli("--json", "calibrate", str(out), "--params", str(known), "--fix", "EA", "--fix", "B", "--fix", "mc",
            "--out", str(d / "rig-known.toml"), "--truth", str(truth))
    assert r.returncode == 0, r.stderr
    rep = json.loads(r.stdout)
    assert [e["name"] for e in rep["estimates"] if e["name"] in ("EA", "B") or e["name"].startswith("mc")] == []
    determined = [e for e in rep["estimates"] if e["value"] is not None]
    assert len(determined) >= 5, determined
    for e in determined:
        assert abs(e["deviation_in_standard_errors"]) <= 3.0, e
    for before, after in zip(rep["residual_before_deg"], rep["residual_after_deg"]):
        assert after < before


def test_broken_recordings_are_errors_that_name_the_file(recording):
    d, _, out, _, _ = recording
    data = out.read_bytes()
    cut = d / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    r = cli("calibrate", str(cut), "--out", str(d / "x.toml"))
    assert r.returncode != 0 and "cut.mcap: broken at byte" in r.stderr, r.stderr
    r = cli("calibrate", str(out), "--rig-id", "other", "--out", str(d / "x.toml"))
    assert r.returncode != 0 and "tendonjoint/other/measured/tendon" in r.stderr, r.stderr
    junk = d / "junk.mcap"
    junk.write_bytes(b"not an mcap file at all")
    r = cli("calibrate", str(junk), "--out", str(d / "x.toml"))
    assert r.returncode != 0 and "junk.mcap" in r.stderr, r.stderr


def test_drive_refuses_a_file_beyond_the_limits_and_sends_nothing(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("t,h1,h2,h3,h4\n0,0,0,0,0\n0.001,0,0.0002,0,0\n")  # 0.2 m/s on h2
    port = free_port()
    with Rig("--listen", f"tcp/127.0.0.1:{port}", "--json-summary", duration=20) as rig:
        r = cli("drive", str(bad), "--connect", f"tcp/127.0.0.1:{port}")
        assert r.returncode != 0
        assert "t = 0.001 s: h2 moves at" in r.stderr and "nothing was sent" in r.stderr, r.stderr
        out, _ = rig.stop()
    assert json.loads(out.strip().splitlines()[-1])["commands_received"] == 0


def test_drive_plays_a_file_in_real_time(tmp_path):
    cmd = tmp_path / "cmd.csv"
    r = cli("excite", "--duration", "4.5", "--ramp", "1", "--out", str(cmd))
    assert r.returncode == 0, r.stderr
    n = len(cmd.read_text().splitlines()) - 1
    port = free_port()
    with Rig("--listen", f"tcp/127.0.0.1:{port}", "--json-summary", duration=30) as rig:
        start = time.monotonic()
        r = cli("drive", str(cmd), "--connect", f"tcp/127.0.0.1:{port}")
        wall = time.monotonic() - start
        assert r.returncode == 0, r.stderr
        time.sleep(0.3)
        out, _ = rig.stop()
    d = json.loads(r.stdout)
    assert d["sent"] == d["of"] == n
    assert wall >= 4.5  # paced by the file's times, not as fast as it can
    s = json.loads(out.strip().splitlines()[-1])
    assert s["commands_received"] == n and s["commands_rejected"] == 0 and s["lost"] == 0


def test_the_rig_publishes_measured_joint_at_the_trackers_rate():
    """`rig --tracker-rate 20 --rate 1000`: measured/joint on the tracker's 20 Hz clock and
    measured/tendon at every 1 ms step, as a real rig with the paper's tracker would; a tracker
    faster than --rate is refused by name."""
    out = cli("rig", "--listen", f"tcp/127.0.0.1:{free_port()}", "--duration", "2", "--rate", "1000",
              "--tracker-rate", "20", "--json-summary", timeout=60)
    assert out.returncode == 0, out.stderr
    summary = json.loads(out.stdout.strip().splitlines()[-1])
    t = summary["rig_time"]
    assert t > 1.0, summary
    assert abs(summary["samples_measured_joint"] - 20 * t) <= 1.5, summary
    assert abs(summary["samples_measured_tendon"] - 1000 * t) <= 1.5, summary
    bad = cli("rig", "--rate", "100", "--tracker-rate", "200", "--duration", "1", timeout=60)
    assert bad.returncode != 0
    assert "--tracker-rate = 200" in bad.stderr, bad.stderr
