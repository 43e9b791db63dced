"""``qball-ftc demo`` as a user gets it: the whole command timed from outside (its three
scenarios in four modes each, one flight after the other, then the twelve figures),
medians (min, max) over the repetitions.

    OPENBLAS_NUM_THREADS=1 python bench/demo_time.py [--reps 3] [--baseline CHECKOUT]

``--baseline`` times another checkout of the project (``git worktree add /tmp/base REV``)
in the same run, alternating with this one: before and after, side by side.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def timed_demo(out: Path, checkout: Path | None = None) -> float:
    cmd = [sys.executable, "-m", "companion.cli.main", "demo", "--out", str(out), "--quiet"]
    env = dict(os.environ, PYTHONPATH=str(checkout)) if checkout else None
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, env=env, cwd=checkout)
    return time.perf_counter() - t0


def measure(reps: int, baseline: Path | None = None) -> dict[str, list[float]]:
    """Wall seconds of each repetition, per setup (this checkout; the baseline's)."""
    setups: dict[str, Path | None] = {"qball-ftc demo": None}
    if baseline is not None:
        setups["baseline"] = baseline.resolve()
    times: dict[str, list[float]] = {label: [] for label in setups}
    with tempfile.TemporaryDirectory() as tmp:
        for rep in range(reps):
            for label, checkout in setups.items():
                out = Path(tmp) / f"demo-{rep}-{len(times[label])}-{label.replace(' ', '-')}"
                times[label].append(timed_demo(out, checkout))
    return times


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--reps", type=int, default=3, help="repetitions per setup (default 3)")
    p.add_argument("--baseline", type=Path, default=None, metavar="CHECKOUT")
    args = p.parse_args()
    times = measure(args.reps, args.baseline)
    print(f"qball-ftc demo --quiet, {args.reps} reps each, alternating")
    for label, ts in times.items():
        print(f"  {label:15s}: {statistics.median(ts):6.2f} s [{min(ts):.2f}, {max(ts):.2f}]")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
