"""Faults that change (issue 9): a ramp and an intermittent loss, flown in-process in ``ftc``
on the paper's scenario; every diagnosis, time at the limit, and the hover error after 20 s.

Run:  OPENBLAS_NUM_THREADS=1 python bench/changing_faults.py
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _inprocess import ROOT, fly

from companion.state import POSITION
from sitl.faults import FaultProfile, ScheduledFault

PAPER = ROOT / "scenarios" / "paper-fig8.toml"
GOAL_XYZ = np.array([-1.5, 0.0, 0.5])
CASES = {
    "ramp, motor 3, 0 -> 30 % over 5 s from 3 s": (
        ScheduledFault(3, 0.3, 3.0, FaultProfile.RAMP, 5.0),
    ),
    "intermittent, motor 4, 30 %, 1 s on / 1 s off from 3 s": (
        ScheduledFault(4, 0.3, 3.0, FaultProfile.INTERMITTENT, period_s=2.0, duty=0.5),
    ),
}


def flight(faults: tuple[ScheduledFault, ...]) -> tuple[np.ndarray, list[str], list[float]]:
    """Time at the limit per motor, the diagnoses, and the hover errors after 20 s."""
    sat = np.zeros(4)
    diagnoses: list[str] = []
    errors: list[float] = []

    def on_step(out: Any, x: np.ndarray, t: float) -> None:
        sat[:] += 0.005 * out.saturated
        diagnoses.extend(
            f"{e.t_s:.2f} s:{e.text[len('fault diagnosed:') :]}"
            for e in out.events
            if e.kind.value == "fault_diagnosed"
        )
        if t >= 20.0:
            errors.append(float(np.linalg.norm(x[POSITION] - GOAL_XYZ)))

    fly(PAPER, "ftc", 1, faults, on_step=on_step)
    return sat, diagnoses, errors


def main() -> int:
    for name, faults in CASES.items():
        sat, diagnoses, errors = flight(faults)
        print(name)
        print(f"  time at the limit per motor [s]: {np.round(sat, 3).tolist()}")
        print(
            f"  hover error after 20 s: mean {100 * np.mean(errors):.2f} cm, "
            f"max {100 * np.max(errors):.2f} cm"
        )
        print(f"  {len(diagnoses)} diagnoses; first: {'; '.join(diagnoses[:4])}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
