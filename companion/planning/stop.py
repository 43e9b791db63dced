"""A stop planned inside the post-fault PWM bounds (SPEC 3.5, beyond the paper).

From the measured flat state (position, velocity, acceleration, jerk and snap) to rest,
by one degree-9 polynomial per axis. For a duration T the rest point is free; it is
the one that minimises the snap energy ``int_0^1 (q''''(tau))^2 dtau`` (closed form:
the polynomial is affine in the rest point), so the stop uses as little of the motors'
torque authority as it can. T is the shortest duration whose exact extrema of expected
PWM and angles pass the bounds: the smallest t with ``violation(t) <= 0``, found by the
planner's one search. The PWM bounds always hold (after the grace of ``limits``); the
angle bound is widened to the start's angle, and given up (the certificate says what the
stop reaches) only if the start's pitch or roll rate makes even that impossible. The
paper's fixed-omega stop is :mod:`companion.stopping`.
"""

from __future__ import annotations

from dataclasses import replace
from math import factorial, radians

import numpy as np

from companion.errors import InfeasibleError
from companion.model import ModelParams
from companion.planning.certificate import certify
from companion.planning.planner import REPLAN_XTOL_S, Plan, violation, widen_angles
from companion.planning.profile import N_BC, boundary_coeffs
from companion.planning.quadrotor import Limits, check_hover_feasible
from companion.planning.search import smallest_feasible
from companion.planning.trajectory import Trajectory

STOP_T_MAX_S = 60.0
ANGLE_FREE = radians(89.0)  # no angle bound: the PWM bounds alone


def _snap_gram(n: int) -> np.ndarray:
    """Gram matrix of the monomials' fourth derivatives on [0, 1]:
    ``G[i, j] = int_0^1 d4(tau^i) d4(tau^j) dtau`` for the powers below ``n``."""
    G = np.zeros((n, n))
    for i in range(4, n):
        for j in range(4, n):
            fi = factorial(i) / factorial(i - 4)
            fj = factorial(j) / factorial(j - 4)
            G[i, j] = fi * fj / (i + j - 7)
    return G


_GRAM = _snap_gram(2 * N_BC)


def _snap_inner(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Inner product of fourth derivatives, ``int_0^1 d4a(tau) d4b(tau) dtau``, per column
    of two (10, k) coefficient arrays (``d4`` the fourth derivative in tau)."""
    return np.einsum("ik,ij,jk->k", a, _GRAM, b)


def stop_coeffs(initial: np.ndarray, duration_s: float) -> np.ndarray:
    """Coefficients (10, 3) in tau of the least-snap stop from ``initial`` (5, 3) over T."""
    free = boundary_coeffs(initial, np.zeros((N_BC, 3)), duration_s)  # rest at the origin
    unit = np.zeros((N_BC, 3))
    unit[0] = 1.0
    shape = boundary_coeffs(np.zeros((N_BC, 3)), unit, duration_s)  # (A.1) on each axis
    rest = -_snap_inner(free, shape) / _snap_inner(shape, shape)
    return free + shape * rest


def plan_stop(p: ModelParams, t_now_s: float, derivs: np.ndarray, limits: Limits) -> Plan:
    """The shortest least-snap stop from ``derivs`` (5, 3, paper frame) under ``limits``.

    A start pitched or rolled beyond the angle bound (a vehicle that fell behind its
    reference) widens that bound to the start's angle (:func:`widen_angles`). If the
    angle is still rising so fast that no stop can keep to that either, the PWM bounds
    alone decide: the shortest stop that respects them is also the one that lets the
    angle overshoot least (a slower stop lets the start's pitch rate run on longer).
    The certificate states the angle bounds the stop keeps.
    """
    check_hover_feasible(p, limits)
    initial = np.asarray(derivs, float)
    lim = widen_angles(p, limits, initial)
    speed = float(np.max(np.abs(initial[1])))
    guess = max(0.5, 2.0 * speed / (p.gravity_mps2 * lim.rho * lim.theta_max_rad))
    try:
        t_f = _shortest(p, lim, initial, guess)
    except InfeasibleError:
        t_f = _shortest(
            p, replace(lim, theta_max_rad=ANGLE_FREE, phi_max_rad=ANGLE_FREE), initial, guess
        )
        traj = Trajectory(t_now_s, t_f, stop_coeffs(initial, t_f))
        peak = certify(p, lim, traj, "least-snap stop")
        lim = replace(
            lim,
            theta_max_rad=max(lim.theta_max_rad, radians(peak.peak_pitch_deg) / lim.rho),
            phi_max_rad=max(lim.phi_max_rad, radians(peak.peak_roll_deg) / lim.rho),
        )
    traj = Trajectory(t_now_s, t_f, stop_coeffs(initial, t_f))
    return Plan(traj, certify(p, lim, traj, "least-snap stop"))


def _shortest(p: ModelParams, lim: Limits, initial: np.ndarray, guess_s: float) -> float:
    return smallest_feasible(
        lambda t, sign_only=False: violation(p, lim, stop_coeffs(initial, t), t, sign_only),
        guess_s,
        STOP_T_MAX_S,
        REPLAN_XTOL_S,
    )
