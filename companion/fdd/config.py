"""The estimator's tuning (``[companion.fdd]``), apart from the estimator: reading a
scenario needs it, not filterpy."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class UkfConfig:
    """Tuning of the estimator; the defaults follow docs/FDD.md's measurements."""

    q_w_per_step: float = 5e-3  # random-walk std of each w per 5 ms step
    p0_w: float = 0.05  # initial std of each w
    r_velocity_mps: float = 0.0075  # ~sqrt(2) x the velocity noise: x_k enters G too
    r_rate_radps: float = 0.0075
    alpha: float = 0.5
    beta: float = 2.0
    kappa: float = 0.0
