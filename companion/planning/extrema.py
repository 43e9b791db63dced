"""Exact extrema of polynomials on [0, 1] from the roots of their derivatives (no grid).

:func:`extrema` handles a batch in one eigenvalue call (the roots of each derivative are
the eigenvalues of its companion matrix); :func:`extrema_reference` is the
straightforward row-by-row version it is tested against. :func:`enclosure` bounds each
row's range without roots (Bernstein coefficients), :func:`affine_map` re-expresses a
polynomial on a sub-interval.
"""

from __future__ import annotations

from functools import cache
from itertools import pairwise
from math import comb
from typing import NamedTuple

import numpy as np
from numpy.polynomial import polynomial as P

from companion.linalg import eigenvalues
from companion.planning import memo

ROOT_IMAG_TOL = 1e-9
ZERO_COEFF_REL = 1e-13


class Extrema(NamedTuple):
    """Per-row minimum and maximum of polynomials over tau in [0, 1], and where they occur."""

    min_value: np.ndarray
    min_tau: np.ndarray
    max_value: np.ndarray
    max_tau: np.ndarray


MEMO_MIN_COEFFS = 16  # rows this long or longer are kept in a decision (roots ~0.3 ms)


def extrema(coeffs: np.ndarray) -> Extrema:
    """Extrema of each row of ``coeffs`` (shape (k, degree+1), lowest power first).

    A row's extrema depend on that row alone (the batch only shares the eigenvalue
    call), so in a decision those of long rows are kept by the row's bytes
    (:func:`~companion.planning.memo.remembering`) and a row met again costs no roots."""
    c = np.atleast_2d(np.asarray(coeffs, dtype=float))
    kept = memo.active()
    if kept is None or c.shape[1] < MEMO_MIN_COEFFS or c.shape[0] == 0:
        return _extrema(c)
    keys = [row.tobytes() for row in c]
    found = [kept.get("extrema", key) for key in keys]
    missing = [i for i, f in enumerate(found) if f is None]
    if missing:
        new = _extrema(c[missing])
        for j, i in enumerate(missing):
            found[i] = (new.min_value[j], new.min_tau[j], new.max_value[j], new.max_tau[j])
            kept.put("extrema", keys[i], found[i])
    return Extrema(*(np.array(column) for column in zip(*found, strict=True)))


def _extrema(c: np.ndarray) -> Extrema:
    k, n = c.shape
    m = n - 2  # degree of the derivatives
    if m < 1:
        tau = np.tile([0.0, 1.0], (k, 1))
        return _pick(c, tau)
    der = c[:, 1:] * np.arange(1, n)
    big = np.abs(der) > ZERO_COEFF_REL * np.maximum(np.abs(der).max(axis=1, keepdims=True), 1e-300)
    eff = np.where(big.any(axis=1), m - np.argmax(big[:, ::-1], axis=1), -1)  # effective degree
    tau = np.zeros((k, m + 2))
    tau[:, 1] = 1.0
    active = np.flatnonzero(eff >= 1)  # a derivative of degree 0 or zero has no roots
    if active.size:
        # Multiply each derivative by tau^(m - eff): same roots plus roots at 0, an end point
        # anyway; every row then has degree m and they share one batched eigenvalue call.
        shift = m - eff[active]
        q: np.ndarray = der  # the usual case: every row of full degree
        if active.size != k or shift.any():
            q = np.zeros((active.size, m + 1))
            for s in sorted(set(shift.tolist())):  # usually one or two distinct shifts
                sel = shift == s
                q[sel, s:] = der[active[sel], : m + 1 - s]
        comp = np.repeat(_shift_matrix(m)[None], active.size, axis=0)
        comp[:, :, -1] = -q[:, :m] / q[:, m : m + 1]
        roots = eigenvalues(comp)
        re = roots.real
        ok = (np.abs(roots.imag) <= ROOT_IMAG_TOL) & (re > 0.0) & (re < 1.0)
        tau[active, 2:] = np.where(ok, re, 0.0)
    return _pick(c, tau)


@cache
def _shift_matrix(m: int) -> np.ndarray:
    """The companion matrix's ones below its diagonal (its last column is the polynomial's)."""
    a = np.zeros((m, m))
    a[np.arange(1, m), np.arange(m - 1)] = 1.0
    a.flags.writeable = False
    return a


def _pick(c: np.ndarray, tau: np.ndarray) -> Extrema:
    vals = np.zeros_like(tau)
    for j in range(c.shape[1] - 1, -1, -1):  # Horner on every candidate point at once
        vals = vals * tau + c[:, j : j + 1]
    rows = np.arange(c.shape[0])
    lo, hi = np.argmin(vals, axis=1), np.argmax(vals, axis=1)
    return Extrema(vals[rows, lo], tau[rows, lo], vals[rows, hi], tau[rows, hi])


ENCLOSURE_PIECES = 4  # sub-intervals of [0, 1] for the Bernstein bounds
ENCLOSURE_SAMPLES = 17  # Chebyshev-Lobatto points of [0, 1] at which the rows are evaluated
ROUNDING_SAFETY = 8.0  # times n eps sum |c_j|: covers the maps', the products' and Horner's


class Enclosure(NamedTuple):
    """Per row: ``lower`` and ``upper`` bound every value of the polynomial on [0, 1] and
    every value :func:`extrema` computes for it, rounding included; ``sampled_lo`` and
    ``sampled_hi`` are its least and greatest value at :data:`ENCLOSURE_SAMPLES` points,
    estimates of the extrema (no bound)."""

    lower: np.ndarray
    sampled_lo: np.ndarray
    sampled_hi: np.ndarray
    upper: np.ndarray


def enclosure(coeffs: np.ndarray) -> Enclosure:
    """Bounds of each row's range on [0, 1] without roots (``coeffs`` (k, n), lowest power
    first): the least and greatest Bernstein coefficient on each of
    :data:`ENCLOSURE_PIECES` sub-intervals (a polynomial lies between them), widened by
    the rounding. Every map entry is in [0, 1] and made of sums and products of
    non-negative numbers, so a computed Bernstein coefficient is within about
    ``3 n eps sum |c_j|`` of the exact one, and a Horner value in :func:`extrema` within
    ``2 n eps sum |c_j|`` of the true value; the widening is :data:`ROUNDING_SAFETY`
    ``n eps sum |c_j|`` (the plans' PWM rows have coefficients of 1e10 for values of
    0.03: this, not the Bernstein bound, is what limits the bounds)."""
    pieces, samples = _enclosure_maps(coeffs.shape[1])
    slack = ROUNDING_SAFETY * coeffs.shape[1] * np.finfo(float).eps * np.abs(coeffs).sum(axis=1)
    bern = coeffs @ pieces
    values = coeffs @ samples
    return Enclosure(
        bern.min(axis=1) - slack, values.min(axis=1), values.max(axis=1), bern.max(axis=1) + slack
    )


@cache
def _enclosure_maps(n: int) -> tuple[np.ndarray, np.ndarray]:
    """(n, pieces * n) maps of a row's coefficients to its Bernstein coefficients on each
    sub-interval, and (n, samples) powers of the sample points; all entries in [0, 1]."""
    d = n - 1
    to_bernstein = np.array(
        [[comb(k, j) / comb(d, j) if j <= k else 0.0 for j in range(n)] for k in range(n)]
    )
    edges = np.linspace(0.0, 1.0, ENCLOSURE_PIECES + 1).tolist()
    maps = [affine_map(n, a, b) @ to_bernstein.T for a, b in pairwise(edges)]
    tau = 0.5 - 0.5 * np.cos(np.linspace(0.0, np.pi, ENCLOSURE_SAMPLES))
    return np.hstack(maps), tau[None, :] ** np.arange(n)[:, None]


def affine_map(n: int, tau0: float, tau1: float = 1.0) -> np.ndarray:
    """(n, n) map of coefficients of q(tau) to those of q(tau0 + (tau1 - tau0) s):
    ``M[k, j] = C(k, j) tau0^(k-j) (tau1 - tau0)^j``."""
    k = np.arange(n)[:, None]
    j = np.arange(n)[None, :]
    binom = np.where(j <= k, _binomials(n), 0.0)
    return binom * np.power(tau0, np.maximum(k - j, 0)) * np.power(tau1 - tau0, j)


@cache
def _binomials(n: int) -> np.ndarray:
    return np.array([[comb(k, j) for j in range(n)] for k in range(n)], dtype=float)


def extrema_reference(coeffs: np.ndarray) -> Extrema:
    """Row by row with numpy's ``polyroots``: the readable reference for :func:`extrema`."""
    coeffs = np.atleast_2d(coeffs)
    out = [np.empty(coeffs.shape[0]) for _ in range(4)]
    for i, row in enumerate(coeffs):
        d = np.trim_zeros(P.polyder(row), "b")
        pts = [0.0, 1.0]
        if d.size > 1:
            r = P.polyroots(d)
            real = r.real[np.abs(r.imag) <= ROOT_IMAG_TOL * np.maximum(1.0, np.abs(r.real))]
            pts.extend(real[(real > 0.0) & (real < 1.0)].tolist())
        tau = np.asarray(pts)
        vals = P.polyval(tau, row)
        lo, hi = int(np.argmin(vals)), int(np.argmax(vals))
        out[0][i], out[1][i], out[2][i], out[3][i] = vals[lo], tau[lo], vals[hi], tau[hi]
    return Extrema(*out)
