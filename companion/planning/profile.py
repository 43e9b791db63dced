"""Polynomial reference profiles: rest-to-rest (48)/(A.1) and from a moving state.

Profiles are kept in normalised time ``tau = t / t_f`` in [0, 1], where they are
well conditioned; a derivative of order k in physical time is the tau-derivative
divided by ``t_f**k``.
"""

from __future__ import annotations

from functools import cache
from math import factorial

import numpy as np
from numpy.polynomial import Polynomial

# (A.1): F*(t) = F*(t_f) s(t/t_f), rest to rest up to the fourth derivative.
A1_COEFFS = (0.0, 0.0, 0.0, 0.0, 0.0, 126.0, -420.0, 540.0, -315.0, 70.0)


@cache
def rest_to_rest(order: int) -> Polynomial:
    """The degree ``2*order + 1`` polynomial s(tau) from 0 to 1 with derivatives 1..order
    zero at both ends. ``rest_to_rest(4)`` is (A.1)."""
    n = 2 * order + 2
    M = np.zeros((n, n))
    rhs = np.zeros(n)
    for k in range(order + 1):
        M[k, k] = factorial(k)  # s^(k)(0)
        for j in range(k, n):  # s^(k)(1)
            M[order + 1 + k, j] = factorial(j) / factorial(j - k)
    rhs[order + 1] = 1.0
    return Polynomial(np.linalg.solve(M, rhs))


@cache
def derivative_factors(n: int, order: int) -> np.ndarray:
    """``j!/(j-order)!`` for j = order..n-1: coefficient j of a degree n-1 polynomial's
    ``order``-th derivative is ``coeffs[j] * factor[j - order]``."""
    return np.array([np.prod(np.arange(j - order + 1, j + 1)) for j in range(order, n)], float)


N_BC = 5  # position .. snap: the derivatives a degree-9 plan matches at each end


def _end_derivative_map(powers: range) -> np.ndarray:
    """Rows k = 0..4: the k-th derivative at tau = 1 of each power in ``powers``."""
    return np.array(
        [[factorial(j) / factorial(j - k) if j >= k else 0.0 for j in powers] for k in range(N_BC)]
    )


_FACTORIALS = np.array([factorial(k) for k in range(N_BC)], dtype=float)
_HEAD_TO_END = _end_derivative_map(range(N_BC))  # a0..a4 -> q^(k)(1)
_TAIL_SOLVE = np.linalg.inv(_end_derivative_map(range(N_BC, 2 * N_BC)))  # q^(k)(1) -> a5..a9


def boundary_coeffs(initial: np.ndarray, final: np.ndarray, t_f: float) -> np.ndarray:
    """Degree-9 coefficients in tau joining two states over ``t_f`` seconds.

    Parameters
    ----------
    initial, final : arrays of shape (5, ...) - position, velocity, acceleration, jerk and
        snap at the start and the end, in physical units; trailing axes are independent
        axes (x, y, z ...).
    t_f : duration, s.

    Returns
    -------
    coefficients of shape (10, ...), lowest power first, of q(tau) = p(t_f * tau).
    """
    scale = t_f ** np.arange(N_BC, dtype=float)
    head = initial * (scale / _FACTORIALS).reshape((N_BC,) + (1,) * (initial.ndim - 1))
    end = final * scale.reshape((N_BC,) + (1,) * (final.ndim - 1))
    tail = _TAIL_SOLVE @ (end - _HEAD_TO_END @ head)
    return np.concatenate([head, tail], axis=0)
