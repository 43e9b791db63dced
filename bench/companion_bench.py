"""Companion compute per control step, and end-to-end lockstep speed over UDP.

Run:  OPENBLAS_NUM_THREADS=1 python bench/companion_bench.py
"""

from __future__ import annotations

import dataclasses
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _inprocess import measured_state
from _processes import flight
from _stats import summary

from companion import scenario as cs
from companion.core import CompanionCore
from sitl import scenario as ss
from sitl.plant import Plant

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "scenarios" / "paper-fig8.toml"
SATURATING = ROOT / "scenarios" / "saturating.toml"


def core_step(mode: str, scenario: Path = PAPER) -> tuple[list[float], list[float]]:
    """Time a whole flight's periods as the session flies them, the plant integrated
    in-process: ``CompanionCore.step`` (state in hand -> command) and, after it,
    ``CompanionCore.prepare`` (the next period's work done while the plant steps) [us]."""
    plant_sc = ss.load(scenario)
    sc = dataclasses.replace(cs.load(scenario), mode=cs.Mode(mode))
    plant = Plant(plant_sc, np.random.default_rng(1))
    core = CompanionCore(sc)
    step, ahead = [], []
    while plant.t_s < sc.duration_s:
        x = measured_state(plant.measure())
        t0 = time.perf_counter_ns()
        out = core.step(plant.t_s, x)
        t1 = time.perf_counter_ns()
        core.prepare()
        ahead.append((time.perf_counter_ns() - t1) / 1000.0)
        step.append((t1 - t0) / 1000.0)
        plant.step(tuple(float(u) for u in out.pwm_norm))
    return step, ahead


def end_to_end(mode: str, placement: str, repeats: int = 3) -> list[float]:
    """Simulated seconds per wall second of two processes in lockstep over loopback UDP
    (``placement``: ``_processes.PLACEMENTS``)."""
    rates = []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(repeats):
            r = flight(PAPER, mode, Path(tmp) / f"{k}.json", placement)
            rates.append(r["steps"] * 0.005 / r["wall_time_s"])
    return rates


if __name__ == "__main__":
    for mode in sys.argv[1:] or ["nominal"]:
        for name, path in (("paper flight, 40 s", PAPER), ("saturating, 25 s", SATURATING)):
            step, ahead = core_step(mode, path)
            print(f"[{mode}] companion core step ({name}):", summary(step))
            print(f"[{mode}]   and prepared after the command: ", summary(ahead))
            print(f"[{mode}]   both:                           ", summary(np.add(step, ahead)))
        for placement, how in (
            ("lone", "two CPUs (as qball-ftc run)"),
            ("shared", "one CPU (side by side)   "),
            ("free", "unpinned                 "),
        ):
            rates = end_to_end(mode, placement)
            print(
                f"[{mode}] end to end, lockstep over UDP, {how}: median "
                f"{statistics.median(rates):.1f}x real time "
                f"(runs: {', '.join(f'{r:.1f}' for r in rates)})"
            )
