"""Yaw-last allocation after a fault (SPEC 3.5, beyond the paper).

(33)-(34) send ``u_i = u_nom,i / γ̂_i`` and saturate. A quadrotor has one direction in
which it can move its four commands without changing thrust, pitch or roll torque:
the yaw direction of (37), ``(1, 1, -1, -1)`` in effective PWM (``γ̂_i u_i``). When a
command would leave ``[0, ceiling]``, the allocation shifts the nominal PWM along that
direction by the least amount that brings all four inside, so the vehicle keeps its
thrust and attitude and gives up yaw torque instead: the yaw drifts while the damaged
motor has no room, and the LQR's yaw correction comes back with whatever room there is
left. If no shift fits (the thrust or a torque alone asks too much) or the yaw limit
allows too little (:func:`shift_window`), the shift that leaves the smallest excess is
taken and then thrust is given up: the four are lowered together, along the collective
direction ``(1, 1, 1, 1)`` that changes thrust alone, by what is left above the ceiling.
The vehicle keeps its attitude torques and sinks a little, where clipping the damaged
motor would give up thrust and pitch or roll torque at once (in the 40 % losses of the
re-planning sweep that clipping was 5.1 s at the limit after t_r + 0.2 s in all, now
none at the upper limit; docs/REPLANNING.md). The thrust stage brings the commands to
the same ceiling as the shift, 3 % of the range below the limit, so a command the yaw
limit left between the ceiling and the limit (sent as it was before) now costs that much
thrust; and it has no floor: a vehicle tilted far beyond what the motors can hold gives
up as much thrust as it must, and falls. Yaw first, thrust next, the attitude never: the priority
multirotor mixers commonly desaturate in.

Pure: the core calls :func:`allocate` every period from t_r on in ``ftc+replan`` with
``allocation = "yaw-last"``; the planner's yaw-free bounds (``Limits.yaw_free``) are
the same condition on a whole reference.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

YAW_DIRECTION = np.array([1.0, 1.0, -1.0, -1.0])  # (37): u_psi = K K_psi (u1 + u2 - u3 - u4)


@dataclass(frozen=True)
class Allocation:
    """The nominal PWM after the shifts (effective, before ``/ γ̂``) and the shifts taken."""

    pwm_nom: np.ndarray
    yaw_shift: float  # along YAW_DIRECTION, effective PWM; 0 when the commands fit as they are
    thrust_shift: float = 0.0  # taken off each motor (effective PWM, >= 0): thrust given up


HEADROOM_SHARE = 0.03  # of the range, kept below the limit while yaw has room
# Less than this above a bound is rounding, not thrust to give up: a shift that brings a
# motor exactly to its bound may leave it 1e-18 over when its command is over twice it.
ROUNDING_PWM = 1e-12


def ceiling(pwm_max: float) -> float:
    """The highest command the allocation lets a motor have: :data:`HEADROOM_SHARE` of the
    range stays below the limit, so no motor is driven against its stop while yaw has
    room. (The plans' ``pwm_reserve`` is a separate, larger share: what the feed-forward
    leaves to the feedback.)"""
    return pwm_max * (1.0 - HEADROOM_SHARE)


def allocate(
    pwm_nom: np.ndarray,
    gamma_hat: np.ndarray,
    top: float,
    shift_lo: float = -np.inf,
    shift_hi: float = np.inf,
) -> Allocation:
    """Shift ``pwm_nom`` (effective PWM per motor) along the yaw direction so that every
    command ``pwm_nom_i / γ̂_i`` is in ``[0, top]``, by the least shift that does it, and
    within ``[shift_lo, shift_hi]`` (:func:`shift_window`); then lower all four by what
    still exceeds ``γ̂_i top`` (a command left below 0 is clipped there, as before)."""
    u = np.asarray(pwm_nom, float)
    u1, u2, u3, u4 = u.tolist()
    g1, g2, g3, g4 = np.asarray(gamma_hat, float).tolist()
    # u_i + c n_i in [0, γ̂_i top] with n = (1, 1, -1, -1): each motor bounds the shift c
    # from below and above (plain floats: 4 values, numpy's per-call cost is the whole).
    c_lo = max(-u1, -u2, u3 - g3 * top, u4 - g4 * top)
    c_hi = min(g1 * top - u1, g2 * top - u2, u3, u4)
    if c_lo <= 0.0 <= c_hi:
        return Allocation(u, 0.0)
    c = min(max(0.0, c_lo), c_hi) if c_lo <= c_hi else 0.5 * (c_lo + c_hi)
    c = min(max(c, shift_lo), shift_hi)
    v1, v2, v3, v4 = u1 + c, u2 + c, u3 - c, u4 - c
    over = max(v1 - g1 * top, v2 - g2 * top, v3 - g3 * top, v4 - g4 * top)
    if over <= ROUNDING_PWM:
        return Allocation(np.array([v1, v2, v3, v4]), c)
    return Allocation(np.array([v1 - over, v2 - over, v3 - over, v4 - over]), c, over)


def shift_window(
    psi_rad: float,
    psi_rate_radps: float,
    limit_rad: float,
    pwm_nom: np.ndarray,
    allowance: float = 0.0,
) -> tuple[float, float]:
    """The shifts the allocation may take for the command ``pwm_nom`` (effective PWM).

    Within ``limit_rad`` (and turning slower than one ``limit_rad`` per second) any. Beyond
    it, a shift may give up the yaw torque the command asks for back towards zero yaw, down
    to none, and add at most ``allowance`` of torque turning the vehicle further out (the
    shift the plan in force counts on, its ``yaw_shift_max``: without it a plan flown past
    the yaw limit could not be delivered, and the damaged motor saturated); turning faster
    than the limit, add none. A command that itself turns the vehicle further out keeps
    its torque (shift 0), plus at most the allowance. A negative shift gives up positive
    yaw torque (it turns the vehicle towards negative yaw), so past the negative limit the
    lowest shift is ``min(0, cancel) - allowance``, where ``cancel`` leaves the command no
    yaw torque, and past the positive limit the highest ``max(0, cancel) + allowance``.
    What the window leaves above the ceiling, :func:`allocate` takes off the thrust.
    """
    cancel = -float(YAW_DIRECTION @ np.asarray(pwm_nom, float)) / 4.0  # no yaw torque left
    spin_low, spin_high = psi_rate_radps <= -limit_rad, psi_rate_radps >= limit_rad
    low, high = -np.inf, np.inf
    if psi_rad <= -limit_rad or spin_low:
        low = min(0.0, cancel) - (0.0 if spin_low else allowance)
    if psi_rad >= limit_rad or spin_high:
        high = max(0.0, cancel) + (0.0 if spin_high else allowance)
    return low, high
