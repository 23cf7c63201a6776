"""Helpers for the Zenoh bridge tests: loopback sessions that never scout, free ports, JSON samples,
collectors and the virtual rig as a child process. Every wait is bounded."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import threading
import time
from pathlib import Path

import zenoh

ROOT = Path(__file__).resolve().parents[2]
TARGET = Path(os.environ.get("CARGO_TARGET_DIR", Path.home() / ".cache/tendon-joint/target"))
RIG_BIN = TARGET / "release" / "tendon-joint"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def keys(rig: str = "rig0") -> dict[str, str]:
    base = f"tendonjoint/{rig}"
    return {
        "cmd": f"{base}/cmd/tendon",
        "mtendon": f"{base}/measured/tendon",
        "mjoint": f"{base}/measured/joint",
        "state": f"{base}/twin/state",
        "residual": f"{base}/twin/residual",
        "fault": f"{base}/fault",
        "alive_rig": f"{base}/alive/rig",
        "alive_driver": f"{base}/alive/driver",
        "alive_twin": f"{base}/alive/twin",
    }


def session(listen: list[str] | None = None, connect: list[str] | None = None, config: str | None = None) -> zenoh.Session:
    """A peer session on explicit endpoints, multicast and gossip scouting off."""
    conf = zenoh.Config.from_file(config) if config else zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("listen/endpoints", json.dumps(listen or []))
    conf.insert_json5("connect/endpoints", json.dumps(connect or []))
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("scouting/gossip/enabled", "false")
    return zenoh.open(conf)


class Collector:
    """Decoded JSON samples of one key, in arrival order (with arrival time)."""

    def __init__(self, s: zenoh.Session, key: str):
        self.items: list[dict] = []
        self.arrivals: list[float] = []
        self.lock = threading.Lock()
        self.sub = s.declare_subscriber(key, self._on)

    def decode(self, sample):
        return json.loads(bytes(sample.payload.to_bytes()).decode())

    def _on(self, sample):
        d = self.decode(sample)
        with self.lock:
            self.items.append(d)
            self.arrivals.append(time.monotonic())

    def snapshot(self) -> list[dict]:
        with self.lock:
            return list(self.items)

    def wait_count(self, n: int, timeout: float = 10.0) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with self.lock:
                if len(self.items) >= n:
                    return True
            time.sleep(0.005)
        return False


class Alive:
    """Liveliness of one token key."""

    def __init__(self, s: zenoh.Session, key: str):
        self.alive = False
        self.events: list[bool] = []
        self.sub = s.liveliness().declare_subscriber(key, self._on, history=True)

    def _on(self, sample):
        self.alive = sample.kind == zenoh.SampleKind.PUT
        self.events.append(self.alive)

    def wait(self, value: bool = True, timeout: float = 10.0) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.alive == value:
                return True
            time.sleep(0.005)
        return False


def pace(n: int, dt: float, send) -> None:
    """`send(k)` for k = 0 .. n-1, the k-th at k dt after the first on the wall clock (a driver
    in real time; a late one goes at once)."""
    t0 = time.monotonic()
    for k in range(n):
        send(k)
        delay = t0 + (k + 1) * dt - time.monotonic()
        if delay > 0:
            time.sleep(delay)


def put(pub_or_session, key_or_payload, payload=None):
    """Put a JSON payload through a publisher or a session."""
    if payload is None:
        pub_or_session.put(json.dumps(key_or_payload).encode(), encoding=zenoh.Encoding.APPLICATION_JSON)
    else:
        pub_or_session.put(key_or_payload, json.dumps(payload).encode(), encoding=zenoh.Encoding.APPLICATION_JSON)


class Service:
    """A `tendon-joint` service (`rig`, `router`, `record`, ...) as a child process, ready once it
    printed its first line; stopped with SIGTERM (the services finish cleanly on it: `record`
    writes its file's summary), killed if it does not stop within 10 s."""

    def __init__(self, *args: str):
        if not RIG_BIN.is_file():
            raise RuntimeError(f"{RIG_BIN} is missing: scripts/python-tests.sh builds it")
        self.proc = subprocess.Popen(
            [str(RIG_BIN), *args],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        self.ready_line = self.proc.stdout.readline()
        if not self.ready_line:
            err = self.proc.stderr.read()
            raise RuntimeError(f"`tendon-joint {args[0]}` exited before it was ready: {err}")

    def stop(self) -> tuple[str, str]:
        if self.proc.poll() is None:
            self.proc.terminate()
        try:
            out, err = self.proc.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            out, err = self.proc.communicate()
        return out, err

    def last_json(self) -> dict:
        """Stops the service and returns the JSON object of its last line of output."""
        out, err = self.stop()
        assert self.proc.returncode == 0, err
        return json.loads(out.strip().splitlines()[-1])

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop()


def stop_all(services: list[Service]) -> None:
    """Stops those of `services` still running (what a test's `finally` owes them)."""
    for p in services:
        if p.proc.returncode is None:
            p.stop()


class Rig(Service):
    """`tendon-joint rig` as a child process, bounded by --duration."""

    def __init__(self, *args: str, duration: float = 30.0):
        super().__init__("rig", "--duration", str(duration), *args)


def client_session(connect: str) -> zenoh.Session:
    """A client session of a router: explicit endpoint, no listener, multicast and gossip scouting
    off, reconnecting every 100-200 ms (the bridge's period) when the router is gone."""
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps([connect]))
    conf.insert_json5("listen/endpoints", "[]")
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("scouting/gossip/enabled", "false")
    conf.insert_json5("connect/retry", '{"period_init_ms": 100, "period_max_ms": 200, "period_increase_factor": 2.0}')
    return zenoh.open(conf)


def thread_count() -> int:
    return len(os.listdir("/proc/self/task"))


def thread_ids() -> set:
    """The ids of this process's threads (threads of earlier tests may end meanwhile: compare
    which threads are new, not how many there are)."""
    return set(os.listdir("/proc/self/task"))


def cli(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    """`tendon-joint ARGS`, run to its end, output captured."""
    return subprocess.run([str(RIG_BIN), *args], capture_output=True, text=True, timeout=timeout, check=False)


def calibration_session(d: Path, seconds: float, *excite: str) -> tuple[Path, Path, str, Path]:
    """What a calibration session over zenoh needs, in `d`: a hidden truth (seed 3, no friction),
    an excitation of `seconds`, a free loopback endpoint for a router, and a client configuration
    (zenoh routers do not route between peers whose gossip is off, so every session is a client
    of the router, as in the soak); `excite` adds options to `tendon-joint excite`. Returns
    (truth, commands, endpoint, client config)."""
    truth = d / "truth.toml"
    r = cli("truth", "--seed", "3", "--friction", "0", "0", "--out", str(truth))
    assert r.returncode == 0, r.stderr
    cmd = d / "cmd.csv"
    r = cli("excite", "--duration", str(seconds), *excite, "--out", str(cmd))
    assert r.returncode == 0, r.stderr
    client = d / "client.json5"
    client.write_text('{ mode: "client" }\n')
    return truth, cmd, f"tcp/127.0.0.1:{free_port()}", client
