"""End-to-end lockstep speed as a user gets it: ``qball-ftc run`` timed from outside.

The paper-lab scenario in ftc+replan with recording (what ``run`` always does), flown
for 40 s and for 2 s of simulation; the speed is the extra simulated time over the
extra wall time (so start-up, the controller design and the PNG cancel), the fixed cost
what the 2 s flight costs beyond its simulated part. Pinned (the default of ``run``)
and ``--no-pin`` side by side, alternating, medians over the repetitions.

    OPENBLAS_NUM_THREADS=1 python bench/run_speed.py [--reps 5]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path

from companion import scenario as scenario_mod

LONG_S, SHORT_S = 40.0, 2.0


def scenario_for(duration_s: float, folder: Path) -> Path:
    src = scenario_mod.find("paper-lab")
    text = src.read_text()
    data = tomllib.loads(text)
    old = f"duration_s = {data['duration_s']}"
    assert old in text, old
    path = folder / f"paper-lab-{duration_s:g}s.toml"
    path.write_text(text.replace(old, f"duration_s = {duration_s}"))
    return path


def timed_run(scenario: Path, out: Path, pinned: bool) -> float:
    cmd = [sys.executable, "-m", "companion.cli.main", "run", "--scenario", str(scenario)]
    cmd += ["--out", str(out), "--mode", "ftc+replan", "--quiet"]
    cmd += [] if pinned else ["--no-pin"]
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--reps", type=int, default=5, help="repetitions per setup (default 5)")
    args = p.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        files = {d: scenario_for(d, folder) for d in (LONG_S, SHORT_S)}
        times: dict[tuple[bool, float], list[float]] = {}
        for rep in range(args.reps):
            for pinned in (True, False):
                for d, f in files.items():
                    out = folder / f"out-{rep}-{pinned}-{d:g}"
                    times.setdefault((pinned, d), []).append(timed_run(f, out, pinned))
    print(f"qball-ftc run --scenario paper-lab --mode ftc+replan, {args.reps} reps each")
    for pinned in (True, False):
        t_long = statistics.median(times[(pinned, LONG_S)])
        t_short = statistics.median(times[(pinned, SHORT_S)])
        speed = (LONG_S - SHORT_S) / (t_long - t_short)
        fixed = t_short - SHORT_S / speed
        label = "pinned (default)" if pinned else "--no-pin        "
        spread = f"[{min(times[(pinned, LONG_S)]):.2f}, {max(times[(pinned, LONG_S)]):.2f}]"
        print(
            f"  {label}: {LONG_S:g} s flight {t_long:6.2f} s {spread}, {SHORT_S:g} s flight "
            f"{t_short:5.2f} s -> {speed:5.1f} x real time, fixed cost {fixed:4.2f} s per mode"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
