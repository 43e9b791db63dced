"""Companion step latency with and without recording, side by side, over UDP in lockstep.

The latency is the companion's own time per period, from the state in hand to the
command sent (core step, recording hand-off, encoding, heartbeat and ground-station
work), measured inside the process; the runs alternate so both see the same machine.

Run:  OPENBLAS_NUM_THREADS=1 python bench/recording_bench.py [--repeats N]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from companion.run_command import pin

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "saturating.toml"


def flight(record: bool, tmp: Path, k: int) -> dict[str, float]:
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    plant = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "sitl",
            "--listen",
            "udpin:127.0.0.1:0",
            "--scenario",
            str(SCENARIO),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
        env=env,
    )
    pin(plant.pid)
    assert plant.stdout is not None
    port = plant.stdout.readline().split("udpin:127.0.0.1:")[1].split()[0]
    result = tmp / f"{k}.json"
    extra = ["--record", str(tmp / f"{k}.mcap")] if record else []
    comp = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "companion.companion_cli",
            "--plant",
            f"udpout:127.0.0.1:{port}",
            "--scenario",
            str(SCENARIO),
            "--mode",
            "ftc+replan",
            "--quiet",
            "--result",
            str(result),
            *extra,
        ],
        env=env,
    )
    pin(comp.pid)
    assert comp.wait() == 0
    plant.terminate()
    plant.wait()
    return json.loads(result.read_text())


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    rows: dict[bool, list[dict[str, float]]] = {False: [], True: []}
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.repeats):
            for record in (False, True):
                rows[record].append(flight(record, Path(tmp), 2 * k + record))
    for record in (False, True):
        r = rows[record]
        med = statistics.median(x["step_latency_median_us"] for x in r)
        p99 = statistics.median(x["step_latency_p99_us"] for x in r)
        speed = statistics.median(x["steps"] * 0.005 / x["wall_time_s"] for x in r)
        dropped = sum(x["recorder_dropped"] for x in r)
        print(
            f"{'recording   ' if record else 'no recording'}: step latency median {med:6.1f} us,"
            f" p99 {p99:6.1f} us; end to end {speed:4.1f}x real time; dropped {dropped} "
            f"(median of {len(r)} runs of 25 s)"
        )
    base = statistics.median(x["step_latency_median_us"] for x in rows[False])
    rec = statistics.median(x["step_latency_median_us"] for x in rows[True])
    print(f"recording adds {100 * (rec - base) / base:.1f} % to the median step latency")


if __name__ == "__main__":
    main()
