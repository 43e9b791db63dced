"""Real time as a user flies it: the interval between the commands the companion sends,
``qball-ftc run --realtime``, read back from the log (in real time the log time is the
wall clock at sending). Percentiles over every interval, and the gaps over 10 ms.

    OPENBLAS_NUM_THREADS=1 python bench/realtime_jitter.py [--duration-s 60] [--baseline CHECKOUT]
        [--probe]

``--baseline`` flies another checkout first, then this one: before and after. ``--probe``
runs the machine's stall probe (``bench/_stall_probe.py``) on every CPU beside the flight
and names, for each gap, how long each CPU ran nothing of the probe's within it. The
probe runs at real-time priority, so nothing of the flight's can hold it off: such a stall
is time the CPU was not there (the host ran something else). The flight's two processes
wait on each other, so a stall of either CPU holds the flight up; a gap that, less the
longest stall within it, is under 10 ms was the machine's.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
from _processes import checkouts
from _stall_probe import LATE_NS, Probes, Stall, overlap_ms
from run_speed import scenario_for

from companion.log.reader import messages

SERVO_OUTPUT_RAW = 36
GAP_MS = 10.0


def sent_ns(log: Path) -> np.ndarray:
    """Wall-clock times of the SERVO_OUTPUT_RAW frames sent to the plant."""
    t_ns = [
        m.log_ns
        for m in messages(log, ("/mavlink/companion_to_plant",))
        if int.from_bytes(m.data[7:10], "little") == SERVO_OUTPUT_RAW  # MAVLink 2 msgid
    ]
    return np.array(t_ns, dtype=np.int64)


def stalls(
    log: Path, t_ns: np.ndarray, machine: dict[int, list[Stall]] | None = None
) -> tuple[list[str], int]:
    """Each gap over 10 ms: when it began (s into the flight), the decisions logged within
    50 ms before it ended (what the loop was busy with) and, with the probes' ``machine``
    stalls per CPU, how much of it each CPU stalled; and how many gaps were the machine's
    (less the longest stall of a CPU within it, under 10 ms)."""
    decisions = [
        (m.log_ns, m.json().get("kind", "?")) for m in messages(log, ("/companion/decision",))
    ]
    out, machines = [], 0
    for k in np.flatnonzero(np.diff(t_ns) > GAP_MS * 1e6):
        start, end = int(t_ns[k]), int(t_ns[k + 1])
        busy = [kind for t, kind in decisions if start - 50_000_000 <= t <= end]
        line = f"{(start - t_ns[0]) / 1e9:.2f} s: {(end - start) / 1e6:.1f} ms"
        line += f" ({', '.join(busy)})" if busy else ""
        if machine:
            seen = {cpu: overlap_ms(s, start, end) for cpu, s in machine.items()}
            line += "; stalled " + ", ".join(f"CPU {c} {ms:.1f} ms" for c, ms in seen.items())
            if (end - start) / 1e6 - max(seen.values()) < GAP_MS:
                machines += 1
                line += ": the machine's"
        out.append(line)
    return out, machines


def fly(
    duration_s: float, folder: Path, checkout: Path | None, probe: bool = False
) -> tuple[np.ndarray, list[str], dict[str, Any]]:
    """The intervals between commands sent [ms], a line per gap over 10 ms (and with
    ``probe`` per CPU's probe), and with ``probe`` how many gaps were the machine's."""
    scenario = scenario_for(duration_s, folder)
    out = folder / f"out-{'base' if checkout else 'this'}"
    cmd = [sys.executable, "-m", "companion.cli.main", "run", "--scenario", str(scenario)]
    cmd += ["--out", str(out), "--mode", "ftc+replan", "--realtime", "--quiet"]
    env = dict(os.environ, PYTHONPATH=str(checkout)) if checkout else None
    machine: dict[int, list[Stall]] | None = None
    if probe:
        with Probes(folder) as probes:
            subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, env=env, cwd=checkout)
        seen = probes.stalls()
        machine = {cpu: s for cpu, (_, s) in seen.items()}
    else:
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, env=env, cwd=checkout)
    log = out / "ftc+replan.mcap"
    t_ns = sent_ns(log)
    gaps, machines = stalls(log, t_ns, machine)
    lines = [f"gap at {line}" for line in gaps]
    found: dict[str, Any] = {}
    if probe:
        found = {"machine_gaps": machines}
        for cpu, (policy, s) in seen.items():
            lines.append(
                f"probe on CPU {cpu} ({policy}): {len(s)} stalls > {LATE_NS / 1e6:g} ms, "
                f"{sum(x.ms > GAP_MS for x in s)} > {GAP_MS:g} ms, "
                f"longest {max((x.ms for x in s), default=0.0):.1f} ms"
            )
    return np.diff(t_ns) / 1e6, lines, found


def stats(dt: np.ndarray) -> dict[str, Any]:
    p50, p99, p999 = np.percentile(dt, [50, 99, 99.9])
    return {
        "n": int(dt.size), "p50_ms": float(p50), "p99_ms": float(p99), "p999_ms": float(p999),
        "max_ms": float(dt.max()), "gaps_over_10ms": int((dt > GAP_MS).sum()),
    }  # fmt: skip


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--duration-s", type=float, default=60.0)
    p.add_argument("--baseline", type=Path, default=None, metavar="CHECKOUT")
    p.add_argument("--probe", action="store_true", help="the machine's stalls beside the flight")
    args = p.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        for label, checkout in checkouts(args.baseline).items():
            dt, lines, found = fly(args.duration_s, Path(tmp), checkout, args.probe)
            for line in lines:
                print(f"    {line}")
            s = stats(dt)
            print(
                f"  {label:<8}: {s['n']} intervals, p50 {s['p50_ms']:.2f}, p99 {s['p99_ms']:.2f}, "
                f"p99.9 {s['p999_ms']:.2f}, max {s['max_ms']:.2f} ms; "
                f"{s['gaps_over_10ms']} gaps > {GAP_MS:g} ms"
                + (f", {found['machine_gaps']} of them the machine's" if found else "")
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
