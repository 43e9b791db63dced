"""A planned move: one degree-9 polynomial per axis in normalised time, and its sampling."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from companion.planning.profile import N_BC, derivative_factors, rest_to_rest


@dataclass(frozen=True)
class Trajectory:
    """x, y, z (paper frame, m) from ``t0_s`` for ``duration_s``; ``coeffs`` (10, 3) in tau."""

    t0_s: float
    duration_s: float
    coeffs: np.ndarray
    _derivs: np.ndarray = field(init=False, repr=False, compare=False)
    _ends: tuple[np.ndarray, np.ndarray] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        n = self.coeffs.shape[0]
        d = np.zeros((N_BC, *self.coeffs.shape))
        for k in range(N_BC):
            scale = self.duration_s**k if self.duration_s > 0 else 1.0
            d[k, : n - k] = self.coeffs[k:] * (derivative_factors(n, k) / scale)[:, None]
        object.__setattr__(self, "_derivs", d)
        # Before and after the move the reference stands still: its ends, evaluated once.
        object.__setattr__(self, "_ends", (self._horner(0.0), self._horner(1.0)))

    @property
    def t_end_s(self) -> float:
        return self.t0_s + self.duration_s

    def derivs(self, t_s: float) -> np.ndarray:
        """Position to snap (5, 3) at ``t_s``; before the move its start, after it its end."""
        if self.duration_s <= 0.0:
            out = np.zeros((N_BC, 3))
            out[0] = self.coeffs[0]
            return out
        tau = min(max((t_s - self.t0_s) / self.duration_s, 0.0), 1.0)
        if tau == 1.0 or (tau == 0.0 and math.copysign(1.0, tau) > 0.0):  # not -0.0
            return self._ends[int(tau)].copy()
        return self._horner(tau)

    def _horner(self, tau: float) -> np.ndarray:
        acc = self._derivs[:, -1].copy()
        for j in range(self._derivs.shape[1] - 2, -1, -1):
            acc = acc * tau + self._derivs[:, j]
        return acc

    def derivs_many(self, times_s: np.ndarray) -> np.ndarray:
        """:meth:`derivs` at many times at once: shape (len(times_s), 5, 3)."""
        times = np.asarray(times_s, float)
        if self.duration_s <= 0.0:
            out = np.zeros((times.size, N_BC, 3))
            out[:, 0] = self.coeffs[0]
            return out
        tau = np.clip((times - self.t0_s) / self.duration_s, 0.0, 1.0)
        acc = np.zeros((times.size, N_BC, 3))
        for j in range(self._derivs.shape[1] - 1, -1, -1):
            acc = acc * tau[:, None, None] + self._derivs[:, j]
        return acc

    @property
    def start_xyz(self) -> np.ndarray:
        return self.coeffs[0].copy()

    @property
    def goal_xyz(self) -> np.ndarray:
        return self.coeffs.sum(axis=0)


def rest_to_rest_trajectory(
    start_xyz: np.ndarray, goal_xyz: np.ndarray, t0_s: float, duration_s: float
) -> Trajectory:
    """(48)/(A.1) on every axis: ``F(t) = F0 + (F_f - F0) s(t / t_f)``."""
    s = np.asarray(rest_to_rest(4).coef, float)
    start = np.asarray(start_xyz, float)
    delta = np.asarray(goal_xyz, float) - start
    coeffs = np.outer(s, delta)
    coeffs[0] += start
    return Trajectory(t0_s, duration_s, coeffs)
