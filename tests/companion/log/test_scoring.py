"""The score (companion/log/scoring.py): its distances numpy's norm, its per-motor sums."""

import struct
from types import SimpleNamespace
from typing import cast

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from companion.core import StepOutput
from companion.log.scoring import Metrics, _norm


@settings(max_examples=2000)
@given(arrays(np.float64, 3, elements=st.floats(-1e150, 1e150, allow_nan=False)))
def test_the_distance_is_numpys_norm_bit_for_bit(v: np.ndarray) -> None:
    assert struct.pack("<d", _norm(v)) == struct.pack("<d", float(np.linalg.norm(v)))


def test_the_per_motor_times_and_peaks_are_numpys_element_by_element() -> None:
    """Per motor, the peak PWM and the time at the limit (clipped, or commanded at it; all
    of it, and from t_r on: the first period with a Γ̂ in force), bit for bit."""
    rng = np.random.default_rng(4)
    dt, top = 0.005, 0.05
    m = Metrics(start_at_s=1.0, dt_s=dt, pwm_max_norm=top)
    peak, sat, after = np.zeros(4), np.zeros(4), np.zeros(4)
    t_r = None
    for k in range(3000):
        pwm = np.where(rng.random(4) < 0.2, top, rng.random(4) * top)
        clipped = rng.random(4) < 0.1
        gamma = (1.0, 0.7, 1.0, 1.0) if k >= 1700 else None
        out = SimpleNamespace(
            t_s=k * dt, pwm_norm=pwm, saturated=clipped, gamma_hat=gamma, events=(),
            yaw_shift=0.0, thrust_shift=0.0, reference=np.zeros((5, 3)),
        )  # fmt: skip
        m.add(cast(StepOutput, out), np.zeros(12), np.zeros(3))
        peak = np.maximum(peak, pwm)
        at_limit = clipped | (pwm >= top)
        sat += dt * at_limit
        t_r = t_r if t_r is not None or gamma is None else k * dt
        if t_r is not None:
            after += dt * at_limit
    bits = [struct.pack("<4d", *v) for v in (peak, sat, after)]
    assert bits == [
        struct.pack("<4d", *v) for v in (m.peak_pwm, m.saturated_s, m.saturated_after_tr_s)
    ]
    assert m.t_r_s == t_r and sat.max() > 0.0 and after.max() > 0.0
