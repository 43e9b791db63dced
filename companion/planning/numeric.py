"""The numeric cross-check of the planners: dense evaluation and root-finding on t_f.

It shares nothing with the closed forms but the flat parameterisation: expected PWM
and angles come from the general Section 3 path (:mod:`companion.planning.flat_lti`)
with the motors' PWM as inputs, their extrema from a dense grid refined by a bounded
scalar optimiser, and t_f from a geometric scan and Brent's method (scipy). Slow, but
independent; it is the test oracle and the fallback for cases no closed form covers.
"""

from __future__ import annotations

import numpy as np
from numpy.polynomial import polynomial as P
from scipy.optimize import brentq, minimize_scalar

from companion.errors import InfeasibleError
from companion.model import ModelParams
from companion.planning.flat_lti import expected_trajectories, parameterise
from companion.planning.profile import rest_to_rest
from companion.planning.quadrotor import Limits, pwm_lti
from companion.state import IPH, ITH

GRID = 1001


def _dense_extremes(coeffs: np.ndarray) -> tuple[float, float]:
    """(min, max) over [0, 1] of one polynomial: grid, then a bounded refinement of each."""
    tau = np.linspace(0.0, 1.0, GRID)
    vals = P.polyval(tau, coeffs)
    out = []
    for sign, idx in ((1.0, int(np.argmin(vals))), (-1.0, int(np.argmax(vals)))):
        a, b = tau[max(idx - 1, 0)], tau[min(idx + 1, GRID - 1)]
        res = minimize_scalar(
            lambda t, sign=sign: sign * P.polyval(t, coeffs),
            bounds=(a, b),
            method="bounded",
            options={"xatol": 1e-12},
        )
        out.append(sign * min(sign * vals[idx], float(res.fun)))
    return out[0], out[1]


def numeric_min_final_time(
    p: ModelParams, start_xyz: np.ndarray, goal_xyz: np.ndarray, limits: Limits
) -> float:
    """Minimal rest-to-rest t_f under (30) and the angle bounds, found numerically."""
    par = parameterise(pwm_lti(p))
    s = rest_to_rest(4).coef
    start, goal = np.asarray(start_xyz, float), np.asarray(goal_xyz, float)
    F0 = np.array([start[2], start[0], start[1], 0.0])  # (41): z, x, y, psi
    D = np.array([goal[2], goal[0], goal[1], 0.0]) - F0
    flat = [F0[i] * np.eye(1, s.size, 0)[0] + D[i] * s for i in range(4)]
    hi, lo = limits.pwm_hi(p), limits.pwm_lo(p)

    def g(t_f: float) -> float:
        x_star, u_star = expected_trajectories(par, flat, t_f)
        worst = -np.inf
        for i in range(4):
            u_min, u_max = _dense_extremes(u_star[i])
            worst = max(worst, (u_max - hi[i]) / p.pwm_max_norm, (lo[i] - u_min) / p.pwm_max_norm)
        for row, bound in ((ITH, limits.theta_max_rad), (IPH, limits.phi_max_rad)):
            a_min, a_max = _dense_extremes(x_star[row])
            worst = max(worst, (max(abs(a_min), abs(a_max)) - limits.rho * bound) / bound)
        return float(worst)

    grid = np.geomspace(1e-2, 1e3, 61)
    values = [g(t) for t in grid[::-1]]  # from long (feasible) to short
    if values[0] > 0.0:
        raise InfeasibleError("numeric: no t_f up to 1000 s is feasible")
    for k in range(1, len(values)):
        if values[k] > 0.0:
            return float(brentq(g, grid[::-1][k], grid[::-1][k - 1], xtol=1e-12, rtol=1e-14))
    return float(grid[0])
