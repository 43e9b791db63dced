"""Planning cost: closed form against the numeric solution side by side, and the re-plan.

Run:  OPENBLAS_NUM_THREADS=1 python bench/planning_bench.py
"""

from __future__ import annotations

import statistics
import sys
from math import radians
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _stats import sample_us, summary

from companion.model import ModelParams
from companion.planning.numeric import numeric_min_final_time
from companion.planning.planner import plan_from_state, plan_rest_to_rest
from companion.planning.quadrotor import Limits, closed_form_candidates

P = ModelParams()
LIMITS = Limits(radians(15), radians(15), 1.0, (1.0, 0.7, 1.0, 1.0))
GOAL = np.array([-1.5, 0.0, 0.5])


def samples() -> dict[str, list[float]]:
    """Per-call times [us]: t_f by the closed form and numerically, and the two planners
    with their certificates (rest to rest; from moving starts, none repeated)."""
    delta = GOAL - np.array([0.0, 0.0, 0.5])
    out = {
        "closed": sample_us(
            lambda: max(c.t_f_s for c in closed_form_candidates(P, delta, LIMITS)), 20000
        ),
        "numeric": sample_us(
            lambda: numeric_min_final_time(P, np.zeros(3), delta, LIMITS), 30, warmup=2
        ),
        "rest_to_rest": sample_us(
            lambda: plan_rest_to_rest(P, np.array([0.0, 0.0, 0.5]), GOAL, LIMITS), 3000
        ),
    }
    rng = np.random.default_rng(1)
    samples, warmup = 4000, 100
    starts = []  # every one new: the planner's memo (planning/memo.py) never helps here
    for _ in range(samples + warmup):
        d = np.zeros((5, 3))
        d[0] = [-0.5 + 0.2 * rng.standard_normal(), 0.0, 0.5]
        d[1, 0] = -0.6 + 0.1 * rng.standard_normal()
        d[2, 0] = 0.3 * rng.standard_normal()
        d[3, 0] = 0.5 * rng.standard_normal()
        d[4, 0] = rng.standard_normal()
        starts.append(d)
    it = iter(starts)
    out["from_state"] = sample_us(
        lambda: plan_from_state(P, 0.0, next(it), GOAL, LIMITS), samples, warmup=warmup
    )
    return out


def main() -> None:
    s = samples()
    print("t_f, closed form (A.9)+(51), 18 candidates:", summary(s["closed"]))
    print("t_f, numeric (dense grid + brentq):          ", summary(s["numeric"]))
    ratio = statistics.median(s["numeric"]) / statistics.median(s["closed"])
    print(f"  ratio of medians: {ratio:,.0f}x")
    print("plan_rest_to_rest incl. certificate:         ", summary(s["rest_to_rest"]))
    print("plan_from_state (moving start) incl. cert.:  ", summary(s["from_state"]))


if __name__ == "__main__":
    main()
