"""The crash rule (SPEC 4): each condition fires after its hold time, and only then."""

from __future__ import annotations

import math

import numpy as np
import pytest

from companion.safety import CrashDetector, CrashRule
from companion.state import IPH, ITH, IZ, N_STATES

DT = 0.005


def state(height_m: float = 0.5, pitch_deg: float = 0.0, roll_deg: float = 0.0) -> np.ndarray:
    x = np.zeros(N_STATES)
    x[IZ], x[ITH], x[IPH] = height_m, math.radians(pitch_deg), math.radians(roll_deg)
    return x


def run(x: np.ndarray, ref: np.ndarray, duration_s: float) -> tuple[CrashDetector, float | None]:
    d = CrashDetector(CrashRule())
    fired = None
    for k in range(round(duration_s / DT) + 1):
        if d.update(k * DT, x, ref) is not None and fired is None:
            fired = k * DT
    return d, fired


@pytest.mark.parametrize(
    ("x", "hold_s", "words"),
    [
        (state(pitch_deg=61.0), 0.2, "tilt 61 deg beyond 60"),
        (state(roll_deg=-75.0), 0.2, "tilt 75 deg"),
        (state(height_m=0.01), 0.5, "on the ground (1 cm) with the reference 0.50 m up"),
        (state(height_m=1.6), 1.0, "1.10 m from the reference"),
    ],
)
def test_each_condition_fires_after_its_hold(x: np.ndarray, hold_s: float, words: str) -> None:
    d, fired = run(x, state(), 3.0)
    assert fired == pytest.approx(hold_s)
    assert d.reason is not None and words in d.reason


@pytest.mark.parametrize(
    "x",
    [state(pitch_deg=59.0), state(height_m=0.03), state(height_m=1.45), state(pitch_deg=-35.0)],
)
def test_inside_the_limits_nothing_fires(x: np.ndarray) -> None:
    d, fired = run(x, state(), 5.0)
    assert fired is None and d.reason is None


def test_on_the_ground_with_a_reference_on_the_ground_is_not_a_crash() -> None:
    _, fired = run(state(height_m=0.0), state(height_m=0.0), 5.0)
    assert fired is None


def test_a_condition_must_hold_without_a_break() -> None:
    d = CrashDetector(CrashRule())
    tilted, level, ref = state(pitch_deg=80.0), state(), state()
    for k in range(200):  # 0.15 s tilted, 0.05 s level, over and over: never 0.2 s
        assert d.update(k * DT, tilted if k % 40 < 30 else level, ref) is None
    assert d.reason is None
