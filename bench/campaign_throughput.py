"""Campaign throughput as a user gets it: ``qball-ftc campaign`` timed from outside,
with 1 and 2 local workers, alternating, medians (min, max) over the repetitions.

The campaign: paper-fig8 shortened to 10 s, motors 1-4 x modes ftc and ftc+replan
(8 lockstep flights over loopback UDP, recording on). Each repetition flies into a new
folder, so nothing is resumed.

    OPENBLAS_NUM_THREADS=1 python bench/campaign_throughput.py [--reps 3]
"""

from __future__ import annotations

import argparse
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


def timed(campaign: Path, out: Path, workers: int) -> float:
    cmd = [sys.executable, "-m", "companion.cli.main", "campaign", str(campaign)]
    cmd += ["--out", str(out), "--workers", str(workers), "--quiet"]
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--reps", type=int, default=3, help="repetitions per setup (default 3)")
    args = p.parse_args()
    times: dict[int, list[float]] = {1: [], 2: []}
    with tempfile.TemporaryDirectory() as tmp:
        campaign = write_campaign(Path(tmp))
        for rep in range(args.reps):
            for workers in times:
                times[workers].append(timed(campaign, Path(tmp) / f"out-{rep}-{workers}", workers))
    print(f"qball-ftc campaign: {RUNS} flights of {DURATION_S:g} s, {args.reps} reps each")
    for workers, ts in times.items():
        t = statistics.median(ts)
        print(
            f"  --workers {workers}: {t:6.2f} s [{min(ts):.2f}, {max(ts):.2f}] -> "
            f"{RUNS / t * 60:5.1f} runs/min, {RUNS * DURATION_S / t:5.2f} simulated s per wall s"
        )
    ratio = statistics.median(times[1]) / statistics.median(times[2])
    print(f"  2 workers / 1 worker throughput: {ratio:.2f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
