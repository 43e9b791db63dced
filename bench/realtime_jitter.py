"""Real time as a user flies it: the interval between the commands the companion sends,
``qball-ftc run --realtime``, read back from the log (in real time the log time is the
wall clock at sending). Percentiles over every interval, and the gaps over 10 ms.

    OPENBLAS_NUM_THREADS=1 python bench/realtime_jitter.py [--duration-s 60] [--baseline CHECKOUT]

``--baseline`` flies another checkout first, then this one: before and after.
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


def stalls(log: Path, t_ns: np.ndarray) -> list[str]:
    """Each gap over 10 ms: when it began (s into the flight) and the decisions logged
    within 50 ms before it ended (what the loop was busy with)."""
    decisions = [
        (m.log_ns, m.json().get("kind", "?")) for m in messages(log, ("/companion/decision",))
    ]
    out = []
    for k in np.flatnonzero(np.diff(t_ns) > GAP_MS * 1e6):
        start, end = t_ns[k], t_ns[k + 1]
        busy = [kind for t, kind in decisions if start - 50_000_000 <= t <= end]
        out.append(
            f"{(start - t_ns[0]) / 1e9:.2f} s: {(end - start) / 1e6:.1f} ms"
            + (f" ({', '.join(busy)})" if busy else "")
        )
    return out


def fly(duration_s: float, folder: Path, checkout: Path | None) -> np.ndarray:
    scenario = scenario_for(duration_s, folder)
    out = folder / f"out-{'base' if checkout else 'this'}"
    cmd = [sys.executable, "-m", "companion.cli.main", "run", "--scenario", str(scenario)]
    cmd += ["--out", str(out), "--mode", "ftc+replan", "--realtime", "--quiet"]
    env = dict(os.environ, PYTHONPATH=str(checkout)) if checkout else None
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, env=env, cwd=checkout)
    log = out / "ftc+replan.mcap"
    t_ns = sent_ns(log)
    for line in stalls(log, t_ns):
        print(f"    gap at {line}")
    return np.diff(t_ns) / 1e6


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
    args = p.parse_args()
    setups = {"baseline": args.baseline.resolve()} if args.baseline else {}
    setups["this"] = None  # type: ignore[assignment]
    with tempfile.TemporaryDirectory() as tmp:
        for label, checkout in setups.items():
            s = stats(fly(args.duration_s, Path(tmp), checkout))
            print(
                f"  {label:<8}: {s['n']} intervals, p50 {s['p50_ms']:.2f}, p99 {s['p99_ms']:.2f}, "
                f"p99.9 {s['p999_ms']:.2f}, max {s['max_ms']:.2f} ms; "
                f"{s['gaps_over_10ms']} gaps > {GAP_MS:g} ms"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
