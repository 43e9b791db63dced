"""Brent's method for a bracketed root (Brent 1973, ch. 4), in plain floats.

The arithmetic is that of ``scipy.optimize.brentq`` (the same steps in the same order), so
it returns the same root bit for bit after the same evaluations (tests/companion/planning/
test_brent.py pins it to scipy over random brackets). It is here because importing
``scipy.optimize`` costs 0.15-0.2 s, which a lockstep flight paid in the middle of its first
decision and a real-time flight at its start.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from math import copysign, inf, isnan

MAX_ITERATIONS = 100  # scipy's default
RTOL_MIN = 4 * sys.float_info.epsilon  # scipy's least rtol


def brent_root(f: Callable[[float], float], a: float, b: float, xtol: float, rtol: float) -> float:
    """A root of ``f`` in [a, b] (``f(a)``, ``f(b)`` of opposite signs, or one of them 0),
    to within ``xtol + rtol |x|``: inverse quadratic interpolation (secant once the
    bracket flips) while it shrinks the bracket fast enough, else bisection."""
    xtol, rtol = float(xtol), float(rtol)  # plain floats throughout (numpy's warn, not raise)
    if xtol <= 0.0 or rtol < RTOL_MIN:
        raise ValueError(f"brent_root: xtol {xtol:g} must be > 0 and rtol {rtol:g} >= {RTOL_MIN:g}")
    x_pre, x_cur = float(a), float(b)
    f_pre, f_cur = _value(f, x_pre), _value(f, x_cur)
    if f_pre == 0.0:
        return x_pre
    if f_cur == 0.0:
        return x_cur
    if copysign(1.0, f_pre) == copysign(1.0, f_cur):  # by sign: a product may underflow
        raise ValueError("brent_root: f(a) and f(b) must have different signs")
    x_blk = f_blk = s_pre = s_cur = 0.0
    for _ in range(MAX_ITERATIONS):
        if f_pre != 0.0 and f_cur != 0.0 and copysign(1.0, f_pre) != copysign(1.0, f_cur):
            x_blk, f_blk = x_pre, f_pre  # the bracket's other end
            s_pre = s_cur = x_cur - x_pre
        if abs(f_blk) < abs(f_cur):  # keep the better estimate in x_cur
            x_pre, x_cur, x_blk = x_cur, x_blk, x_cur
            f_pre, f_cur, f_blk = f_cur, f_blk, f_cur
        delta = (xtol + rtol * abs(x_cur)) / 2
        s_bis = (x_blk - x_cur) / 2
        if f_cur == 0.0 or abs(s_bis) < delta:
            return x_cur
        s_bis_step = True
        if abs(s_pre) > delta and abs(f_cur) < abs(f_pre):
            try:
                if x_pre == x_blk:  # secant
                    s_try = -f_cur * (x_cur - x_pre) / (f_cur - f_pre)
                else:  # inverse quadratic
                    d_pre = (f_pre - f_cur) / (x_pre - x_cur)
                    d_blk = (f_blk - f_cur) / (x_blk - x_cur)
                    s_try = (
                        -f_cur * (f_blk * d_blk - f_pre * d_pre) / (d_blk * d_pre * (f_blk - f_pre))
                    )
            except ZeroDivisionError:  # C's division gives inf or NaN there: it bisects
                s_try = inf
            if 2 * abs(s_try) < min(abs(s_pre), 3 * abs(s_bis) - delta):  # short enough
                s_pre, s_cur = s_cur, s_try
                s_bis_step = False
        if s_bis_step:
            s_pre = s_cur = s_bis
        x_pre, f_pre = x_cur, f_cur
        x_cur += s_cur if abs(s_cur) > delta else (delta if s_bis > 0 else -delta)
        f_cur = _value(f, x_cur)
    raise RuntimeError(f"brent_root: no convergence in {MAX_ITERATIONS} iterations")


def _value(f: Callable[[float], float], x: float) -> float:
    v = float(f(x))
    if isnan(v):
        raise ValueError(f"brent_root: f({x!r}) is NaN")
    return v
