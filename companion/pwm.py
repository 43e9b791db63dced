"""The companion's side of SPEC 2.2's PWM mapping: microseconds on the wire, 1 us resolution."""

from __future__ import annotations

import numpy as np

PWM_MIN_US = 1000
PWM_SPAN_US = 1000


def pwm_norm_to_us(pwm_norm: np.ndarray, pwm_max: float) -> list[int]:
    """``us = 1000 + 1000 u / u_max``, clamped to [1000, 2000] and rounded."""
    return [
        round(PWM_MIN_US + PWM_SPAN_US * min(max(u, 0.0), pwm_max) / pwm_max)
        for u in np.asarray(pwm_norm, float).tolist()
    ]


def us_to_norm(pwm_us: list[int], pwm_max: float) -> np.ndarray:
    """The normalised PWM of ``pwm_us`` as the plant applies it (plain floats, the same
    operations in the same order as numpy's element by element). Of microseconds that
    :func:`pwm_norm_to_us` made, it maps back to them (a test holds it)."""
    return np.array([pwm_max * (us - PWM_MIN_US) / PWM_SPAN_US for us in pwm_us])
