"""Another simulator: the plant's physics against RotorPy's, same duration and step.

Both fly 20 s of hover at a 5 ms step, in-process, side by side, alternating, medians
over the repetitions: ``sitl.plant.Plant.step`` (the Qball-X4 of SPEC 2.1: rigid body in
Euler angles (36)-(37), first-order motor lag, loss of effectiveness, RK4 at 5 ms, and
the seeded sensor model read every step) and RotorPy's ``Multirotor.step`` (the AscTec
Hummingbird: rigid body in quaternions, first-order rotor speeds, rotor and frame drag,
``scipy.integrate.solve_ivp`` per step; no sensors). RotorPy is not a dependency:
``pip install rotorpy`` first (``measure`` returns None without it).

    OPENBLAS_NUM_THREADS=1 python bench/peer_rotorpy.py [--reps 5]
"""

from __future__ import annotations

import argparse
import statistics
import time
from typing import Any

import numpy as np

from sitl.plant import Plant
from sitl.scenario import PlantScenario

DURATION_S, STEP_S = 20.0, 0.005


def plant_rate(duration_s: float = DURATION_S) -> float:
    """Simulated seconds per wall second of the project's plant, stepped and measured."""
    plant = Plant(PlantScenario(), np.random.default_rng(1))
    hover = plant.params.hover_pwm_norm
    u = (hover, hover, hover, hover)
    steps = round(duration_s / STEP_S)
    t0 = time.perf_counter()
    for _ in range(steps):
        plant.step(u)
        plant.measure()
    return duration_s / (time.perf_counter() - t0)


def rotorpy_rate(duration_s: float = DURATION_S) -> float | None:
    """Simulated seconds per wall second of RotorPy's multirotor (None: not installed)."""
    try:
        from rotorpy.vehicles.hummingbird_params import quad_params
        from rotorpy.vehicles.multirotor import Multirotor
    except ImportError:
        return None
    vehicle = Multirotor(quad_params)
    state = vehicle.initial_state
    hover = np.sqrt(quad_params["mass"] * 9.81 / (4 * quad_params["k_eta"]))
    control = {"cmd_motor_speeds": np.full(4, hover)}
    steps = round(duration_s / STEP_S)
    t0 = time.perf_counter()
    for _ in range(steps):
        state = vehicle.step(state, control, STEP_S)
    return duration_s / (time.perf_counter() - t0)


def measure(reps: int) -> dict[str, Any]:
    ours: list[float] = []
    theirs: list[float] = []
    for _ in range(reps):
        ours.append(plant_rate())
        r = rotorpy_rate()
        if r is None:
            return {"plant_x": statistics.median(ours), "plant_range": [min(ours), max(ours)],
                    "rotorpy_x": None, "ratio": None}  # fmt: skip
        theirs.append(r)
    o, t = statistics.median(ours), statistics.median(theirs)
    return {
        "plant_x": o, "plant_range": [min(ours), max(ours)],
        "rotorpy_x": t, "rotorpy_range": [min(theirs), max(theirs)],
        "ratio": o / t,
    }  # fmt: skip


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--reps", type=int, default=5)
    args = p.parse_args()
    m = measure(args.reps)
    print(f"{DURATION_S:g} s of hover at {STEP_S * 1000:g} ms, {args.reps} reps, medians:")
    print(f"  qball-ftc plant (RK4 + sensors): {m['plant_x']:8.1f} simulated s per wall s")
    if m["rotorpy_x"] is None:
        print("  RotorPy: not installed (pip install rotorpy)")
        return 0
    print(f"  RotorPy Multirotor (solve_ivp):  {m['rotorpy_x']:8.1f} simulated s per wall s")
    print(f"  plant / RotorPy: {m['ratio']:.1f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
