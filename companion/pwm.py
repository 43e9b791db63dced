"""The companion's side of SPEC 2.2's PWM mapping: microseconds on the wire, 1 us resolution."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

PWM_MIN_US = 1000
PWM_SPAN_US = 1000


def pwm_norm_to_us(pwm_norm: np.ndarray, pwm_max: float) -> list[int]:
    """``us = 1000 + 1000 u / u_max``, clamped to [1000, 2000] and rounded."""
    return _to_us(np.asarray(pwm_norm, float).tolist(), pwm_max)


def us_to_norm(pwm_us: list[int], pwm_max: float) -> np.ndarray:
    """The normalised PWM of ``pwm_us`` as the plant applies it (plain floats, the same
    operations in the same order as numpy's element by element). Of microseconds that
    :func:`pwm_norm_to_us` made, it maps back to them (a test holds it)."""
    return np.array(_to_norm(pwm_us, pwm_max))


class Sent(NamedTuple):
    """A command as it goes out (:func:`sent`)."""

    pwm_norm: np.ndarray  # clipped to [0, pwm_max], on the 1 us grid as the plant applies it
    pwm_us: list[int]  # on the wire
    clipped: np.ndarray  # which motors the clip changed
    any_clipped: bool


def sent(pwm_cmd: np.ndarray, pwm_max: float) -> Sent:
    """``pwm_cmd`` clipped to [0, pwm_max], in microseconds (:func:`pwm_norm_to_us`) and
    back as the plant applies them (:func:`us_to_norm`), in one pass of plain floats: for
    four values numpy's per-call cost is the whole (clipping is exact)."""
    cmd = np.asarray(pwm_cmd, float).tolist()
    clip = [min(max(u, 0.0), pwm_max) for u in cmd]
    flags = [c != u for c, u in zip(clip, cmd, strict=True)]
    us = _to_us(clip, pwm_max)
    return Sent(np.array(_to_norm(us, pwm_max)), us, np.array(flags), any(flags))


def _to_us(pwm_norm: list[float], pwm_max: float) -> list[int]:
    return [round(PWM_MIN_US + PWM_SPAN_US * min(max(u, 0.0), pwm_max) / pwm_max) for u in pwm_norm]


def _to_norm(pwm_us: list[int], pwm_max: float) -> list[float]:
    return [pwm_max * (us - PWM_MIN_US) / PWM_SPAN_US for us in pwm_us]
