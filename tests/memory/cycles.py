"""Instantiate / run / free cycles of all eight FMUs through fmpy, for the memory checks of
scripts/memcheck.sh: `cycles` in all (spread over the eight FMUs), each instantiating, initializing,
running 100 communication steps of 1 ms (the plant on the paper's sine command, with an FMU state
got, serialized, deserialized, set and freed), terminating and freeing. It prints the resident
memory and thread count every cycle and fails if either grows beyond a bound (a leak that outlives
a freed instance shows as growth): resident memory by at most 2 MB over the last three quarters of
the cycles (unless --no-rss), threads by at most 2."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "python"))

from conftest import Plant, read_inputs  # noqa: E402

MODELS = ["TendonJoint", "TendonJointController", "TendonJointServo", "OpticalTracker"]


def rss_kb() -> int:
    for line in open("/proc/self/status"):
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    return 0


def threads() -> int:
    for line in open("/proc/self/status"):
        if line.startswith("Threads:"):
            return int(line.split()[1])
    return 0


def cycle(version: str, model: str, h) -> None:
    p = Plant(version, "CS", name=f"cycle-{model}", model=model)
    p.init()
    for k in range(100):
        if model == "TendonJoint":
            p.set(**{f"h{j}": float(h[f"h{j}"][k]) for j in range(1, 5)})
            if k == 50:
                s = p.get_state()
                b = p.serialize(s)
                s2 = p.deserialize(b)
                p.set_state(s2)
                p.free_state(s2)
                p.free_state(s)
        p.step(1e-3)
        if model == "TendonJoint":
            p.get("theta1", "t1")
    p.fmu.terminate()
    p.free()


def main(cycles: int = 200, check_rss: bool = True) -> None:
    h = read_inputs()
    rss, thr = [], []
    for k in range(cycles):
        version = ["2.0", "3.0"][k % 2]
        model = MODELS[(k // 2) % len(MODELS)]
        cycle(version, model, h)
        rss.append(rss_kb())
        thr.append(threads())
        print(f"cycle {k + 1}/{cycles}: FMI {version} {model}, rss {rss[-1]} kB, {thr[-1]} threads", flush=True)
    # the first cycles load the eight libraries and warm the allocator; after that memory stays flat
    settled = rss[max(len(rss) // 4, 8) - 1]
    grew = rss[-1] - settled
    print(f"rss after a quarter of the cycles {settled} kB, at the end {rss[-1]} kB ({grew:+d} kB); "
          f"threads {thr[0]} .. {max(thr)}")
    if check_rss:
        assert grew < 2048, f"resident memory grew by {grew} kB over the last three quarters of the cycles"
    assert max(thr) <= thr[0] + 2, f"threads grew from {thr[0]} to {max(thr)}"


if __name__ == "__main__":
    # --no-rss under a memory checker: valgrind's and AddressSanitizer's own bookkeeping (the
    # sanitizer's quarantine of freed blocks above all) grows the resident set by design
    args = [a for a in sys.argv[1:] if a != "--no-rss"]
    main(int(args[0]) if args else 200, check_rss="--no-rss" not in sys.argv[1:])
