"""Flat linear time-invariant systems (Section 3): relative degree, (20)-(24), (29)-(30).

For ``x' = A x + B u + d`` with flat outputs ``F = C_f x``, differentiating each output
until an input appears gives (19)-(21). With a vector relative degree r whose sum
is n, the state is recovered exactly from the outputs' derivatives,
``x = T^-1 (zeta - e)``, with ``T`` stacking ``C_f^i A^j`` (j < r_i) and ``e`` the
affine term's contribution. (22) then reads
``u* = Lambda1^-1 (Lambda2 - Lambda3 x* - e_r)``. The paper writes ``C_f^+ F*`` for x*;
the two agree whenever Lambda3 only weighs the flat-output coordinates (as for the
quadrotor, where Lambda3 = 0), and ours is exact for every flat LTI system.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from companion.errors import ConfigError
from companion.planning.extrema import extrema
from companion.planning.profile import rest_to_rest
from companion.planning.search import smallest_feasible

RANK_TOL = 1e-10


@dataclass(frozen=True)
class FlatLTI:
    """``x' = A x + B u + affine``, flat outputs ``F = Cf x`` (shapes (n,n), (n,m), (m,n), (n,))."""

    A: np.ndarray
    B: np.ndarray
    Cf: np.ndarray
    affine: np.ndarray | None = None


@dataclass(frozen=True)
class Parameterisation:
    """The flat parameterisation of states (17)-(19) and inputs (20)-(21)."""

    r: tuple[int, ...]
    Lambda1: np.ndarray  # rows C_f^i A^(r_i - 1) B, (m, m)
    Lambda3: np.ndarray  # rows C_f^i A^(r_i), (m, n)
    T: np.ndarray  # rows C_f^i A^j, j < r_i, (n, n)
    e: np.ndarray = field(repr=False)  # affine contribution to zeta, (n,)
    e_r: np.ndarray = field(repr=False)  # affine contribution to F_i^(r_i), (m,)


def relative_degree(sys: FlatLTI) -> tuple[int, ...]:
    """Vector relative degree of (A, B, C_f), Definition 4; raises if it does not exist."""
    A, B, Cf = sys.A, sys.B, sys.Cf
    n, m = A.shape[0], B.shape[1]
    if Cf.shape[0] != m:
        raise ConfigError(
            f"C_f has {Cf.shape[0]} rows but B has {m} inputs: need one flat output per input"
        )
    r = []
    for i in range(m):
        row = Cf[i]
        for k in range(1, n + 1):
            if np.linalg.norm(row @ np.linalg.matrix_power(A, k - 1) @ B) > RANK_TOL:
                r.append(k)
                break
        else:
            raise ConfigError(
                f"flat output {i + 1} is never reached by any input: no relative degree"
            )
    L1 = np.vstack([Cf[i] @ np.linalg.matrix_power(A, r[i] - 1) @ B for i in range(m)])
    rank = np.linalg.matrix_rank(L1, tol=RANK_TOL)
    if rank < m:
        raise ConfigError(f"no vector relative degree: the decoupling matrix has rank {rank} < {m}")
    return tuple(r)


def parameterise(sys: FlatLTI) -> Parameterisation:
    """Relative degree, Lambda1, Lambda3 and the exact state map; needs sum(r) = n."""
    r = relative_degree(sys)
    A, B, Cf = sys.A, sys.B, sys.Cf
    n, m = A.shape[0], B.shape[1]
    if sum(r) != n:
        raise ConfigError(
            f"relative degrees {r} sum to {sum(r)}, not n = {n}: outputs are not flat"
        )
    d = np.zeros(n) if sys.affine is None else np.asarray(sys.affine, dtype=float)
    rows, e = [], []
    for i in range(m):
        for j in range(r[i]):
            rows.append(Cf[i] @ np.linalg.matrix_power(A, j))
            e.append(sum(Cf[i] @ np.linalg.matrix_power(A, k) @ d for k in range(j)))
    L1 = np.vstack([Cf[i] @ np.linalg.matrix_power(A, r[i] - 1) @ B for i in range(m)])
    L3 = np.vstack([Cf[i] @ np.linalg.matrix_power(A, r[i]) for i in range(m)])
    e_r = np.array(
        [sum(Cf[i] @ np.linalg.matrix_power(A, k) @ d for k in range(r[i])) for i in range(m)]
    )
    return Parameterisation(r, L1, L3, np.vstack(rows), np.array(e, dtype=float), e_r)


def expected_trajectories(
    par: Parameterisation, flat_coeffs: list[np.ndarray], t_f: float
) -> tuple[np.ndarray, np.ndarray]:
    """Expected states (5) and inputs (22)-(23) along polynomial flat-output references.

    Parameters
    ----------
    flat_coeffs : one coefficient array per flat output, polynomial in tau = t/t_f.
    t_f : duration, s.

    Returns
    -------
    (x_star, u_star): coefficient arrays in tau, shapes (n, d+1) and (m, d+1).
    """
    deg = max(c.size for c in flat_coeffs) + 1
    zeta: list[np.ndarray] = []
    top: list[np.ndarray] = []
    for i, c in enumerate(flat_coeffs):
        p = np.zeros(deg)
        p[: c.size] = c
        for j in range(par.r[i] + 1):
            dj = np.zeros(deg)
            der = np.polynomial.polynomial.polyder(p, j) / t_f**j if j else p
            dj[: der.size] = der
            (zeta if j < par.r[i] else top).append(dj)
    Z = np.vstack(zeta)
    Z[:, 0] -= par.e
    x_star = np.linalg.solve(par.T, Z)
    L2 = np.vstack(top)
    L2[:, 0] -= par.e_r
    u_star = np.linalg.solve(par.Lambda1, L2 - par.Lambda3 @ x_star)
    return x_star, u_star


@dataclass(frozen=True)
class Bounds:
    """Box bounds on the inputs (24) and on chosen states (7); ``gamma`` gives (29)/(30)."""

    u_lo: np.ndarray
    u_hi: np.ndarray
    state_bounds: dict[int, tuple[float, float]] = field(default_factory=dict)
    gamma: np.ndarray | None = None
    rho: float = 1.0


def violation(
    par: Parameterisation, bounds: Bounds, F0: np.ndarray, F1: np.ndarray, t_f: float
) -> float:
    """Largest bound excess along the rest-to-rest reference of duration ``t_f``.

    Zero or less means feasible.
    """
    s = rest_to_rest(max(par.r)).coef
    flat = [F0[i] * np.eye(1, s.size, 0)[0] + (F1[i] - F0[i]) * s for i in range(len(F0))]
    x_star, u_star = expected_trajectories(par, flat, t_f)
    g = np.ones(len(F0)) if bounds.gamma is None else bounds.gamma
    ext = extrema(u_star)
    worst = max(
        np.max(ext.max_value - bounds.rho * g * bounds.u_hi),
        np.max(bounds.rho * g * bounds.u_lo - ext.min_value),
    )
    for idx, (lo, hi) in bounds.state_bounds.items():
        ex = extrema(x_star[idx : idx + 1])
        worst = max(worst, ex.max_value[0] - bounds.rho * hi, bounds.rho * lo - ex.min_value[0])
    return float(worst)


def min_final_time(
    sys: FlatLTI, bounds: Bounds, F0: np.ndarray, F1: np.ndarray, t_max_s: float = 1e4
) -> float:
    """Minimal t_f of (24) (or (29)/(30) with ``bounds.gamma``) for a rest-to-rest move.

    The worst bound excess is evaluated from the exact extrema of the input and state
    polynomials; :func:`~companion.planning.search.smallest_feasible` finds its zero.
    """
    par = parameterise(sys)
    F0, F1 = np.asarray(F0, float), np.asarray(F1, float)
    return smallest_feasible(
        lambda t, sign_only=False: violation(par, bounds, F0, F1, t), 1.0, t_max_s, 1e-12
    )
