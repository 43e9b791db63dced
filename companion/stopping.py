"""The paper's temporary reference (Section 4.6): a slow critically damped second-order stop.

From the reference position p0 and velocity v0 at t_r, the free response of
``r'' + 2 w r' + w^2 (r - c) = 0`` (damping 1, natural frequency w) with set point
``c = p0 + v0 / w`` is ``r(t) = c - (v0 / w) exp(-w (t - t_r))``: it matches p0 and v0,
never reverses, and comes to rest at c.
"""

from __future__ import annotations

from dataclasses import dataclass
from math import exp

import numpy as np

from companion.planning.profile import N_BC


@dataclass(frozen=True)
class StoppingReference:
    t0_s: float
    p0_xyz: np.ndarray
    v0_xyz: np.ndarray
    omega_radps: float

    @property
    def rest_xyz(self) -> np.ndarray:
        return self.p0_xyz + self.v0_xyz / self.omega_radps

    def settle_s(self, multiple: float = 5.0) -> float:
        """Time to come within exp(-multiple) of rest."""
        return multiple / self.omega_radps

    def derivs(self, t_s: float) -> np.ndarray:
        """Position to snap (5, 3) at ``t_s`` (>= t0)."""
        w = self.omega_radps
        e = exp(-w * max(t_s - self.t0_s, 0.0))
        out = np.empty((N_BC, 3))
        out[0] = self.rest_xyz - self.v0_xyz / w * e
        for k in range(1, N_BC):
            out[k] = self.v0_xyz * (-w) ** (k - 1) * e
        return out

    def derivs_many(self, times_s: np.ndarray) -> np.ndarray:
        """:meth:`derivs` at many times at once: shape (len(times_s), 5, 3)."""
        return np.array([self.derivs(float(t)) for t in np.asarray(times_s, float)])
