"""The decision at t_r (issue 9): how long one takes, with a plan found and without.

Times ``CompanionCore._decide`` (the check with the feedback forecast, and the re-plans it
tries) in in-process flights of the shipped scenarios and a mid-move fault, several seeds.

Run:  OPENBLAS_NUM_THREADS=1 python bench/decision_bench.py [--seeds 5]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _inprocess import ROOT, fly

from companion import core
from sitl.faults import ScheduledFault

FAST_MOVE = """name = "fast"
duration_s = 20.0
[mission]
start_ned_m = [0.0, 0.0, -0.5]
goal_ned_m = [-1.5, 0.0, -0.5]
start_at_s = 5.0
theta_max_deg = 30.0
phi_max_deg = 30.0
rho = 0.9
"""
CASES: dict[str, tuple[str, tuple[ScheduledFault, ...] | None]] = {
    "paper-fig8 (continue)": ("paper-fig8", None),
    "saturating, fault in hover (continue on the hover reference)": ("saturating", None),
    "30 deg, motor 1 -30 % a quarter into the move (re-plan)": (
        "fast",
        (ScheduledFault(1, 0.3, 5.436),),
    ),
    "paper-lab (re-plan with twice the yaw shift)": ("paper-lab", None),
}


def scenario_path(name: str, tmp: Path) -> Path:
    if name != "fast":
        return ROOT / "scenarios" / f"{name}.toml"
    path = tmp / "fast.toml"
    path.write_text(FAST_MOVE)
    return path


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    args = ap.parse_args()
    original = core.CompanionCore._decide
    for name, (scenario, faults) in CASES.items():
        times_ms: list[float] = []

        def timed(self: core.CompanionCore, *a: Any, **k: Any) -> Any:
            t0 = time.perf_counter()
            out = original(self, *a, **k)
            times_ms.append((time.perf_counter() - t0) * 1e3)  # noqa: B023
            return out

        core.CompanionCore._decide = timed  # type: ignore[method-assign]
        with tempfile.TemporaryDirectory() as tmp:
            for seed in range(1, args.seeds + 1):
                fly(scenario_path(scenario, Path(tmp)), "ftc+replan", seed, faults, 9.0)
        core.CompanionCore._decide = original  # type: ignore[method-assign]
        times_ms.sort()
        print(
            f"{name:<62} n={len(times_ms):2d}  median {times_ms[len(times_ms) // 2]:6.1f} ms"
            f"  max {times_ms[-1]:6.1f} ms"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
