"""How a flight's cost grows with its length, as ``qball-ftc run`` flies it: wall time,
the largest resident memory of any of its processes, and the log's size, for flights of
10 s, 100 s (and 1000 s with ``--long``) of paper-lab in ftc+replan, recording on.

The memory is the children's ``ru_maxrss`` as a wrapper process sees them: the largest
of the command, the plant, the companion and its recorder.

    OPENBLAS_NUM_THREADS=1 python bench/scaling.py [--long]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

from run_speed import scenario_for

WRAPPER = """
import resource, subprocess, sys, time
t0 = time.perf_counter()
subprocess.run(sys.argv[1:], check=True, stdout=subprocess.DEVNULL)
print(time.perf_counter() - t0, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)
"""


def run_cost(duration_s: float, folder: Path) -> dict[str, Any]:
    scenario = scenario_for(duration_s, folder)
    out = folder / f"out-{duration_s:g}"
    cmd = [sys.executable, "-m", "companion.cli.main", "run", "--scenario", str(scenario)]
    cmd += ["--out", str(out), "--mode", "ftc+replan", "--quiet"]
    done = subprocess.run(
        [sys.executable, "-c", WRAPPER, *cmd], check=True, capture_output=True, text=True
    )
    wall_s, rss_kb = done.stdout.split()
    return {
        "duration_s": duration_s,
        "wall_s": float(wall_s),
        "max_rss_mb": int(rss_kb) / 1024,
        "mcap_mb": (out / "ftc+replan.mcap").stat().st_size / 1e6,
    }


def measure(durations: tuple[float, ...]) -> list[dict[str, Any]]:
    with tempfile.TemporaryDirectory() as tmp:
        return [run_cost(d, Path(tmp)) for d in durations]


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--long", action="store_true", help="also 1000 s (about 3 minutes)")
    args = p.parse_args()
    rows = measure((10.0, 100.0, 1000.0) if args.long else (10.0, 100.0))
    for r in rows:
        print(
            f"  {r['duration_s']:6.0f} s flight: {r['wall_s']:7.1f} s wall, max RSS "
            f"{r['max_rss_mb']:6.1f} MB, log {r['mcap_mb']:7.1f} MB"
        )
    print(json.dumps(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
