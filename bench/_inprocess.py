"""Plant and companion cores in one process, for measurements that need many flights.

The integration tests fly the two real processes over UDP; this shortcut skips the wire
(the companion still sees the plant's quantised PWM and noisy measurements).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path

import numpy as np

from companion import scenario as cs
from companion.core import CompanionCore, StepOutput
from companion.state import state_vector
from sitl import scenario as ss
from sitl.faults import ScheduledFault
from sitl.plant import Plant
from sitl.sensors import Measurement

ROOT = Path(__file__).resolve().parents[1]


def measured_state(meas: Measurement) -> np.ndarray:
    """The plant's measurement as the companion's state vector (no wire in between)."""
    return state_vector(meas.pos_xyz_m, meas.vel_xyz_mps, meas.euler_rad, meas.rates_radps)


def fly(
    scenario: Path,
    mode: str,
    seed: int,
    faults: tuple[ScheduledFault, ...] | None = None,
    duration_s: float | None = None,
    on_step: Callable[[StepOutput, np.ndarray, float], None] | None = None,
    **companion_overrides: object,
) -> CompanionCore:
    """Fly ``scenario`` in ``mode``; ``faults`` replaces the scenario's (``()``: none)."""
    plant_sc = dataclasses.replace(ss.load(scenario), seed=seed)
    if faults is not None:
        plant_sc = dataclasses.replace(plant_sc, faults=faults)
    sc = dataclasses.replace(
        cs.load(scenario), mode=cs.Mode(mode), seed=seed, **companion_overrides
    )
    plant = Plant(plant_sc, np.random.default_rng(seed))
    core = CompanionCore(sc)
    end = sc.duration_s if duration_s is None else duration_s
    while plant.t_s < end:
        x = measured_state(plant.measure())
        t = plant.t_s
        out = core.step(t, x)
        if on_step is not None:
            on_step(out, x, t)
        plant.step(
            (
                float(out.pwm_norm[0]),
                float(out.pwm_norm[1]),
                float(out.pwm_norm[2]),
                float(out.pwm_norm[3]),
            )
        )
    return core
