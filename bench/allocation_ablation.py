"""The yaw-last allocation with one part taken out, on the flights its thrust stage acts
in (issue 9, session 10: 40 % losses on the 1.4 kg vehicle of the re-planning sweep).

    OPENBLAS_NUM_THREADS=1 python bench/allocation_ablation.py [VARIANT ...]

Variants: ``shipped``; ``no-allowance`` (past the yaw limit no shift beyond the one that
cancels the command's yaw torque); ``hold-all`` (every integrator holds while thrust is
given up, not the height one alone); ``no-thrust`` (what the shift leaves above the
ceiling is clipped, as before session 10). In-process flights, seed 1, as the sweep.
"""

from __future__ import annotations

import sys
from multiprocessing import Pool
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
import replan_sweep

import companion.allocation as allocation
import companion.control as control
import companion.core as core

CASES = (
    ("hover", 3), (0.0, 1), (0.0, 2), (0.0, 3), (0.0, 4),
    (0.25, 1), (0.25, 2), (0.25, 3), (0.25, 4), (0.5, 2),
)  # fmt: skip
VARIANTS = ("shipped", "no-allowance", "hold-all", "no-thrust")
VEHICLE = "1.4 kg, 30 deg, rho 0.9"


def _take_out(variant: str) -> None:
    if variant == "no-allowance":
        window = allocation.shift_window
        core.shift_window = lambda psi, rate, limit, u, allowance=0.0: window(  # type: ignore[assignment]
            psi, rate, limit, u, 0.0
        )
    elif variant == "hold-all":
        integrate = control.LqrController.integrate

        def hold_all(self: Any, x: Any, x_ref: Any, sat: bool, dt: float, yaw: float = 0.0,
                     thrust: float = 0.0) -> None:  # fmt: skip
            integrate(self, x, x_ref, sat or thrust > 0.0, dt, yaw, 0.0)

        control.LqrController.integrate = hold_all  # type: ignore[method-assign]
    elif variant == "no-thrust":
        allocate = allocation.allocate

        def clip_instead(*args: Any) -> allocation.Allocation:
            a = allocate(*args)
            return allocation.Allocation(a.pwm_nom + a.thrust_shift, a.yaw_shift, 0.0)

        core.allocate = clip_instead  # type: ignore[assignment]


def one(job: tuple[str, Any, int]) -> dict[str, Any]:
    variant, onset, motor = job
    _take_out(variant)
    return replan_sweep.one((VEHICLE, "ftc+replan", onset, motor, 0.4, None, None))


def main() -> int:
    variants = sys.argv[1:] or list(VARIANTS)
    for v in variants:
        if v not in VARIANTS:
            print(f"allocation_ablation: unknown variant {v!r} (one of {', '.join(VARIANTS)})")
            return 2
    with Pool(2, maxtasksperchild=1) as pool:  # a fresh process per flight: one variant each
        rows = pool.map(one, [(v, o, m) for v in variants for o, m in CASES], chunksize=1)
    print(f"{'variant':<13} {'saturating':>10} {'sat s (sum)':>11} {'goal':>7}")
    for k, v in enumerate(variants):
        sel = rows[k * len(CASES) : (k + 1) * len(CASES)]
        sat = [r["saturated_after_tr_s"] for r in sel]
        goal = sum(r["goal_reached"] for r in sel)
        print(f"{v:<13} {sum(s > 0 for s in sat):>10} {sum(sat):>11.2f} {goal:>4}/{len(sel)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
