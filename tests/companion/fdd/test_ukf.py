"""The FDD estimator: vectorised against plain filterpy, model map, health, decision rule."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from companion.fdd.diagnosis import Diagnoser, DiagnosisConfig, Phase
from companion.fdd.model import MotorLag, predict_outputs, predict_outputs_one
from companion.fdd.ukf import FaultEstimator, MerweWeights, UkfConfig
from companion.model import ModelParams

P = ModelParams()


def hover_state(rng: np.random.Generator) -> np.ndarray:
    x = np.zeros(12)
    x[4] = 0.5
    x[[1, 3, 5, 7, 9, 11]] = 0.01 * rng.standard_normal(6)
    x[[6, 8, 10]] = 0.05 * rng.standard_normal(3)
    return x


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(-0.2, 0.9), min_size=4, max_size=4), st.integers(0, 1000))
def test_vectorised_model_matches_the_plain_one(w: list[float], seed: int) -> None:
    rng = np.random.default_rng(seed)
    x = hover_state(rng)
    thrust = 3.4 + rng.standard_normal(4) * 0.3
    sigmas = np.array([w, [0, 0, 0, 0], [0.3, 0, 0.1, 0]])
    ours = predict_outputs(sigmas, x, thrust, P, P.control_period_s)
    for i, row in enumerate(sigmas):
        np.testing.assert_allclose(
            ours[i],
            predict_outputs_one(row, x, thrust, P, P.control_period_s),
            rtol=1e-13,
            atol=1e-15,
        )


def test_motor_lag_mean_and_end_match_the_exponential() -> None:
    lag = MotorLag(P)
    start = lag.thrust_n.copy()
    u = np.array([0.04, 0.02, 0.0286, 0.03])
    mean = lag.advance(u, 0.005)
    target = P.thrust_gain_n * u
    t = np.linspace(0, 0.005, 100001)
    curve = target[:, None] + (start - target)[:, None] * np.exp(-P.motor_bandwidth_radps * t)
    np.testing.assert_allclose(lag.thrust_n, curve[:, -1], rtol=1e-12)
    np.testing.assert_allclose(mean, np.trapezoid(curve, t, axis=1) / 0.005, rtol=1e-9)


def fly_open_loop(
    est: FaultEstimator, w_true: np.ndarray, steps: int, seed: int
) -> list[np.ndarray]:
    """Synthetic data from the same model: a hovering vehicle with a known loss."""
    rng = np.random.default_rng(seed)
    x = hover_state(rng)
    lag = MotorLag(P)
    out = []
    for _ in range(steps):
        u = P.hover_pwm_norm + 0.002 * rng.standard_normal(4)
        est.commanded(u)
        thrust = lag.advance(u, P.control_period_s)
        x_next = x.copy()
        x_next[[1, 3, 5, 7, 9, 11]] = predict_outputs(w_true, x, thrust, P, P.control_period_s)[0]
        x_next[[1, 3, 5, 7, 9, 11]] += 0.005 * rng.standard_normal(6)
        out.append(est.step(x_next).w_hat)
        x = x_next
    return out


def test_vectorised_ukf_is_identical_to_plain_filterpy() -> None:
    fast = FaultEstimator(P, UkfConfig(), vectorized=True)
    plain = FaultEstimator(P, UkfConfig(), vectorized=False)
    w_true = np.array([0.0, 0.3, 0.0, 0.0])
    first = fly_open_loop(fast, w_true, 300, seed=3)
    second = fly_open_loop(plain, w_true, 300, seed=3)
    np.testing.assert_allclose(np.array(first), np.array(second), rtol=0, atol=1e-9)
    np.testing.assert_allclose(fast.ukf.P, plain.ukf.P, rtol=0, atol=1e-12)
    assert first[-1][1] == pytest.approx(0.3, abs=0.02)


@pytest.mark.parametrize(
    ("alpha", "beta", "kappa"),
    [(0.5, 2.0, 0.0), (1e-3, 2.0, 0.0), (0.3, 1.5, -1.0), (1.0, 0.0, 3.0)],
)
def test_sigma_point_weights_are_filterpys(alpha: float, beta: float, kappa: float) -> None:
    from filterpy.kalman import MerweScaledSigmaPoints

    theirs = MerweScaledSigmaPoints(4, alpha, beta, kappa)
    Wm, Wc = MerweWeights(4, alpha, beta, kappa).weights()
    assert np.array_equal(Wm, theirs.Wm) and np.array_equal(Wc, theirs.Wc)


def test_covariance_stays_symmetric_positive_definite() -> None:
    est = FaultEstimator(P, UkfConfig())
    fly_open_loop(est, np.array([0.2, 0.0, 0.0, 0.1]), 400, seed=5)
    assert np.array_equal(est.ukf.P, est.ukf.P.T)
    assert np.all(np.linalg.eigvalsh(est.ukf.P) > 0.0)
    assert np.all((est.ukf.x >= 0.0) & (est.ukf.x <= 1.0))


def test_numerical_failure_resets_and_carries_on() -> None:
    est = FaultEstimator(P, UkfConfig())
    fly_open_loop(est, np.zeros(4), 20, seed=1)
    est.ukf.P = -np.eye(4)  # not positive definite: the next sigma points cannot be drawn
    est.commanded(np.full(4, P.hover_pwm_norm))
    x = hover_state(np.random.default_rng(0))
    e = est.step(x)
    assert e.reset is not None and est.resets == 1
    assert np.all(np.isfinite(e.w_hat))
    est.commanded(np.full(4, P.hover_pwm_norm))
    x[1] = np.nan  # a NaN in the data: the sample is skipped, never raises
    skipped = est.step(x)
    assert skipped.reset is None and np.all(np.isfinite(skipped.w_hat))
    est.commanded(np.full(4, P.hover_pwm_norm))
    assert est.step(hover_state(np.random.default_rng(1))).reset is None


def test_decision_rule_detects_isolates_identifies() -> None:
    d = Diagnoser(
        DiagnosisConfig(
            threshold=0.08,
            persistence_steps=10,
            settle_steps=40,
            settle_tol=0.01,
            max_identify_steps=100,
        )
    )
    rng = np.random.default_rng(0)
    phases = {}
    for k in range(400):
        w = 0.005 * rng.standard_normal(4)
        if k >= 100:
            w[2] += 0.25 * (1 - np.exp(-(k - 100) / 15))
        phase = d.update(k * 0.005, w)
        if phase is not None:
            phases[phase] = k
    assert 100 < phases[Phase.DETECTED] < 130
    assert phases[Phase.DETECTED] < phases[Phase.DIAGNOSED] <= phases[Phase.DETECTED] + 100
    assert d.diagnosis is not None and d.diagnosis.motors[0] == 3
    assert d.diagnosis.losses[0] == pytest.approx(0.25, abs=0.02)
    assert d.diagnosis.gamma == pytest.approx((1.0, 1.0, 1 - d.diagnosis.losses[0], 1.0))


def test_noise_alone_never_detects() -> None:
    d = Diagnoser(DiagnosisConfig())
    rng = np.random.default_rng(1)
    for k in range(20000):
        assert d.update(k * 0.005, np.abs(0.02 * rng.standard_normal(4))) is None
