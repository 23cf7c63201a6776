"""`twin --foxglove HOST:PORT`: the twin's live view on the Foxglove WebSocket protocol, read by a
client written against the protocol's spec (foxglove/ws-protocol, subprotocol foxglove.sdk.v1)
with the `websockets` package: it is advertised the measured and predicted JointState (ROS 2
schema, CDR, decoded by `rosbags`) and the transforms (foxglove.FrameTransforms, JSON),
subscribes, and receives both while a virtual rig follows the paper's sine."""

from __future__ import annotations

import json
import socket
import math
import struct
import subprocess
import threading
import time

import numpy as np
import tendon_joint as tj
import zenoh
from rosbags.typesys import Stores, get_typestore
from websockets.sync.client import connect

from conftest import fmu_path, read_inputs
from zenoh_util import RIG_BIN, Rig, free_port, keys, pace, put, session

K = keys()
STORE = get_typestore(Stores.ROS2_JAZZY)


def test_the_live_view_serves_the_rig_and_its_twin():
    rig_port, fox_port = free_port(), free_port()
    ep = f"tcp/127.0.0.1:{rig_port}"
    u = read_inputs()[:2000]
    with Rig("--listen", ep, "--rate", "1000", "--no-tracker-noise", "--mu-s", "0", "--mu-k", "0", duration=30):
        twin = subprocess.Popen([str(RIG_BIN), "twin", "--fmu", str(fmu_path("2.0")), "--connect", ep,
                                 "--duration", "5", "--json", "--foxglove", f"127.0.0.1:{fox_port}"],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        s = session(connect=[ep])
        try:
            deadline = time.monotonic() + 10
            while True:  # the twin opens the server once its FMU is initialized
                try:
                    socket.create_connection(("127.0.0.1", fox_port), timeout=1).close()
                    break
                except OSError:
                    assert time.monotonic() < deadline and twin.poll() is None, twin.stderr.read()
                    time.sleep(0.1)
            ws = connect(f"ws://127.0.0.1:{fox_port}", subprotocols=["foxglove.sdk.v1"], open_timeout=5).__enter__()
            assert ws.subprotocol == "foxglove.sdk.v1"
            channels: dict[str, dict] = {}
            info = None
            while len(channels) < 3:
                msg = json.loads(ws.recv(timeout=5))
                if msg["op"] == "serverInfo":
                    info = msg
                elif msg["op"] == "advertise":
                    channels.update({c["topic"]: c for c in msg["channels"]})
            assert info is not None and info["name"] == "tendon-joint twin"
            assert set(channels) == {"/rig0/joint_states", "/rig0/twin/joint_states", "/tf"}, channels
            for topic in ("/rig0/joint_states", "/rig0/twin/joint_states"):
                c = channels[topic]
                assert (c["encoding"], c["schemaName"], c["schemaEncoding"]) == (
                    "cdr", "sensor_msgs/msg/JointState", "ros2msg")
                assert c["schema"].startswith("std_msgs/Header header")
            assert (channels["/tf"]["encoding"], channels["/tf"]["schemaName"]) == ("json", "foxglove.FrameTransforms")
            by_sub = {i: t for i, t in enumerate(channels, start=1)}
            ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                {"id": i, "channelId": channels[t]["id"]} for i, t in by_sub.items()]}))
            got: dict[str, list[bytes]] = {t: [] for t in channels}
            stop = threading.Event()

            def receive():
                while not stop.is_set():
                    try:
                        m = ws.recv(timeout=0.2)
                    except TimeoutError:
                        continue
                    except Exception:  # noqa: BLE001 - the server went away at the end
                        return
                    if isinstance(m, bytes) and m[0] == 0x01:  # Message Data
                        sub, _ = struct.unpack_from("<IQ", m, 1)
                        got[by_sub[sub]].append(m[13:])

            reader = threading.Thread(target=receive)
            reader.start()
            pub = s.declare_publisher(K["cmd"], congestion_control=zenoh.CongestionControl.BLOCK)
            pace(len(u), 1e-3,
                 lambda k: put(pub, {"seq": k, "t": k * 1e-3, "h": [float(u[f"h{j}"][k]) for j in range(1, 5)]}))
            out, err = twin.communicate(timeout=30)
            stop.set()
            reader.join()
            ws.close()
        finally:
            s.close()
            if twin.poll() is None:
                twin.kill()
    assert twin.returncode == 0, err[-2000:]
    assert "Foxglove live view on ws://127.0.0.1:" in err
    # at the default 50 Hz of FMU time, over the twin's 5 s
    for topic, items in got.items():
        assert 150 <= len(items) <= 260, (topic, len(items))
    measured = [STORE.deserialize_cdr(b, "sensor_msgs/msg/JointState") for b in got["/rig0/joint_states"]]
    predicted = [STORE.deserialize_cdr(b, "sensor_msgs/msg/JointState") for b in got["/rig0/twin/joint_states"]]
    assert all(list(m.name) == ["theta1", "theta2", "theta3"] for m in measured + predicted)
    assert max(abs(m.position[0]) for m in measured) > 0.2  # the sine's 20 deg reached the rig
    # the same model on both sides, no noise: measured and predicted agree (timing only)
    worst = max(max(abs(a - b) for a, b in zip(m.position, p.position)) for m, p in zip(measured, predicted))
    assert worst < math.radians(1.0), worst
    for raw, m, p in zip(got["/tf"], measured, predicted):
        tf = json.loads(raw)["transforms"]
        assert [x["child_frame_id"] for x in tf] == ["link_measured", "link_twin"]
        assert all(x["parent_frame_id"] == "socket" for x in tf)
        for x, theta in zip(tf, (m.position, p.position)):
            r = x["rotation"]
            q = tj.quaternion_from_angles(np.array(theta))  # (w, x, y, z)
            got_q = np.array([r["w"], r["x"], r["y"], r["z"]])
            assert np.allclose(got_q, q, atol=1e-12) or np.allclose(got_q, -q, atol=1e-12)
            assert (x["timestamp"]["sec"], x["timestamp"]["nsec"]) == (m.header.stamp.sec, m.header.stamp.nanosec)
