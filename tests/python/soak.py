"""The soak with faults (issue 16): the virtual rig, a drive-mode TendonJoint.fmu under fmpy and a
twin (`tendon-joint twin`, the FMU in shadow mode) run at 1 kHz through a zenoh router, while faults
are injected on a schedule:

- the rig is stopped and started again every `rig_period` s (its seq and time start from zero);
- the router is killed (SIGKILL) and restarted;
- bursts of malformed payloads and of replayed, out-of-order valid payloads are published on the
  rig's keys (cmd/tendon, measured/tendon, measured/joint) by a session of their own;
- the twin is stopped and started again.

A monitor session subscribes to every key, accounts each publisher's samples by seq (delivered, or
missing inside a fault window that explains the gap), measures the twin's recovery after each fault
(from the moment the rig, router or twin is back to the first valid twin/state that follows the
live rig stream again), and samples RSS and thread count of every process from /proc each second.

    .venv/bin/python tests/python/soak.py --seconds 600 --out out/soak   (scripts/soak.sh --minutes 10)

prints a JSON report (and a short summary on stderr) and exits 1 when a check fails. Everything is
on 127.0.0.1 with explicit endpoints; multicast and gossip scouting are off in every session; every
loop and wait is bounded in count and time."""

from __future__ import annotations

import argparse
import collections
import gc
import json
import math
import os
import random
import signal
import statistics
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import zenoh

from zenoh_util import RIG_BIN, ROOT, client_session, free_port, keys

K = keys()
PY = sys.executable
HERE = Path(__file__).resolve().parent
FMU = ROOT / "dist" / "2.0" / "TendonJoint.fmu"

#: a twin/state is fresh when its t is within this of the live rig's time (s)
FRESH = 0.05
#: the twin must be fresh again within this after the rig (or router) is back (s): the issue's bound
RECOVERY_BOUND = 1.0
#: a restarted twin must publish fresh state within this of being started (s): it loads and
#: initializes the FMU first (unzip, session), which the rig's bound does not include
TWIN_START_BOUND = 3.0
#: resident memory may grow by at most this between the first and the last window (bytes + fraction):
#: every buffer of the services is bounded (inbox queues 60000 samples, 4096 predictions), so a
#: steady run must stay flat; the slack covers allocator arenas settling and zenoh's buffer pools
RSS_BOUND_BYTES = 8 * 1024 * 1024
RSS_BOUND_FRACTION = 0.10
#: the median thread count may grow by at most this many between the first and the last window:
#: zenoh's runtime pools are fixed, tokio's blocking pool starts and retires a thread or two on
#: demand (after a reconnection: up to 3 more for a few seconds, measured)
THREAD_BOUND = 2
#: measured/* are Drop by design: a run of at most this many samples (200 ms at 1 kHz, a fifth of
#: the twin's recovery bound) lost under load counts as congestion; runs of 76 were seen when a
#: restarting rig and the others compete for this machine's 2 cores
CONGESTION_RUN = 200
#: and at most this fraction of a key's samples. With measured/* express, the 60 s soak dropped
#: 0.9-5.5 % of them on an idle machine on 2026-12-19, and 15-29 % on 2026-12-20 with half the
#: CPU stolen by the host (top's `st`): each express sample takes a batch of its own, and the
#: catch-up bursts of a descheduled rig overflowed the two-batch queue (docs/protocol.md, QoS).
#: Not express, two runs dropped none, in the same sitting. A stalled subscriber loses more.
CONGESTION_FRACTION = 0.02
#: how long the monitor waits, after the publishers have stopped, for their last samples (s)
DELIVERY_WAIT = 5.0
#: stderr lines that mean a crash even when the exit status looks fine
CRASH_MARKERS = ("panicked", "Traceback", "Segmentation fault", "SIGSEGV", "core dumped", "fatal runtime error")


def now() -> float:
    return time.monotonic()


# ---------------------------------------------------------------- processes


@dataclass
class Proc:
    """One incarnation of a child process: output to files, exit judged when it ends."""

    name: str
    argv: list[str]
    logdir: Path
    index: int
    ready_prefix: str
    popen: subprocess.Popen | None = None
    started: float = 0.0
    ready_at: float | None = None
    stopped_at: float | None = None
    told: str | None = None  # "term" or "kill" once the soak asked it to end
    returncode: int | None = None
    stdout: str = ""
    stderr: str = ""

    @property
    def tag(self) -> str:
        return f"{self.name}#{self.index}"

    def start(self, ready_timeout: float = 15.0) -> Proc:
        self.out_path = self.logdir / f"{self.tag}.out"
        self.err_path = self.logdir / f"{self.tag}.err"
        self._out = open(self.out_path, "w")
        self._err = open(self.err_path, "w")
        self.started = now()
        self.popen = subprocess.Popen(self.argv, stdout=self._out, stderr=self._err, cwd=ROOT, text=True)
        deadline = now() + ready_timeout
        while now() < deadline:
            text = self.out_path.read_text() + self.err_path.read_text()
            if any(line.startswith(self.ready_prefix) for line in text.splitlines()):
                self.ready_at = now()
                return self
            if self.popen.poll() is not None:
                break
            time.sleep(0.005)
        self.collect()
        raise RuntimeError(f"{self.tag} was not ready within {ready_timeout} s: {self.stderr[-2000:]}")

    def alive(self) -> bool:
        return self.popen is not None and self.popen.poll() is None

    def stop(self, how: str = "term", timeout: float = 15.0) -> None:
        if self.popen is None or self.stopped_at is not None:
            return
        self.told = how
        if self.popen.poll() is None:
            self.popen.send_signal(signal.SIGKILL if how == "kill" else signal.SIGTERM)
        try:
            self.popen.wait(timeout)
        except subprocess.TimeoutExpired:
            self.told = "hung"
            self.popen.kill()
            self.popen.wait(5)
        self.stopped_at = now()
        self.collect()

    def collect(self) -> None:
        if self.popen is not None and self.popen.poll() is not None:
            self.returncode = self.popen.returncode
        for f in (getattr(self, "_out", None), getattr(self, "_err", None)):
            if f is not None and not f.closed:
                f.close()
        self.stdout = self.out_path.read_text() if hasattr(self, "out_path") else ""
        self.stderr = self.err_path.read_text() if hasattr(self, "err_path") else ""

    def crash(self) -> str | None:
        """Why this incarnation counts as a crash, or None: it must end only when told, with status
        0 after SIGTERM (or -9 after the soak's own SIGKILL), and print no panic."""
        if self.told is None:
            return f"{self.tag} exited on its own with status {self.returncode}"
        if self.told == "hung":
            return f"{self.tag} did not stop within 15 s of SIGTERM"
        expected = -signal.SIGKILL if self.told == "kill" else 0
        if self.returncode != expected:
            return f"{self.tag} ended with status {self.returncode} (expected {expected} after {self.told})"
        for marker in CRASH_MARKERS:
            if marker in self.stderr:
                line = next(ln for ln in self.stderr.splitlines() if marker in ln)
                return f"{self.tag} printed {line.strip()!r}"
        return None

    def last_json(self) -> dict | None:
        """The JSON object the process printed last (one line, or pretty-printed to the end)."""
        lines = self.stdout.strip().splitlines()
        for i in range(len(lines) - 1, -1, -1):
            if lines[i].startswith("{"):
                try:
                    return json.loads("\n".join(lines[i:]))
                except ValueError:
                    continue
        return None


def proc_stat(pid: int) -> tuple[int, int] | None:
    """(RSS bytes, threads) of a live process, from /proc."""
    try:
        text = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return None
    rss = threads = None
    for line in text.splitlines():
        if line.startswith("VmRSS:"):
            rss = int(line.split()[1]) * 1024
        elif line.startswith("Threads:"):
            threads = int(line.split()[1])
    return (rss, threads) if rss is not None and threads is not None else None


# ---------------------------------------------------------------- the monitor


@dataclass
class Incarnation:
    """What the monitor saw of one publisher between two restarts of its seq."""

    first_seq: int
    first_arrival: float
    first_t: float
    last_seq: int = -1
    last_arrival: float = 0.0
    last_t: float = 0.0
    received: int = 0
    #: (after seq, before seq, wall time of the last arrival before, of the first after)
    gaps: list[tuple[int, int, float, float]] = field(default_factory=list)
    #: smallest (arrival - t): maps the publisher's clock to the wall clock
    offset: float = math.inf


def valid(key: str, d: dict) -> bool:
    """The payload schema of docs/protocol.md, strictly."""

    def nums(name, n):
        v = d.get(name)
        return isinstance(v, list) and len(v) == n and all(
            isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in v)

    seq, t = d.get("seq"), d.get("t")
    if not (isinstance(seq, int) and not isinstance(seq, bool) and 0 <= seq < 2**64):
        return False
    if not (isinstance(t, (int, float)) and not isinstance(t, bool) and math.isfinite(t)):
        return False
    if key in (K["cmd"], K["mtendon"]):
        return nums("h", 4)
    if key == K["mjoint"]:
        return nums("q", 4) and nums("theta", 3)
    if key == K["state"]:
        return (nums("theta", 3) and nums("omega", 3) and nums("q", 4) and nums("tension", 4) and nums("L", 4)
                and abs(math.sqrt(sum(x * x for x in d["q"])) - 1.0) < 1e-6)
    if key == K["residual"]:
        return nums("dtheta", 3) and isinstance(d.get("angle"), (int, float)) and math.isfinite(d["angle"])
    if key == K["fault"]:
        return isinstance(d.get("kind"), str)
    return True


class Stream:
    """Every sample of one key, by publisher incarnation."""

    def __init__(self, key: str):
        self.key = key
        self.incarnations: list[Incarnation] = []
        self.malformed = 0
        self.invalid = 0
        self.injected = 0
        self.recent: collections.deque = collections.deque(maxlen=2000)  # raw payloads, for replays

    def add(self, d: dict, raw: bytes, arrival: float) -> None:
        seq, t = d["seq"], float(d["t"])
        cur = self.incarnations[-1] if self.incarnations else None
        if cur is None or seq <= cur.last_seq:
            cur = Incarnation(first_seq=seq, first_arrival=arrival, first_t=t)
            self.incarnations.append(cur)
        elif seq > cur.last_seq + 1:
            cur.gaps.append((cur.last_seq, seq, cur.last_arrival, arrival))
        cur.last_seq, cur.last_arrival, cur.last_t = seq, arrival, t
        cur.received += 1
        cur.offset = min(cur.offset, arrival - t)
        self.recent.append(raw)


class Monitor:
    """Subscribes to every key of the rig through the router. The callbacks only stamp and queue each
    payload, so that zenoh's receiving thread never waits on Python: a slow monitor would otherwise
    fill the router's queue to it, which drops measured/* (Drop) and lets them overtake twin/* (lower
    priority), and the monitor would measure itself. A thread decodes and counts (`_parse`)."""

    KEYS = ("cmd", "mtendon", "mjoint", "state", "residual", "fault")

    def __init__(self, connect: str):
        self.session = client_session(connect)
        self.lock = threading.Lock()
        self.streams = {K[k]: Stream(K[k]) for k in self.KEYS}
        self.faults: collections.Counter = collections.Counter()
        #: (arrival, t, rig t, rig incarnation) of every valid twin/state: the t and incarnation of
        #: the latest measured/tendon sample the monitor had then (it comes through the same link
        #: from the router, so a stall of the monitor delays both alike)
        self.states: list[tuple[float, float, float, int]] = []
        self.liveliness: list[tuple[float, str, bool]] = []
        self.queue: collections.deque = collections.deque()
        self.stopping = threading.Event()
        self.parser = threading.Thread(target=self._parse_loop, daemon=True)
        self.parser.start()
        self.subs = [self.session.declare_subscriber(K[k], self._on) for k in self.KEYS]
        self.live_subs = [self.session.liveliness().declare_subscriber(K[k], self._on_live, history=True)
                          for k in ("alive_rig", "alive_driver", "alive_twin")]

    def _on(self, sample) -> None:
        self.queue.append((now(), str(sample.key_expr), bytes(sample.payload.to_bytes())))

    def _parse_loop(self) -> None:
        while not self.stopping.wait(0.05):
            self.drain()

    def drain(self) -> None:
        """Decode and count what the callbacks queued (bounded: what is queued now)."""
        for _ in range(len(self.queue)):
            self._parse(*self.queue.popleft())

    def _parse(self, arrival: float, key: str, raw: bytes) -> None:
        with self.lock:
            st = self.streams[key]
            try:
                d = json.loads(raw)
                if not isinstance(d, dict):
                    raise ValueError("not an object")
            except (ValueError, UnicodeDecodeError, RecursionError):
                st.malformed += 1
                return
            if d.get("soak_injected"):
                st.injected += 1
                return
            if not valid(key, d):
                st.invalid += 1
                return
            st.add(d, raw, arrival)
            if key == K["state"]:
                rig = self.streams[K["mtendon"]].incarnations
                if rig:
                    self.states.append((arrival, float(d["t"]), rig[-1].last_t, len(rig) - 1))
            elif key == K["fault"]:
                self.faults[d["kind"]] += 1

    def _on_live(self, sample) -> None:
        with self.lock:
            self.liveliness.append((now(), str(sample.key_expr), sample.kind == zenoh.SampleKind.PUT))

    def close(self) -> None:
        for s in self.subs + self.live_subs:
            s.undeclare()
        self.session.close()
        self.stopping.set()
        self.parser.join(30)
        self.drain()


# ---------------------------------------------------------------- the injector


MALFORMED = [
    b"{not json", b"", b"\xff\xfe\x00", b"[]", b"null", b'"a string"', b'{"seq": 1}',
    b'{"seq": -1, "t": 0, "h": [0, 0, 0, 0]}', b'{"seq": 1.5, "t": 0, "h": [0, 0, 0, 0]}',
    b'{"seq": 1, "t": 0, "h": [0, 0, 0]}', b'{"seq": 1, "t": 0, "h": [0, 0, 0, 0, 0]}',
    b'{"seq": 1, "t": 0, "h": [NaN, 0, 0, 0]}', b'{"seq": 1, "t": 1e999, "h": [0, 0, 0, 0]}',
    b'{"seq": 1, "t": 0, "h": ["0", 0, 0, 0]}', b'{"seq": 1, "t": 0, "q": [1, 0, 0], "theta": [0, 0, 0]}',
    b'{"seq": 18446744073709551616, "t": 0, "h": [0, 0, 0, 0]}', b"[" * 10000, b"{" + b" " * 65536,
]


def tagged(raw: bytes) -> bytes:
    """`raw` with "soak_injected": true when it is a JSON object (receivers ignore extra fields; the
    monitor leaves these out of its accounting), else unchanged."""
    try:
        d = json.loads(raw)
    except (ValueError, UnicodeDecodeError, RecursionError):
        return raw
    if not isinstance(d, dict) or not raw.startswith(b"{"):
        return raw
    return b'{"soak_injected": true, ' + raw[1:]  # the rest byte for byte (1e999 stays 1e999)


class Injector:
    """A session of its own that publishes the bursts (bounded: a few hundred puts each)."""

    def __init__(self, connect: str, seed: int):
        self.session = client_session(connect)
        self.rng = random.Random(seed)
        self.pubs = {k: self.session.declare_publisher(K[k]) for k in ("cmd", "mtendon", "mjoint")}
        self.sent = collections.Counter()

    def burst(self, monitor: Monitor, malformed_rounds: int = 10, replays: int = 30) -> dict:
        enc = zenoh.Encoding.APPLICATION_JSON
        with monitor.lock:
            recent = {k: list(monitor.streams[K[k]].recent) for k in self.pubs}
        counts = collections.Counter()
        for _ in range(malformed_rounds):
            for k, pub in self.pubs.items():
                for b in MALFORMED:
                    pub.put(tagged(b), encoding=enc)
                    counts[f"malformed {k}"] += 1
        for k, pub in self.pubs.items():
            old = recent[k][:-10]  # older than the last 10 ms: out of order by seq and t
            for raw in self.rng.sample(old, min(replays, len(old))):
                pub.put(tagged(raw), encoding=enc)
                counts[f"replayed {k}"] += 1
        self.sent.update(counts)
        return dict(counts)

    def close(self) -> None:
        for p in self.pubs.values():
            p.undeclare()
        self.session.close()


# ---------------------------------------------------------------- the schedule


def schedule(seconds: float, rig_period: float) -> list[tuple[float, str]]:
    """The rig restarts every rig_period; between two rig restarts one other fault, in turn a burst,
    a router restart, a burst, a twin restart."""
    events = []
    k = 1
    while k * rig_period <= seconds - 5:
        events.append((k * rig_period, "rig"))
        k += 1
    others = ["burst", "router", "burst", "twin"]
    j = 0
    while (j + 0.5) * rig_period <= seconds - 5:
        events.append(((j + 0.5) * rig_period, others[j % len(others)]))
        j += 1
    return sorted(events)


# ---------------------------------------------------------------- the soak


class Soak:
    def __init__(self, seconds: float, rig_period: float, out: Path, router_down: float, twin_down: float,
                 seed: int = 1):
        self.seconds, self.rig_period, self.out = seconds, rig_period, out
        self.router_down, self.twin_down, self.seed = router_down, twin_down, seed
        out.mkdir(parents=True, exist_ok=True)
        self.port = free_port()
        self.ep = f"tcp/127.0.0.1:{self.port}"
        self.client_conf = out / "client.json5"
        # the services meet through the router: zenoh routers do not route between peers whose
        # gossip is off, so every session is a client of the router
        self.client_conf.write_text('{ mode: "client" }\n')
        self.procs: list[Proc] = []
        self.counter = collections.Counter()
        self.events: list[dict] = []
        self.samples: dict[str, list[tuple[float, int, int]]] = collections.defaultdict(list)

    # the processes
    def spawn(self, name: str, argv: list[str], ready: str) -> Proc:
        p = Proc(name, argv, self.out, self.counter[name], ready)
        self.counter[name] += 1
        self.procs.append(p)
        return p.start()

    def router(self) -> Proc:
        return self.spawn("router", [str(RIG_BIN), "router", "--listen", self.ep], "router listening")

    def rig(self) -> Proc:
        return self.spawn("rig", [str(RIG_BIN), "rig", "--connect", self.ep, "--config", str(self.client_conf),
                                  "--rate", "1000", "--seed", str(self.seed + self.counter["rig"]),
                                  "--json-summary"], "rig ")

    def twin(self) -> Proc:
        return self.spawn("twin", [str(RIG_BIN), "twin", "--fmu", str(FMU), "--connect", self.ep, "--config",
                                   str(self.client_conf), "--json"], "twin: ")

    def driver(self) -> Proc:
        return self.spawn("driver", [PY, str(HERE / "soak_driver.py"), "--connect", self.ep, "--config",
                                     str(self.client_conf), "--seconds", str(self.seconds + 60)], "driver ready")

    def current(self, name: str) -> Proc:
        return [p for p in self.procs if p.name == name][-1]

    def sample_procs(self) -> None:
        t = now()
        for p in self.procs:
            if p.alive() and p.stopped_at is None:
                s = proc_stat(p.popen.pid)
                if s:
                    self.samples[p.tag].append((t, *s))
        s = proc_stat(os.getpid())
        if s:
            self.samples["monitor#0"].append((t, *s))

    # the faults
    def fault(self, kind: str) -> dict:
        ev = {"kind": kind, "at": now() - self.t0}
        if kind == "burst":
            ev["down_at"] = now()
            ev["sent"] = self.injector.burst(self.monitor)
            ev["back_at"] = now()
        else:
            # how it is stopped, how long it stays down, and when it counts as back: the rig and the
            # router once they listen / are connected (their ready line), the twin when started
            how, down, start, back = {"rig": ("term", 0.0, self.rig, "ready_at"),
                                      "router": ("kill", self.router_down, self.router, "ready_at"),
                                      "twin": ("term", self.twin_down, self.twin, "started")}[kind]
            self.current(kind).stop(how)
            ev["down_at"] = now()
            time.sleep(down)
            ev["back_at"] = getattr(start(), back)
        self.events.append(ev)
        return ev

    def run(self) -> dict:
        # the monitor keeps a tuple per sample; a full collection over them (and over whatever the
        # calling process holds, e.g. pytest's earlier tests) stalls its callbacks for tens of ms
        gc.freeze()
        gc.disable()
        try:
            return self._run()
        finally:
            gc.enable()
            gc.unfreeze()

    def _run(self) -> dict:
        self.router()
        self.monitor = Monitor(self.ep)
        self.injector = Injector(self.ep, self.seed)
        self.rig()
        self.twin()
        self.driver()
        self.t0 = now()
        plan = schedule(self.seconds, self.rig_period)
        crashed_early = None
        i = 0
        # one pass a second at most (the loop is bounded by the run's length)
        while now() - self.t0 < self.seconds:
            self.sample_procs()
            for p in self.procs:
                if p.stopped_at is None and p.popen.poll() is not None:
                    p.stopped_at = now()
                    p.collect()
                    crashed_early = crashed_early or p.tag
            if crashed_early:
                break
            while i < len(plan) and now() - self.t0 >= plan[i][0]:
                self.fault(plan[i][1])
                i += 1
            time.sleep(max(0.0, min(1.0 - (now() - self.t0) % 1.0, self.seconds - (now() - self.t0))))
        self.t_end = now()
        # let the last samples arrive, then stop everything (driver first: no commands to a dead rig)
        for name in ("driver", "twin", "rig"):
            for p in self.procs:
                if p.name == name:
                    p.stop("term")
        self.delivery_wait = self.await_delivery(DELIVERY_WAIT)
        self.injector.close()
        self.monitor.close()
        for p in self.procs:
            p.stop("term")
        return self.report(crashed_early)

    # ---------------------------------------------------------------- the report

    def windows(self) -> list[tuple[float, float, str]]:
        """Wall-clock windows in which a gap in some stream is explained, with the fault's name:
        a router outage (plus the time every session needs to reconnect), a rig or twin restart."""
        w = []
        for ev in self.events:
            if ev["kind"] == "router":
                w.append((ev["down_at"], ev["back_at"] + RECOVERY_BOUND, "router"))
        return w

    def account(self) -> dict:
        """Each publisher's samples by seq: delivered to the monitor, or missing for a stated reason.
        The publishers' own summaries give how many each incarnation sent (the tail). Reasons: a
        router outage (the gap overlaps one), or, on measured/* only, zenoh's congestion control:
        those keys are Drop by design (docs/protocol.md), so a short run of drops under load is the
        protocol working; a run longer than CONGESTION_RUN, or more than CONGESTION_FRACTION of a
        key's samples, or any drop on the Block keys (cmd/tendon, twin/*), is unaccounted."""
        wins = self.windows()
        out = {}
        published = self.published()
        for key, st in self.monitor.streams.items():
            if key == K["fault"]:
                continue
            name = key.split("/", 2)[2]
            droppable = key in (K["mtendon"], K["mjoint"])
            total = {"received": 0, "missing_router": 0, "missing_congestion": 0, "unaccounted": 0,
                     "longest_congestion_run": 0}
            incs = []
            pubs = published.get(key, [])
            for n, inc in enumerate(st.incarnations):
                sent = pubs[n] if n < len(pubs) else None
                tail = max(0, sent - 1 - inc.last_seq) if sent is not None else 0
                # (missing, wall time of the arrival before, after): the start, the gaps, the tail
                holes = [(inc.first_seq, inc.first_arrival, inc.first_arrival)] + \
                    [(b - a - 1, ta, tb) for a, b, ta, tb in inc.gaps] + [(tail, inc.last_arrival, self.t_end)]
                bad = []
                for miss, ta, tb in holes:
                    if miss == 0:
                        continue
                    if any(ta <= hi and tb >= lo for lo, hi, _ in wins):
                        total["missing_router"] += miss
                    elif droppable and miss <= CONGESTION_RUN:
                        total["missing_congestion"] += miss
                        total["longest_congestion_run"] = max(total["longest_congestion_run"], miss)
                    else:
                        total["unaccounted"] += miss
                        bad.append({"missing": miss, "wall": [round(ta - self.t0, 3), round(tb - self.t0, 3)]})
                total["received"] += inc.received
                incs.append({"first_seq": inc.first_seq, "last_seq": inc.last_seq, "received": inc.received,
                             "published": sent, "unaccounted": bad})
            sent_total = sum(x for x in pubs if x) or total["received"]
            total["congestion_ok"] = total["missing_congestion"] <= CONGESTION_FRACTION * sent_total
            out[name] = {**total, "malformed_seen": st.malformed, "injected_seen": st.injected,
                         "invalid": st.invalid, "incarnations": incs}
        return out

    def rig_commands(self) -> dict:
        """The rig's side of cmd/tendon: commands it missed by seq (its summary's `lost`) must lie in
        router outages: at most the commands the driver sent during them (1 kHz), none otherwise."""
        allowed = sum((hi - lo) * 1000 for lo, hi, _ in self.windows())
        rigs = [p.last_json() or {} for p in self.procs if p.name == "rig"]
        lost = sum(r.get("lost", 0) for r in rigs)
        return {"lost": lost, "allowed_in_router_outages": round(allowed),
                "out_of_order_ignored": sum(r.get("out_of_order", 0) for r in rigs),
                "malformed_ignored": sum(r.get("malformed", 0) for r in rigs),
                "rejected": sum(r.get("commands_rejected", 0) for r in rigs), "ok": lost <= allowed}

    def published(self) -> dict[str, list[int]]:
        """What each incarnation of each publisher says it sent, from the services' own summaries, in
        the order the monitor sees the incarnations."""
        pub: dict[str, list[int]] = collections.defaultdict(list)
        for p in self.procs:
            j = p.last_json() or {}
            if p.name == "rig":
                pub[K["mtendon"]].append(j.get("samples_measured_tendon"))
                pub[K["mjoint"]].append(j.get("samples_measured_joint"))
            elif p.name == "twin":
                pub[K["state"]].append(j.get("steps"))
            elif p.name == "driver":
                pub[K["cmd"]].append(j.get("steps"))
        return pub

    def await_delivery(self, timeout: float) -> float:
        """After the publishers have stopped: wait until the monitor holds the last sample each of
        them says it sent, or `timeout` s. Under load the router's queue to the monitor holds
        samples for a while; closing the monitor at once would count them as lost. Returns the wait."""
        started = now()
        while now() - started < timeout:
            published = self.published()
            with self.monitor.lock:
                pending = [key for key, pubs in published.items()
                           if pubs and pubs[-1] is not None and not (
                               (incs := self.monitor.streams[key].incarnations)
                               and len(incs) >= len(pubs) and incs[-1].last_seq >= pubs[-1] - 1)]
            if not pending:
                break
            time.sleep(0.05)
        return now() - started

    def recoveries(self) -> list[dict]:
        """Per fault: from the moment the rig / router / twin is back (for a burst: its end) to the
        first valid twin/state that is fresh, i.e. its t within FRESH of the latest measured/tendon t
        of the live rig incarnation (after a rig restart: the new one), and stays so for the next 20
        states."""
        m = self.monitor
        out = []
        states = m.states
        rig_starts = [inc.first_arrival for inc in m.streams[K["mtendon"]].incarnations]
        for ev in self.events:
            back = ev["back_at"]
            # the rig incarnation the twin must follow: after a rig restart the first one to start
            # after the old rig was stopped, else the one live when the fault is over
            if ev["kind"] == "rig":
                live = sum(1 for a in rig_starts if a < ev["down_at"])
            else:
                live = sum(1 for a in rig_starts if a < back) - 1

            def fresh(row):
                return row[3] == live and abs(row[1] - row[2]) <= FRESH

            rec = None
            for idx, row in enumerate(states):
                if row[0] >= back and fresh(row) and all(fresh(r) for r in states[idx:idx + 20]):
                    rec = row[0] - back
                    break
            bound = TWIN_START_BOUND if ev["kind"] == "twin" else RECOVERY_BOUND
            # the worst lag of the twin behind the rig it follows, from the fault to 5 s after
            lags = [abs(t - rt) for a, t, rt, _ in states if ev["down_at"] <= a <= back + 5]
            out.append({"kind": ev["kind"], "at_s": round(ev["at"], 3),
                        "down_s": round(back - ev["down_at"], 3), "recovery_s": None if rec is None else round(rec, 4),
                        "bound_s": bound, "ok": rec is not None and rec <= bound,
                        "worst_lag_s": round(max(lags), 3) if lags else None, **({"sent": ev["sent"]} if "sent" in ev else {})})
        return out

    def resources(self) -> dict:
        """RSS and threads: for the processes that live through the run (driver, monitor), the mean of
        the first window after warm-up against the last window; for those restarted (rig, twin,
        router), the first incarnation's mean against the last's, each after its own warm-up."""
        win = min(60.0, self.seconds / 4)
        warm = min(20.0, self.seconds / 6)
        out = {}

        def stats(rows):
            # threads: the median of the window (a reconnection starts a blocking-pool thread or two
            # for a few seconds; a leak moves the median, a transient does not), and the max shown
            if not rows:
                return None, None, None
            return (statistics.fmean(r[1] for r in rows), statistics.median(r[2] for r in rows),
                    max(r[2] for r in rows))

        def judge(first, last):
            (r0, th0, mx0), (r1, th1, mx1) = stats(first), stats(last)
            if r0 is None or r1 is None:
                return {"ok": False, "why": "no samples"}
            bound = RSS_BOUND_BYTES + RSS_BOUND_FRACTION * r0
            return {"rss_first_mb": round(r0 / 2**20, 2), "rss_last_mb": round(r1 / 2**20, 2),
                    "rss_growth_mb": round((r1 - r0) / 2**20, 2), "rss_bound_mb": round(bound / 2**20, 2),
                    "threads_first": th0, "threads_last": th1, "threads_first_max": mx0,
                    "threads_last_max": mx1, "threads_bound": THREAD_BOUND,
                    "ok": r1 - r0 <= bound and th1 - th0 <= THREAD_BOUND}

        for name in ("driver", "monitor"):
            rows = self.samples.get(f"{name}#0", [])
            first = [r for r in rows if self.t0 + warm <= r[0] < self.t0 + warm + win]
            last = [r for r in rows if self.t_end - win <= r[0] <= self.t_end]
            out[name] = judge(first, last)
        out["monitor"]["note"] = ("the soak's own process, not checked: it keeps every twin/state arrival "
                                  "(1 kHz) for the recovery analysis, so it grows by design")
        for name in ("rig", "twin", "router"):
            tags = sorted({t for t in self.samples if t.startswith(name + "#")}, key=lambda s: int(s.split("#")[1]))
            if not tags:
                continue

            def steady(tag):
                rows = self.samples[tag]
                t_start = rows[0][0]
                return [r for r in rows if r[0] >= t_start + min(warm, (rows[-1][0] - t_start) / 2)]

            out[name] = {"incarnations": len(tags), **judge(steady(tags[0]), steady(tags[-1]))}
        return out

    def report(self, crashed_early: str | None) -> dict:
        crashes = [c for c in (p.crash() for p in self.procs) if c]
        if crashed_early and not any(crashed_early in c for c in crashes):
            crashes.append(f"{crashed_early} ended before the soak did")
        samples = self.account()
        commands = self.rig_commands()
        rec = self.recoveries()
        res = self.resources()
        rigs = [p.last_json() or {} for p in self.procs if p.name == "rig"]
        twins = [p.last_json() or {} for p in self.procs if p.name == "twin"]
        driver = next((p.last_json() or {} for p in self.procs if p.name == "driver"), {})
        checks = {
            "no_crashes": not crashes,
            "no_samples_unaccounted": all(s["unaccounted"] == 0 and s["invalid"] == 0 and s["congestion_ok"]
                                          for s in samples.values()) and commands["ok"],
            "recovery_within_bound": all(r["ok"] for r in rec),
            "resources_flat": all(r["ok"] for name, r in res.items() if name != "monitor"),
            "twins_ended_without_error": all(t.get("error") is None for t in twins),
        }
        return {
            "ok": all(checks.values()),
            "checks": checks,
            "seconds": self.seconds,
            "rig_period_s": self.rig_period,
            "endpoint": self.ep,
            "crashes": crashes,
            "faults": rec,
            "samples": samples,
            "rig_commands": commands,
            "fault_kinds_on_fault_key": dict(self.monitor.faults),
            "injected": dict(self.injector.sent),
            "resources": res,
            "bounds": {"fresh_s": FRESH, "recovery_s": RECOVERY_BOUND, "twin_start_s": TWIN_START_BOUND,
                       "rss_bytes": RSS_BOUND_BYTES, "rss_fraction": RSS_BOUND_FRACTION, "threads": THREAD_BOUND},
            "rig_summaries": rigs,
            "twin_summaries": twins,
            "driver_summary": driver,
            "delivery_wait_s": round(getattr(self, "delivery_wait", 0.0), 3),
            "logs": str(self.out),
        }


def summary_lines(r: dict) -> list[str]:
    lines = [f"soak {r['seconds']:.0f} s: {'OK' if r['ok'] else 'FAILED'}  " +
             "  ".join(f"{k}={'yes' if v else 'NO'}" for k, v in r["checks"].items())]
    for c in r["crashes"]:
        lines.append(f"  crash: {c}")
    by = collections.defaultdict(list)
    for f in r["faults"]:
        by[f["kind"]].append(f["recovery_s"])
    for kind, v in by.items():
        got = [x for x in v if x is not None]
        lines.append(f"  {kind}: {len(v)} faults, recovery max {max(got) if got else None} s"
                     f"{'' if len(got) == len(v) else f', {len(v) - len(got)} never recovered'}")
    for name, s in r["samples"].items():
        lines.append(f"  {name}: {s['received']} received, {s['missing_router']} missing in router outages, "
                     f"{s['missing_congestion']} dropped under load, {s['unaccounted']} unaccounted")
    for name, x in r["resources"].items():
        lines.append(f"  {name}: RSS {x.get('rss_first_mb')} -> {x.get('rss_last_mb')} MB, threads (median) "
                     f"{x.get('threads_first')} -> {x.get('threads_last')}, max {x.get('threads_first_max')} -> "
                     f"{x.get('threads_last_max')}")
    return lines


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="the soak with faults (issue 16)")
    ap.add_argument("--seconds", type=float, default=600.0)
    ap.add_argument("--rig-period", type=float, default=60.0, help="the rig restarts this often (s)")
    ap.add_argument("--router-down", type=float, default=2.0, help="how long the router stays dead (s)")
    ap.add_argument("--twin-down", type=float, default=1.0, help="how long the twin stays stopped (s)")
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "soak")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args(argv)
    for path in (RIG_BIN, FMU):
        if not path.is_file():
            print(f"{path} is missing: scripts/soak.sh builds it", file=sys.stderr)
            return 2
    soak = Soak(args.seconds, args.rig_period, args.out, args.router_down, args.twin_down, args.seed)
    try:
        report = soak.run()
    finally:
        for p in soak.procs:
            if p.alive():
                p.stop("term")
    text = json.dumps(report, indent=1)
    (args.out / "report.json").write_text(text)
    print(text)
    print("\n".join(summary_lines(report)), file=sys.stderr)
    return 0 if report["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
