"""Wire-level value mapping of SPEC 2.2: PWM microseconds and 32-bit time stamps."""

from __future__ import annotations

from math import isfinite

PWM_MIN_US = 1000
PWM_MAX_US = 2000
U32 = 1 << 32


def pwm_us_to_norm(pwm_us: float, pwm_max_norm: float) -> tuple[float, bool]:
    """Map ``servoN_raw`` to normalised PWM, ``u = u_max (us - 1000) / 1000``.

    Returns ``(pwm_norm, clamped)``: values outside [1000, 2000] us (or non-finite)
    are clamped into range and flagged so the caller can count them.
    """
    if not isfinite(pwm_us):
        return 0.0, True
    clamped = pwm_us < PWM_MIN_US or pwm_us > PWM_MAX_US
    us = min(max(pwm_us, PWM_MIN_US), PWM_MAX_US)
    return pwm_max_norm * (us - PWM_MIN_US) / (PWM_MAX_US - PWM_MIN_US), clamped


def pwm_norm_to_us(pwm_norm: float, pwm_max_norm: float) -> int:
    """Inverse of :func:`pwm_us_to_norm`, rounded to the nearest microsecond."""
    u = min(max(pwm_norm, 0.0), pwm_max_norm)
    return round(PWM_MIN_US + (PWM_MAX_US - PWM_MIN_US) * u / pwm_max_norm)


def time_usec_u32(t_us: int) -> int:
    """A 64-bit microsecond time as ``SERVO_OUTPUT_RAW.time_usec`` carries it (wraps ~71.6 min)."""
    return t_us % U32


def unwrap_u32(t_u32: int, reference_us: int) -> int:
    """The 64-bit time closest to ``reference_us`` whose low 32 bits are ``t_u32``."""
    base = reference_us - (reference_us % U32)
    candidates = (base - U32 + t_u32, base + t_u32, base + U32 + t_u32)
    return min(candidates, key=lambda c: abs(c - reference_us))
