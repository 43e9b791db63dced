"""Companion step latency with and without recording, side by side, over UDP in lockstep.

The latency is the companion's own time per period, from the state in hand to the
command sent (the core step, encoding, the heartbeat when due; since issue 13's eighth
session the recording hand-off and the ground-station work follow the send), measured
inside the process; the runs alternate so both see the same machine.
The plant and the companion go on two CPUs, as ``qball-ftc run`` flies one flight (on one
CPU the plant's whole step would count: waking it preempts the companion inside
``sendto``; unpinned it does so a third of the time).

Run:  OPENBLAS_NUM_THREADS=1 python bench/recording_bench.py [--repeats N]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _processes import flight

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "saturating.toml"


def flights(repeats: int) -> dict[bool, list[dict[str, float]]]:
    """The companion's result records of ``repeats`` flights without (False) and with
    (True) recording, alternating."""
    rows: dict[bool, list[dict[str, float]]] = {False: [], True: []}
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(repeats):
            for record in (False, True):
                extra = ["--record", str(Path(tmp) / f"{k}.mcap")] if record else []
                rows[record].append(
                    flight(
                        SCENARIO, "ftc+replan", Path(tmp) / f"{2 * k + record}.json", "lone", *extra
                    )
                )
    return rows


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    rows = flights(args.repeats)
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
