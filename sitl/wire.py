"""Wire-level value mapping of SPEC 2.2: PWM microseconds and 32-bit time stamps."""

from __future__ import annotations

from math import isfinite

PWM_MIN_US = 1000
PWM_MAX_US = 2000
U32_MODULUS = 1 << 32  # time_boot_ms and SERVO_OUTPUT_RAW.time_usec are 32-bit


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


def u32(value: int) -> int:
    """A time stamp as a 32-bit field carries it (``time_boot_ms`` wraps after ~49.7 days)."""
    return value % U32_MODULUS
