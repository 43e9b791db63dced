"""The machine's own stalls: a process per CPU that sleeps 1 ms at a time and notes every
wake-up that came late.

A flight in real time misses its period when its process does not run. Whether that is
the flight's doing (a collection, a chunk flush, a long step) or the machine's (a virtual
CPU the host did not run, an interrupt storm) the flight's log cannot tell. This probe
can: it does nothing but sleep, on one CPU, at real-time priority where it is allowed
(``SCHED_FIFO``: no process of the flight can delay it), so a late wake-up of several ms
is time that CPU did not give any process (a virtual CPU the host did not run, or the
kernel's own work). A flight's gap that such a stall covers is the machine's.

    python bench/_stall_probe.py --seconds 600            # the machine alone
    (bench/realtime_jitter.py --probe runs one per CPU beside the flight)

The clock is ``time.time_ns()``, the clock of a real-time flight's log.
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

SLEEP_S = 0.001
LATE_NS = 2_000_000  # a wake-up this much later than asked is a stall


@dataclass(frozen=True)
class Stall:
    """A time the probe's CPU ran nothing of the probe's: [start_ns, end_ns], wall clock."""

    start_ns: int
    end_ns: int

    @property
    def ms(self) -> float:
        return (self.end_ns - self.start_ns) / 1e6


def realtime_priority() -> str:
    """Take ``SCHED_FIFO`` priority 1 if allowed; the policy the probe runs at."""
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
    except (PermissionError, OSError, AttributeError):
        return "normal"
    return "fifo"


def watch(seconds: float, stop: list[bool]) -> tuple[int, list[Stall]]:
    """Sleep 1 ms at a time for ``seconds`` (or until ``stop[0]``); the wake-ups and stalls."""
    stalls: list[Stall] = []
    wakeups = 0
    end = time.monotonic() + seconds
    while not stop[0] and time.monotonic() < end:
        before = time.time_ns()
        time.sleep(SLEEP_S)
        after = time.time_ns()
        wakeups += 1
        if after - before - SLEEP_S * 1e9 > LATE_NS:
            stalls.append(Stall(before + int(SLEEP_S * 1e9), after))
    return wakeups, stalls


def probe(cpu: int, seconds: float, out: Path) -> None:
    """Watch ``cpu`` until ``seconds`` pass or SIGTERM; write the stalls to ``out`` (JSON)."""
    os.sched_setaffinity(0, {cpu})
    policy = realtime_priority()
    gc.disable()  # the probe allocates only for stalls: a collection would be its own
    stop = [False]
    signal.signal(signal.SIGTERM, lambda *_: stop.__setitem__(0, True))
    wakeups, stalls = watch(seconds, stop)
    record = {"cpu": cpu, "policy": policy, "wakeups": wakeups}
    record["stalls_ns"] = [[s.start_ns, s.end_ns] for s in stalls]
    out.write_text(json.dumps(record))


def read(path: Path) -> tuple[int, str, list[Stall]]:
    """(cpu, policy, stalls) from a probe's file."""
    r = json.loads(path.read_text())
    return r["cpu"], r["policy"], [Stall(a, b) for a, b in r["stalls_ns"]]


class Probes:
    """One probe process per CPU of this process, for the time of a ``with`` block."""

    def __init__(self, folder: Path, seconds: float = 24 * 3600.0) -> None:
        self.folder, self.seconds = folder, seconds
        self.cpus = sorted(os.sched_getaffinity(0))
        self._procs: list[subprocess.Popen[bytes]] = []

    def __enter__(self) -> Probes:
        for cpu in self.cpus:
            cmd = [sys.executable, __file__, "--cpu", str(cpu), "--seconds", str(self.seconds)]
            cmd += ["--out", str(self.path(cpu))]
            self._procs.append(subprocess.Popen(cmd))
        time.sleep(0.3)  # started and pinned before the flight starts
        return self

    def __exit__(self, *exc: object) -> None:
        for proc in self._procs:
            proc.send_signal(signal.SIGTERM)
        for proc in self._procs:
            proc.wait(timeout=10)

    def path(self, cpu: int) -> Path:
        return self.folder / f"probe-cpu{cpu}.json"

    def stalls(self) -> dict[int, tuple[str, list[Stall]]]:
        """Per CPU: the probe's policy and its stalls."""
        out = {}
        for cpu in self.cpus:
            c, policy, stalls = read(self.path(cpu))
            out[c] = (policy, stalls)
        return out


def overlap_ms(stalls: list[Stall], start_ns: int, end_ns: int) -> float:
    """How much of [start_ns, end_ns] the stalls cover [ms]."""
    covered = sum(max(0, min(s.end_ns, end_ns) - max(s.start_ns, start_ns)) for s in stalls)
    return covered / 1e6


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seconds", type=float, default=60.0)
    p.add_argument("--cpu", type=int, default=None, help="watch this CPU only (else every one)")
    p.add_argument("--out", type=Path, default=None, help="with --cpu: write JSON here")
    args = p.parse_args()
    if args.cpu is not None and args.out is not None:
        probe(args.cpu, args.seconds, args.out)
        return 0
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        with Probes(Path(tmp), args.seconds) as probes:
            time.sleep(args.seconds + 0.5)
        for cpu, (policy, stalls) in probes.stalls().items():
            big = [s for s in stalls if s.ms > 10.0]
            worst = max((s.ms for s in stalls), default=0.0)
            print(
                f"  CPU {cpu} ({policy}): {len(stalls)} stalls > {LATE_NS / 1e6:g} ms, "
                f"{len(big)} > 10 ms, longest {worst:.1f} ms"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
