"""Samples on a poor link are not evidence of a motor fault (companion/fdd/evidence.py)."""

from __future__ import annotations

import numpy as np
import pytest

from companion.fdd.evidence import LinkQuality
from companion.fdd.model import MotorLag, predict_outputs
from companion.fdd.ukf import FaultEstimator, UkfConfig
from companion.model import ModelParams
from tests.companion.fdd.test_ukf import hover_state

P = ModelParams()
DT = P.control_period_s


def test_the_share_of_periods_with_a_sample() -> None:
    q = LinkQuality(DT)
    shares = [q.sample(k * DT) for k in range(400)]
    assert min(shares) == pytest.approx(1.0)  # every period: a full share from the start
    q = LinkQuality(DT)
    shares = [q.sample(k * DT) for k in range(0, 1200, 2)]  # every other period
    assert shares[-1] == pytest.approx(0.5, abs=0.01)


def fly_with_gaps(
    est: FaultEstimator, lost: set[int], steps: int, tell_gaps: bool = True
) -> list[np.ndarray]:
    """A healthy hover; the samples ``lost`` never arrive (the plant went on meanwhile)."""
    rng = np.random.default_rng(4)
    x, lag, out, last_t = hover_state(rng), MotorLag(P), [], 0.0
    u = np.full(4, P.hover_pwm_norm)
    est.commanded(u)
    for k in range(1, steps):
        thrust = lag.advance(u, DT)
        x_next = x.copy()
        x_next[[1, 3, 5, 7, 9, 11]] = predict_outputs(np.zeros(4), x, thrust, P, DT)[0]
        x_next[[1, 3, 5, 7, 9, 11]] += 0.003 * rng.standard_normal(6)
        x = x_next
        if k in lost:
            continue
        out.append(est.step(x, k * DT - last_t if tell_gaps else None).w_hat)
        last_t = k * DT
        u = np.full(4, P.hover_pwm_norm) + 0.002 * rng.standard_normal(4)
        est.commanded(u)
    return out


def test_a_gap_is_not_taken_for_a_weak_motor() -> None:
    """40 % of the samples lost: the estimate stays healthy, every gap is skipped."""
    rng = np.random.default_rng(7)
    lost = {k for k in range(1, 2000) if rng.random() < 0.4}
    est = FaultEstimator(P, UkfConfig())
    w = fly_with_gaps(est, lost, 2000)
    peak = max(float(np.max(v)) for v in w)
    assert est.gaps > 400 and peak < 0.04
    blind = FaultEstimator(P, UkfConfig())  # the same data, each gap read as one period
    wb = fly_with_gaps(blind, lost, 2000, tell_gaps=False)
    assert blind.gaps == 0 and max(float(np.max(v)) for v in wb) > 2 * peak  # reads a fault
