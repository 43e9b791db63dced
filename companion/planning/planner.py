"""Minimum-time plans for the quadrotor: rest to rest (49)-(51), and from a moving state.

Rest to rest at constant height uses the closed forms (A.9) and (51): the largest
candidate is t_f. Moves that change height (z enters every motor's share of thrust,
so the PWM extrema move with t_f) and moves from a moving state use the exact
extrema of the expected PWM and angle polynomials and a search on t_f.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from math import factorial

import numpy as np

from companion.errors import InfeasibleError, UnflyableStartError
from companion.model import ModelParams
from companion.planning.certificate import Certificate, certify
from companion.planning.extrema import Extrema, enclosure, extrema
from companion.planning.profile import N_BC, boundary_coeffs
from companion.planning.quadrotor import (
    Limits,
    check_hover_feasible,
    closed_form_candidates,
    expected_signals,
    pair_bounds,
    signal_rows,
    stacked_rows,
)
from companion.planning.search import smallest_feasible
from companion.planning.trajectory import Trajectory, rest_to_rest_trajectory

ZERO_MOVE_M = 1e-9
REPLAN_XTOL_S = 1e-4  # 0.1 ms of t_f: far below the 5 ms control period
REPLAN_T_MAX_S = 120.0
ANGLE_WIDEN = 1.0 + 1e-6  # a widened bound sits just above the start's angle
PRUNE_MIN_COEFFS = 16  # rows of lower degree: all their roots cost less than the pruning


@dataclass(frozen=True)
class Plan:
    trajectory: Trajectory
    certificate: Certificate

    def starting_at(self, t0_s: float) -> Plan:
        """The same plan flown from ``t0_s`` (a plan's numbers, its certificate's times
        included, are counted from its start: only the trajectory's ``t0_s`` moves)."""
        return Plan(replace(self.trajectory, t0_s=t0_s), self.certificate)


class _Bounds:
    """Every bound as ``sign * row <= bound``, normalised: 8 PWM sides, then +-theta, +-phi
    (with ``yaw_free``, the PWM sides widened by the shift and the yaw pairs' 12 sides)."""

    def __init__(self, p: ModelParams, limits: Limits) -> None:
        th, ph = limits.rho * limits.theta_max_rad, limits.rho * limits.phi_max_rad
        hi, lo = limits.pwm_hi(p), limits.pwm_lo(p)
        pwm = np.arange(4)
        if limits.yaw_free:  # each motor within the shift of its range, and the yaw pairs
            pair_hi, pair_lo = pair_bounds(hi, lo)
            c = limits.yaw_shift_max
            hi, lo = np.r_[hi + c, pair_hi], np.r_[lo - c, pair_lo]
            pwm = np.r_[pwm, 6 + np.arange(len(pair_hi))]
        n_pwm = pwm.size
        self.ROW = np.concatenate([pwm, pwm, [4, 4, 5, 5]])
        self.SIGN = np.array([1.0] * n_pwm + [-1.0] * n_pwm + [1.0, -1.0, 1.0, -1.0])
        self.bound = np.concatenate([hi, -lo, [th, th, ph, ph]])
        self.scale = np.array(
            [p.pwm_max_norm] * (2 * n_pwm) + [limits.theta_max_rad] * 2 + [limits.phi_max_rad] * 2
        )

    def worst(self, e: Extrema) -> tuple[float, int, float]:
        """(largest normalised excess, which bound, tau where it occurs) from row extrema."""
        peak = np.where(self.SIGN > 0, e.max_value[self.ROW], -e.min_value[self.ROW])
        tau = np.where(self.SIGN > 0, e.max_tau[self.ROW], e.min_tau[self.ROW])
        excess = (peak - self.bound) / self.scale
        j = int(np.argmax(excess))
        return float(excess[j]), j, float(tau[j])

    def worst_of(
        self, rows: np.ndarray, sign_only: bool = False
    ) -> tuple[float, int, float, Extrema | None]:
        """``worst(extrema(rows))``, bit for bit, with the exact extrema (an eigenvalue
        problem per row, nearly all of a search's time) only for the rows that can hold
        the worst excess. The rows whose bounds reach, by their samples, the largest
        sampled excess are solved first; every other bound's excess is at most its
        enclosure's (:func:`~companion.planning.extrema.enclosure`, which also bounds what
        :func:`extrema` would compute for it), so if that is below the worst excess just
        computed, its row cannot change the answer and is left out; if not, every row is
        solved. Each row's extrema do not depend on the others', so the answer is the
        same numbers and the same first largest excess. The fourth item is every row's
        extrema when they were all computed, else None. On the paper-lab decision 66 of
        136 evaluations solve one row of 12.

        With ``sign_only`` (a search that only asks whether a duration is feasible), the
        row whose samples exceed their bound most is solved first, alone; if its exact
        extrema exceed a bound, so does the full computation (the same numbers for that
        row), and the value returned is that excess, a positive lower bound of the worst,
        with no bound or tau (-1, nan). On the paper-lab decision 108 of its 123
        infeasible durations are decided so, each by one row's roots."""
        if rows.shape[1] < PRUNE_MIN_COEFFS:  # low degree: the roots cost little
            ext = extrema(rows)
            return (*self.worst(ext), ext)
        e = enclosure(rows)
        up = self.SIGN > 0
        can = (np.where(up, e.upper[self.ROW], -e.lower[self.ROW]) - self.bound) / self.scale
        guess = np.where(up, e.sampled_hi[self.ROW], -e.sampled_lo[self.ROW])
        guess = (guess - self.bound) / self.scale
        if sign_only and (surely := self._surely_exceeded(rows, guess)) > 0.0:
            return surely, -1, float("nan"), None
        keep = np.zeros(rows.shape[0], bool)
        keep[self.ROW[can >= np.max(guess)]] = True
        if keep.all() or not (np.isfinite(can).all() and np.isfinite(guess).all()):
            ext = extrema(rows)
            return (*self.worst(ext), ext)
        kept = np.flatnonzero(keep)
        lo, hi = np.full(rows.shape[0], np.inf), np.full(rows.shape[0], -np.inf)
        lo_tau, hi_tau = np.zeros(rows.shape[0]), np.zeros(rows.shape[0])
        lo[kept], lo_tau[kept], hi[kept], hi_tau[kept] = extrema(rows[kept])
        value, j, tau = self.worst(Extrema(lo, lo_tau, hi, hi_tau))
        if np.any(can[~keep[self.ROW]] >= value):  # a row left out might hold it: solve all
            ext = extrema(rows)
            return (*self.worst(ext), ext)
        return value, j, tau, None

    def _surely_exceeded(self, rows: np.ndarray, sampled: np.ndarray) -> float:
        """The exact excess of the bounds of the row whose ``sampled`` excess (per bound)
        is largest, if that is positive; else 0 (a sample is no bound: the roots may miss
        an extremum the samples see, and only the exact extrema count)."""
        j = int(np.argmax(sampled))
        if not sampled[j] > 0.0:
            return 0.0
        row = int(self.ROW[j])
        ext = extrema(rows[row : row + 1])
        sides = np.flatnonzero(row == self.ROW)
        peak = np.where(self.SIGN[sides] > 0, ext.max_value[0], -ext.min_value[0])
        return max(float(np.max((peak - self.bound[sides]) / self.scale[sides])), 0.0)

    def excess_at(self, rows: np.ndarray, j: int, tau: float) -> float:
        value = float(np.polynomial.polynomial.polyval(tau, rows[self.ROW[j]]))
        return float((self.SIGN[j] * value - self.bound[j]) / self.scale[j])


def violation(
    p: ModelParams, limits: Limits, coeffs: np.ndarray, duration_s: float, sign_only: bool = False
) -> float:
    """Worst excess over every bound of the move (<= 0: feasible), from exact extrema; with
    ``sign_only`` a positive one may be a lower bound of it (:meth:`_Bounds.worst_of`)."""
    rows = signal_rows(p, coeffs, duration_s, limits)
    return _Bounds(p, limits).worst_of(rows, sign_only)[0]


def plan_rest_to_rest(
    p: ModelParams, start_xyz: np.ndarray, goal_xyz: np.ndarray, limits: Limits, t0_s: float = 0.0
) -> Plan:
    """The minimum-time rest-to-rest move (48) under the PWM and angle bounds."""
    start, goal = np.asarray(start_xyz, float), np.asarray(goal_xyz, float)
    delta = goal - start
    check_hover_feasible(p, limits)
    if np.max(np.abs(delta)) < ZERO_MOVE_M:
        traj = rest_to_rest_trajectory(start, goal, t0_s, 0.0)
        return Plan(traj, certify(p, limits, traj, "closed-form", "none (no move)"))
    candidates = closed_form_candidates(p, delta, limits)
    best = max(candidates, key=lambda c: c.t_f_s)
    if abs(delta[2]) < ZERO_MOVE_M and not limits.tilt:
        traj = rest_to_rest_trajectory(start, goal, t0_s, best.t_f_s)
        return Plan(traj, certify(p, limits, traj, "closed-form", best.constraint))
    shape = rest_to_rest_trajectory(start, goal, 0.0, 1.0).coeffs
    t_f = smallest_feasible(
        lambda t, sign_only=False: violation(p, limits, shape, t, sign_only),
        max(best.t_f_s, 0.1),
    )
    traj = rest_to_rest_trajectory(start, goal, t0_s, t_f)
    return Plan(traj, certify(p, limits, traj, "exact-extrema"))


def plan_from_state(
    p: ModelParams,
    t_now_s: float,
    derivs: np.ndarray,
    goal_xyz: np.ndarray,
    limits: Limits,
    widen: bool = False,
) -> Plan:
    """Degree-9 move from the current position, velocity, acceleration, jerk and snap
    (``derivs``, shape (5, 3), paper frame) to rest at ``goal_xyz``, in minimum time.

    The start of the move is fixed whatever its duration (its angles follow from the
    acceleration, its PWM from acceleration and snap), so a start that already breaks a
    bound is refused with the reason rather than planned; with ``widen`` a start tilted
    beyond the angle bound widens it to the start's angle instead (:func:`widen_angles`).
    """
    check_hover_feasible(p, limits)
    initial = np.asarray(derivs, float)
    final = np.zeros((N_BC, 3))
    final[0] = goal_xyz
    if widen:
        limits = widen_angles(p, limits, initial)
    bounds = _Bounds(p, limits)
    _check_start(p, limits, initial, bounds)

    def coeffs(t: float) -> np.ndarray:
        return boundary_coeffs(initial, final, t)

    last: dict[float, tuple[np.ndarray, Extrema | None, int, float]] = {}  # by t

    def g(t: float, sign_only: bool = False) -> float:
        rows = signal_rows(p, coeffs(t), t, limits)
        value, j, tau, ext = bounds.worst_of(rows, sign_only)
        if j >= 0:  # computed in full (the search asks the slope only there)
            last[t] = (rows, ext, j, tau)
        return value

    def slope(t: float) -> float:
        # Envelope theorem: the worst extremum moves with t, but to first order its value
        # changes only through t, so a forward difference at fixed tau is enough.
        rows, _, j, tau = last[t]
        h = 1e-7 * t
        ahead = bounds.excess_at(signal_rows(p, coeffs(t + h), t + h, limits), j, tau)
        return (ahead - bounds.excess_at(rows, j, tau)) / h

    delta = final[0] - initial[0]
    guess = max((c.t_f_s for c in closed_form_candidates(p, delta, limits)), default=0.0)
    t_f = smallest_feasible(g, max(guess, 0.05), REPLAN_T_MAX_S, REPLAN_XTOL_S, slope)
    traj = Trajectory(t_now_s, t_f, coeffs(t_f))
    rows, ext, _, _ = last[t_f]
    ext = extrema(rows) if ext is None else ext  # the certificate states every bound's margin
    return Plan(traj, certify(p, limits, traj, "moving-state", ext=ext))


def widen_angles(p: ModelParams, limits: Limits, initial: np.ndarray) -> Limits:
    """``limits`` with each angle bound raised to the start's angle where it exceeds it.

    A vehicle that fell behind its reference may already be tilted past the bound at t_r;
    no reference from that state can respect the bound at its first instant, but one can
    promise not to tilt further than the vehicle already is (after the plan's grace, if it
    has one, like every bound).
    """
    g, rho = p.gravity_mps2, limits.rho
    theta0, phi0 = abs(initial[2, 0]) / g, abs(initial[2, 1]) / g  # (43): theta = x''/g
    return replace(
        limits,
        theta_max_rad=max(limits.theta_max_rad, theta0 / rho * ANGLE_WIDEN),
        phi_max_rad=max(limits.phi_max_rad, phi0 / rho * ANGLE_WIDEN),
    )


def _check_start(p: ModelParams, limits: Limits, initial: np.ndarray, bounds: _Bounds) -> None:
    """Refuse a start state whose expected PWM or angles already exceed the bounds that
    hold from the first instant (those without a grace; ``bounds`` are ``limits``')."""
    trivial = np.zeros((N_BC + 5, 3))
    for k in range(N_BC):  # a polynomial in t whose derivatives at 0 are the start's
        trivial[k] = initial[k] / float(factorial(k))
    sig = expected_signals(p, trivial, 1.0, limits.tilt)
    pwm0, th0, ph0 = sig.pwm[:, 0], abs(sig.theta[0]), abs(sig.phi[0])
    if limits.pwm_grace_s <= 0.0:
        start = stacked_rows(sig, limits.yaw_free)[:, 0]  # every bound's row at the start
        excess = bounds.SIGN * start[bounds.ROW] - bounds.bound
        hi, lo = limits.pwm_hi(p), limits.pwm_lo(p)
        outside = [i for i in range(4) if pwm0[i] > hi[i] or pwm0[i] < lo[i]]
        if np.any(excess[:-4] > 0.0) and outside:
            i = outside[0]
            raise UnflyableStartError(
                f"the current state already needs PWM {pwm0[i]:.5f} on motor {i + 1}, outside its "
                f"bounds [{lo[i]:.5f}, {hi[i]:.5f}]"
                + (" with any yaw shift the plans may count on" if limits.yaw_free else "")
                + ": no plan from it can respect them"
            )
    if limits.grace_s <= 0.0 and (
        th0 > limits.rho * limits.theta_max_rad or ph0 > limits.rho * limits.phi_max_rad
    ):
        raise InfeasibleError("the current acceleration already exceeds the pitch/roll bound")
