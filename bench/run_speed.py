"""End-to-end lockstep speed as a user gets it: ``qball-ftc run`` timed from outside.

The paper-lab scenario in ftc+replan with recording (what ``run`` always does), flown
for 40 s and for 2 s of simulation; the speed is the extra simulated time over the
extra wall time (so start-up, the controller design and the PNG cancel), the fixed cost
what the 2 s flight costs beyond its simulated part, as ``run`` flies one mode (the
plant and the companion pinned to two CPUs), alternating, medians over the repetitions.

    OPENBLAS_NUM_THREADS=1 python bench/run_speed.py [--reps 5] [--baseline CHECKOUT]

``--baseline`` flies another checkout of the project (``git worktree add /tmp/base REV``)
beside this one in the same run: before and after, side by side (a checkout from before
issue 13's session 8 pins the lone flight, as ``run`` then did).
"""

from __future__ import annotations

import argparse
import os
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


def timed_run(
    scenario: Path, out: Path, no_pin: bool = False, checkout: Path | None = None
) -> float:
    cmd = [sys.executable, "-m", "companion.cli.main", "run", "--scenario", str(scenario)]
    cmd += ["--out", str(out), "--mode", "ftc+replan", "--quiet"]
    cmd += ["--no-pin"] if no_pin else []
    env = dict(os.environ, PYTHONPATH=str(checkout)) if checkout else None
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, env=env, cwd=checkout)
    return time.perf_counter() - t0


SETUPS = {"qball-ftc run    ": (False, None)}  # one mode: on two CPUs (cli/run.py)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--reps", type=int, default=5, help="repetitions per setup (default 5)")
    p.add_argument("--baseline", type=Path, default=None, metavar="CHECKOUT")
    args = p.parse_args()
    setups = dict(SETUPS)
    if args.baseline:
        setups["baseline        "] = (False, args.baseline.resolve())
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        files = {d: scenario_for(d, folder) for d in (LONG_S, SHORT_S)}
        times: dict[tuple[str, float], list[float]] = {}
        for rep in range(args.reps):
            for label, (no_pin, checkout) in setups.items():
                for d, f in files.items():
                    out = folder / f"out-{rep}-{len(times)}-{d:g}"
                    times.setdefault((label, d), []).append(timed_run(f, out, no_pin, checkout))
    print(f"qball-ftc run --scenario paper-lab --mode ftc+replan, {args.reps} reps each")
    for label in setups:
        t_long = statistics.median(times[(label, LONG_S)])
        t_short = statistics.median(times[(label, SHORT_S)])
        speed = (LONG_S - SHORT_S) / (t_long - t_short)
        fixed = t_short - SHORT_S / speed
        spread = f"[{min(times[(label, LONG_S)]):.2f}, {max(times[(label, LONG_S)]):.2f}]"
        short = f"[{min(times[(label, SHORT_S)]):.2f}, {max(times[(label, SHORT_S)]):.2f}]"
        print(
            f"  {label}: {LONG_S:g} s flight {t_long:6.2f} s {spread}, {SHORT_S:g} s flight "
            f"{t_short:5.2f} s {short} -> {speed:5.1f} x real time, fixed cost {fixed:4.2f} s"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
