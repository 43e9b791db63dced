"""Campaign throughput as a user gets it: ``qball-ftc campaign`` timed from outside,
with 1 and 2 local workers, alternating, medians (min, max) over the repetitions.

The campaign: paper-fig8 shortened to 10 s, motors 1-4 x modes ftc and ftc+replan
(8 lockstep flights over loopback UDP, recording on). Each repetition flies into a new
folder, so nothing is resumed.

    OPENBLAS_NUM_THREADS=1 python bench/campaign_throughput.py [--reps 3] [--baseline CHECKOUT]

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

from companion import scenario as scenario_mod

DURATION_S = 10.0
AXES = '"faults.0.motor" = [1, 2, 3, 4]\n"companion.mode" = ["ftc", "ftc+replan"]\n'
RUNS = 8


def write_campaign(folder: Path) -> Path:
    text = scenario_mod.find("paper-fig8").read_text()
    assert "duration_s = 40.0" in text
    (folder / "base.toml").write_text(
        text.replace("duration_s = 40.0", f"duration_s = {DURATION_S}")
    )
    path = folder / "campaign.toml"
    path.write_text(f'base = "base.toml"\n[axes]\n{AXES}')
    return path


def timed(campaign: Path, out: Path, workers: int, checkout: Path | None = None) -> float:
    cmd = [sys.executable, "-m", "companion.cli.main", "campaign", str(campaign)]
    cmd += ["--out", str(out), "--workers", str(workers), "--quiet"]
    env = dict(os.environ, PYTHONPATH=str(checkout)) if checkout else None
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, env=env, cwd=checkout)
    return time.perf_counter() - t0


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--reps", type=int, default=3, help="repetitions per setup (default 3)")
    p.add_argument("--baseline", type=Path, default=None, metavar="CHECKOUT")
    args = p.parse_args()
    checkouts = {"": None, "baseline ": args.baseline.resolve()} if args.baseline else {"": None}
    times: dict[tuple[str, int], list[float]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        campaign = write_campaign(Path(tmp))
        for rep in range(args.reps):
            for label, checkout in checkouts.items():
                for workers in (1, 2):
                    out = Path(tmp) / f"out-{rep}-{len(times)}-{workers}-{bool(label)}"
                    t = timed(campaign, out, workers, checkout)
                    times.setdefault((label, workers), []).append(t)
    print(f"qball-ftc campaign: {RUNS} flights of {DURATION_S:g} s, {args.reps} reps each")
    for (label, workers), ts in times.items():
        t = statistics.median(ts)
        print(
            f"  {label}--workers {workers}: {t:6.2f} s [{min(ts):.2f}, {max(ts):.2f}] -> "
            f"{RUNS / t * 60:5.1f} runs/min, {RUNS * DURATION_S / t:5.2f} simulated s per wall s"
        )
    for label in checkouts:
        ratio = statistics.median(times[(label, 1)]) / statistics.median(times[(label, 2)])
        print(f"  {label}2 workers / 1 worker throughput: {ratio:.2f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
