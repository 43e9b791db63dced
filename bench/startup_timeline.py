"""Where a short flight's wall time goes: the plant and the companion started as
``qball-ftc run`` starts them (one CPU, lockstep, recording on), with the time of each
line they print.

    OPENBLAS_NUM_THREADS=1 python bench/startup_timeline.py [--duration-s 2]
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from companion import scenario as scenario_mod
from companion.flights.process import loop_cpu


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--duration-s", type=float, default=2.0)
    args = p.parse_args()
    t0 = time.perf_counter()

    def stamp(what: str) -> None:
        print(f"{time.perf_counter() - t0:7.3f} s  {what}", flush=True)

    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", PYTHONUNBUFFERED="1")
    cpu = loop_cpu()
    with tempfile.TemporaryDirectory() as tmp:
        text = scenario_mod.find("paper-lab").read_text()
        scenario = Path(tmp) / "short.toml"
        scenario.write_text(
            re.sub(r"duration_s = [0-9.]+", f"duration_s = {args.duration_s}", text)
        )
        plant = subprocess.Popen(
            [sys.executable, "-m", "sitl", "--listen", "udpin:127.0.0.1:0",
             "--scenario", str(scenario)],
            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, env=env,
        )  # fmt: skip
        if cpu is not None:
            os.sched_setaffinity(plant.pid, {cpu})
        assert plant.stdout is not None
        line = plant.stdout.readline()
        stamp(f"plant: {line.strip()}")
        port = re.search(r"127\.0\.0\.1:(\d+)", line)
        assert port is not None, line
        companion = subprocess.Popen(
            [sys.executable, "-m", "companion.cli.companion",
             "--plant", f"udpout:127.0.0.1:{port.group(1)}", "--gcs", "udpin:127.0.0.1:0",
             "--scenario", str(scenario), "--mode", "ftc+replan",
             "--record", str(Path(tmp) / "f.mcap"), "--result", str(Path(tmp) / "r.json")],
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env,
        )  # fmt: skip
        if cpu is not None:
            os.sched_setaffinity(companion.pid, {cpu})
        assert companion.stdout is not None
        for out in companion.stdout:
            stamp(f"companion: {out.strip()[:72]}")
        companion.wait()
        stamp("companion exited")
        plant.terminate()
        plant.wait()
        stamp("plant reaped")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
