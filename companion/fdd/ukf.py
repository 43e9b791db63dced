"""The UKF that estimates w_1..w_4 as slowly varying parameters (52), with health checks.

:class:`RandomWalkUKF` is filterpy's ``UnscentedKalmanFilter`` with its Merwe scaled
sigma points, reduced to the arithmetic this model needs: the measurement model applied
to all sigma points in one numpy call, the random-walk prediction done directly, no
per-call checks. The plain filterpy filter, one Python call per sigma point
(``vectorized=False``), is the reference: the tests and ``bench/fdd_bench.py`` hold the
two to identical estimates. filterpy is imported for it only (importing ``filterpy.kalman``
imports ``scipy.stats``, 0.3 s of every companion's start).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from scipy.linalg import get_lapack_funcs

from companion.fdd.config import UkfConfig
from companion.fdd.model import N_OBS, MotorLag, observation, predict_outputs
from companion.linalg import inverse
from companion.model import ModelParams

if TYPE_CHECKING:
    from filterpy.kalman import UnscentedKalmanFilter

N_PARAMS = 4


@dataclass(frozen=True)
class MerweWeights:
    """filterpy's ``MerweScaledSigmaPoints._compute_weights``, expression for expression
    (a test holds them to filterpy's own)."""

    n: int
    alpha: float
    beta: float
    kappa: float

    @property
    def lambda_(self) -> float:
        return self.alpha**2 * (self.n + self.kappa) - self.n

    def weights(self) -> tuple[np.ndarray, np.ndarray]:
        """(Wm, Wc) of the 2n + 1 sigma points."""
        n, lambda_ = self.n, self.lambda_
        c = 0.5 / (n + lambda_)
        Wc = np.full(2 * n + 1, c)
        Wm = np.full(2 * n + 1, c)
        Wc[0] = lambda_ / (n + lambda_) + (1 - self.alpha**2 + self.beta)
        Wm[0] = lambda_ / (n + lambda_)
        return Wm, Wc


class Gain(NamedTuple):
    """What an update computes before it sees the sample: the predicted sigma points, the
    predicted output ``zp``, the inverse ``SI`` of its covariance, the gain ``K`` and the
    covariance ``P`` after the update."""

    sigmas_f: np.ndarray
    zp: np.ndarray
    SI: np.ndarray
    K: np.ndarray
    P: np.ndarray


class RandomWalkUKF:
    """filterpy's UKF for the random walk of (52), ``w' = 0 + v``, operation for operation.

    The prediction is ``x, P + Q`` exactly: filterpy's ``predict`` would draw sigma
    points, pass them through the identity, recombine them into the same x and P (plus Q)
    and draw them again. The rest is filterpy's arithmetic with the same numpy and LAPACK
    calls in the same order (the sigma points of ``MerweScaledSigmaPoints`` from the upper
    Cholesky factor, ``unscented_transform``, the gain from ``np.linalg.inv(S)``) without
    its per-call checks and copies, and ``hx`` on all sigma points in one numpy call. The
    plain filterpy filter (one Python call per sigma point) in the tests and in
    ``bench/fdd_bench.py`` checks that the estimates agree.
    """

    def __init__(self, points: MerweWeights, hx: Callable[..., np.ndarray]) -> None:
        n = points.n
        self.hx = hx
        self.Wm, self.Wc = points.weights()
        self._Wc_col = self.Wc[:, None]
        self._scale = points.lambda_ + n  # as filterpy's sigma_points computes it
        self._potrf = get_lapack_funcs(("potrf",), (np.zeros((n, n)),))[0]
        self.x = np.zeros(n)
        self.P = np.eye(n)
        self.Q = np.zeros((n, n))
        self.R = np.eye(N_OBS)
        self.sigmas_f = np.zeros((2 * n + 1, n))
        self.y: np.ndarray | None = None  # the last innovation
        self.SI: np.ndarray | None = None  # the inverse of its covariance

    def predict(self) -> None:
        """(52)'s random walk: ``P + Q``, then the sigma points of filterpy's Merwe set."""
        self.P = self.P + self.Q
        self.sigmas_f = self._sigma_points(self.P)

    def update(self, z: np.ndarray, **hx_args: np.ndarray) -> None:
        """The measurement update of filterpy's ``UnscentedKalmanFilter.update``."""
        self.correct(self.gain(self.P, self.sigmas_f, **hx_args), z)

    def predicted(self, **hx_args: np.ndarray) -> Gain:
        """``predict()`` and the part of ``update()`` that needs no sample, the filter left
        as it is: the same operations, so :meth:`correct` with it is ``predict(); update()``
        bit for bit. None of it depends on the sample (the random walk's prediction, the
        sigma points through the model from the previous state and the sent PWM, the gain),
        so the companion computes it while the plant steps."""
        P = self.P + self.Q
        return self.gain(P, self._sigma_points(P), **hx_args)

    def gain(self, P: np.ndarray, sigmas_f: np.ndarray, **hx_args: np.ndarray) -> Gain:
        """The update's products from the predicted ``P`` and sigma points, before z."""
        sigmas_h = self.hx(sigmas_f, **hx_args)
        zp = np.dot(self.Wm, sigmas_h)
        y_h = sigmas_h - zp[np.newaxis, :]
        S = np.dot(y_h.T, self._Wc_col * y_h)  # = np.dot(np.diag(Wc), y_h) exactly
        S += self.R
        SI = inverse(S)
        dx = sigmas_f - self.x
        dz = sigmas_h - zp
        K = (self._Wc_col * dx).T @ dz @ SI
        return Gain(sigmas_f, zp, SI, K, P - K @ S @ K.T)

    def correct(self, g: Gain, z: np.ndarray) -> None:
        """The update with the sample ``z``: the innovation and the new mean."""
        self.sigmas_f, self.SI = g.sigmas_f, g.SI
        self.y = z - g.zp
        self.x = self.x + g.K @ self.y
        self.P = g.P

    def _sigma_points(self, P: np.ndarray) -> np.ndarray:
        scaled = self._scale * P
        if not np.isfinite(scaled).all():  # scipy's check_finite
            raise ValueError("array must not contain infs or NaNs")
        U, info = self._potrf(scaled, lower=0, clean=1)
        if info > 0:
            raise np.linalg.LinAlgError(
                f"{info}-th leading minor of the array is not positive definite"
            )
        n = U.shape[0]
        sigmas = np.empty((2 * n + 1, n))
        sigmas[0] = self.x
        sigmas[1 : n + 1] = np.subtract(self.x, -U)
        sigmas[n + 1 :] = np.subtract(self.x, U)
        return sigmas


def _random_walk(sigmas: np.ndarray, dt: float) -> np.ndarray:
    return sigmas  # (52): w' = 0 + v


class Covariance(NamedTuple):
    """An update's covariance as the estimator keeps it (symmetrised), whether it is
    finite and the standard deviations it reports: none of it needs the sample, so for a
    prepared gain it is computed ahead with it."""

    P: np.ndarray
    finite: bool
    std: np.ndarray


def conditioned(P: np.ndarray) -> Covariance:
    """``P`` kept symmetric, its finiteness and the square roots of its diagonal."""
    P = 0.5 * (P + P.T)
    return Covariance(P, bool(np.isfinite(P).all()), _std(P))


def _std(P: np.ndarray) -> np.ndarray:
    return np.sqrt(np.maximum(P.diagonal(), 0.0))


@dataclass(frozen=True)
class Estimate:
    w_hat: np.ndarray  # (4,)
    w_std: np.ndarray  # (4,) square roots of P's diagonal
    nis: float  # normalised innovation squared of the last update
    reset: str | None  # why the filter was reset this step, if it was


class FaultEstimator:
    """Runs the UKF once per control period from the measured state and the sent PWM."""

    def __init__(self, p: ModelParams, cfg: UkfConfig, vectorized: bool = True) -> None:
        self.p = p
        self.cfg = cfg
        self.dt = p.control_period_s
        self.vectorized = vectorized
        self.lag = MotorLag(p)
        self.ukf = self._new_filter()
        self._prev_x: np.ndarray | None = None
        self._thrust_mean: np.ndarray | None = None
        self._last_pwm: np.ndarray | None = None
        self.resets = 0
        self.gaps = 0  # samples that did not follow the previous one by one period
        # The next update's gain and covariance computed ahead (prepare), with the inputs
        # they were made from.
        self._prepared: tuple[tuple[object, ...], tuple[Gain, Covariance] | Exception] | None
        self._prepared = None

    def _new_filter(self) -> RandomWalkUKF | UnscentedKalmanFilter:
        """The filter: :class:`RandomWalkUKF`, or filterpy's own (the reference)."""
        ukf: RandomWalkUKF | UnscentedKalmanFilter
        if self.vectorized:
            weights = MerweWeights(N_PARAMS, self.cfg.alpha, self.cfg.beta, self.cfg.kappa)
            ukf = RandomWalkUKF(weights, self._hx_all)
        else:
            from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter

            points = MerweScaledSigmaPoints(N_PARAMS, self.cfg.alpha, self.cfg.beta, self.cfg.kappa)
            ukf = UnscentedKalmanFilter(
                N_PARAMS, N_OBS, self.dt, self._hx_one, _random_walk, points
            )
        ukf.x = np.zeros(N_PARAMS)
        ukf.P = np.eye(N_PARAMS) * self.cfg.p0_w**2
        ukf.Q = np.eye(N_PARAMS) * self.cfg.q_w_per_step**2
        r = [self.cfg.r_velocity_mps] * 3 + [self.cfg.r_rate_radps] * 3
        ukf.R = np.diag(np.square(r))
        return ukf

    def _hx_all(self, w: np.ndarray, x: np.ndarray, thrust: np.ndarray) -> np.ndarray:
        return predict_outputs(w, x, thrust, self.p, self.dt)

    def _hx_one(self, w: np.ndarray, x: np.ndarray, thrust: np.ndarray) -> np.ndarray:
        from companion.fdd.model import predict_outputs_one

        return predict_outputs_one(w, x, thrust, self.p, self.dt)

    def commanded(self, pwm_sent: np.ndarray) -> None:
        """The PWM actually sent this period (after compensation and saturation)."""
        self._last_pwm = np.array(pwm_sent, copy=True)
        self._thrust_mean = self.lag.advance(pwm_sent, self.dt)

    def prepare(self) -> None:
        """Compute the next update's gain now (:meth:`RandomWalkUKF.predicted`): it needs the
        last sample and the PWM sent, not the next sample, so the companion does it while
        the plant steps, and the covariance after it (:func:`conditioned`). :meth:`step`
        uses them if nothing they were made from has changed (else it computes the update
        in full, with the same result); an error met here is raised there, where the
        update would have met it."""
        self._prepared = None
        if not isinstance(self.ukf, RandomWalkUKF) or self._prev_x is None:
            return
        if self._thrust_mean is None:
            return
        ahead: tuple[Gain, Covariance] | Exception
        try:
            gain = self.ukf.predicted(x=self._prev_x, thrust=self._thrust_mean)
            ahead = (gain, conditioned(gain.P))
        except (np.linalg.LinAlgError, FloatingPointError, ValueError, RuntimeWarning) as exc:
            ahead = exc
        self._prepared = (self._inputs(), ahead)

    def _inputs(self) -> tuple[object, ...]:
        """What a prepared gain was made from: the filter, and the values (not only the
        arrays: one changed in place must not pass) of its mean and covariance, the last
        sample and the thrust of the PWM sent."""
        prev, thrust = self._prev_x, self._thrust_mean
        return (
            self.ukf,
            self.ukf.x.tobytes(),
            self.ukf.P.tobytes(),
            None if prev is None else prev.tobytes(),
            None if thrust is None else thrust.tobytes(),
        )

    def _update(self, x: np.ndarray, prev_x: np.ndarray, thrust: np.ndarray) -> Covariance:
        """Predict and update, or correct with the gain prepared from the same inputs;
        returns the covariance to keep (:func:`conditioned`)."""
        prepared, self._prepared = self._prepared, None
        if prepared is not None and prepared[0] == self._inputs():
            if isinstance(prepared[1], Exception):
                raise prepared[1]
            assert isinstance(self.ukf, RandomWalkUKF)
            gain, cov = prepared[1]
            self.ukf.correct(gain, observation(x))
            return cov
        self.ukf.predict()
        self.ukf.update(observation(x), x=prev_x, thrust=thrust)
        return conditioned(self.ukf.P)

    def step(self, x: np.ndarray, gap_s: float | None = None) -> Estimate:
        """Predict and update with the state measured now; the model ran from the last one.

        ``gap_s`` is the time since the previous sample. One that does not follow it by one
        period (lost, late or repeated samples) is no evidence: the one-step model restarts
        from it, the motor lag carried over the gap with the last command held, as the
        plant holds it (:mod:`companion.fdd.evidence`).
        """
        reset = None
        if not np.isfinite(x).all():  # a corrupt sample: skip it, restart the one-step model
            self._prev_x = None
            return self._estimate(None)
        if gap_s is not None and abs(gap_s - self.dt) > 0.5 * self.dt:
            if gap_s > self.dt and self._last_pwm is not None:
                self.lag.advance(self._last_pwm, gap_s - self.dt)
            self.gaps += 1
            self._prev_x = np.array(x, copy=True)
            self._thrust_mean = None  # the next update waits for a period's own prediction
            return self._estimate(None)
        std = None
        if self._prev_x is not None and self._thrust_mean is not None:
            try:
                cov = self._update(x, self._prev_x, self._thrust_mean)
                self._condition(cov)
                std = cov.std
            except (np.linalg.LinAlgError, FloatingPointError, ValueError, RuntimeWarning) as exc:
                reset = f"{type(exc).__name__}: {exc}"[:120]
            if reset is None and not (np.isfinite(self.ukf.x).all() and cov.finite):
                reset = "non-finite estimate"
            if reset is not None:
                self.resets += 1
                self.ukf = self._new_filter()
                std = None
        self._prev_x = np.array(x, copy=True)
        return self._estimate(reset, std)

    def _estimate(self, reset: str | None, std: np.ndarray | None = None) -> Estimate:
        """The estimate now; ``std`` the filter's standard deviations if known already."""
        y = getattr(self.ukf, "y", None)
        S = getattr(self.ukf, "SI", None)
        nis = float(y @ S @ y) if y is not None and S is not None and reset is None else 0.0
        return Estimate(self.ukf.x.copy(), _std(self.ukf.P) if std is None else std, nis, reset)

    def _condition(self, cov: Covariance) -> None:
        """Keep w in its physical range [0, 1] (projection of the mean) and P symmetric
        (``cov``, :func:`conditioned`).

        Positive definiteness is checked by the Cholesky factorisation that draws the next
        sigma points: a failure there raises ``LinAlgError``, which resets the filter.
        """
        self.ukf.x = np.minimum(np.maximum(self.ukf.x, 0.0), 1.0)
        self.ukf.P = cov.P
