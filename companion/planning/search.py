"""The one search for a minimal final time: bracket, then Brent's method."""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

import numpy as np

from companion.errors import InfeasibleError
from companion.planning.brent import brent_root

GROWTH = 1.1  # a good guess (a closed form) is within a few steps of the answer
T_MIN_S = 1e-3
NEWTON_MAX_STEPS = 60  # then bisection has closed any bracket to ~1e-18 of its width


class Violation(Protocol):
    """The worst bound excess of the move of duration ``t`` (continuous in t; <= 0 means
    feasible). Asked with ``sign_only`` (only whether t is feasible), it may return any
    positive lower bound of a positive excess in its place, and so spare the exact
    extrema of a duration that plainly breaks a bound; a feasible t's value is exact."""

    def __call__(self, t: float, sign_only: bool = False) -> float: ...


def smallest_feasible(
    violation: Violation,
    guess_s: float,
    t_max_s: float = 1e4,
    xtol_s: float = 1e-9,
    slope: Callable[[float], float] | None = None,
) -> float:
    """Smallest duration with ``violation(t) <= 0`` at the lower edge of a feasible window.

    ``violation`` is the worst bound excess of the move of duration t (:class:`Violation`).
    From ``guess_s`` it probes longer durations, then shorter ones, with geometrically
    growing steps until one is feasible; shrinks from there until one is not (these
    probes ask only the sign); and finds the edge with Brent's method to ``xtol_s``,
    returning its feasible side. Rest-to-rest moves are feasible for every long duration; a moving
    start with a large jerk or snap may only be feasible in a bounded window.

    With ``slope`` (the derivative of the violation at the duration last passed to
    ``violation``), the edge is found by Newton steps safeguarded by bisection instead,
    which needs two or three evaluations from a good guess instead of eight or more.
    """
    hi, g_hi = _first_feasible(violation, max(guess_s, T_MIN_S), t_max_s)
    if slope is not None:
        return _newton_edge(violation, slope, hi, g_hi, xtol_s)
    lo, step = hi, GROWTH
    while violation(lo := lo / step, sign_only=True) <= 0.0:
        hi = lo
        step *= step
        if lo < T_MIN_S:
            return hi
    root = brent_root(violation, lo, hi, xtol_s, 4 * np.finfo(float).eps)
    return min(root + xtol_s, hi)  # the edge is within xtol_s of root: step to its feasible side


def _first_feasible(violation: Violation, guess_s: float, t_max_s: float) -> tuple[float, float]:
    t, step = guess_s, GROWTH
    while t <= t_max_s:
        if (g := violation(t, sign_only=True)) <= 0.0:
            return t, g
        t *= step
        step *= GROWTH
    t, step = guess_s / GROWTH, GROWTH
    while t >= T_MIN_S:
        if (g := violation(t, sign_only=True)) <= 0.0:
            return t, g
        t /= step
        step *= GROWTH
    raise InfeasibleError(
        f"no duration between {T_MIN_S:g} s and {t_max_s:g} s satisfies the bounds from this state"
    )


def _newton_edge(
    violation: Violation,
    slope: Callable[[float], float],
    hi: float,
    g_hi: float,
    xtol_s: float,
) -> float:
    """The infeasible-to-feasible edge below the feasible duration ``hi``, by Newton steps
    kept inside the bracket [lo, hi] (bisection when a step would leave it)."""
    lo = 0.0  # the longest duration known to be infeasible (0: none yet)
    t, g, d = hi, g_hi, slope(hi)
    for _ in range(NEWTON_MAX_STEPS):
        if hi - lo <= xtol_s or hi < T_MIN_S:
            break
        # Newton on q = t^-2, in which an angle bound's excess is linear and a PWM bound's
        # nearly so (they scale as t^-2 and t^-4): few steps even from a far guess.
        q = t**-2 + 2.0 * g / (d * t**3) if d < 0.0 else -1.0
        newton = q**-0.5 if q > 0.0 else -1.0
        nxt = newton if lo < newton < hi else 0.5 * (lo + hi)
        if abs(nxt - t) < xtol_s:  # converged: probe just across the edge to close the bracket
            nxt += 0.5 * xtol_s if g > 0.0 else -0.5 * xtol_s
            if not lo < nxt < hi:
                nxt = 0.5 * (lo + hi)
        t, g = nxt, violation(nxt)
        d = slope(t)
        if g <= 0.0:
            hi = t
        else:
            lo = t
    return hi
