"""The baseline controller (SPEC 3.2): LQR with integral action on the linear model (38)/(39).

Designed once with python-control's ``lqr(..., integral_action=C_f)``: the integrators
act on the flat outputs' tracking errors (z, x, y, psi). The law tracks the flat
reference states (43) around the flat feed-forward (44)::

    u_nom = u_ff - K_x (x - x_ref) - K_i xi,      xi' = C_f (x - x_ref)

and maps the wrench to PWM by inverting (37). Saturated motors freeze the integrators
(conditional integration), which is the anti-windup.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import expm

from companion.lqr_weights import N_INTEGRATORS, LqrWeights
from companion.model import ModelParams
from companion.planning.quadrotor import linear_model, unmixer
from companion.state import ANGLES, N_STATES, POSITION, VELOCITY

Z_INTEGRATOR, YAW_INTEGRATOR = 0, 3  # the integrators follow the flat outputs (41): z, x, y, psi
THRUST, YAW_TORQUE = 0, 3  # the wrench is (u_z, u_theta, u_phi, u_psi)


@dataclass(frozen=True)
class LqrGains:
    K_x: np.ndarray  # (4, 12)
    K_i: np.ndarray  # (4, 4)
    Cf: np.ndarray  # (4, 12)


def design(p: ModelParams, weights: LqrWeights) -> LqrGains:
    """LQR with integral action on (39), by python-control (design once, never in the loop).

    python-control is imported here, not with the module: its import (scipy.signal,
    matplotlib) is 0.4 s of a companion's start-up, and a design read back from the
    cache keyed by :func:`design_key` (``cli/design_cache.py``) needs none of it."""
    import control

    A, B, Cf, Q, R = design_inputs(p, weights)
    sys = control.ss(A, B, np.eye(N_STATES), np.zeros((N_STATES, 4)))
    K, _, _ = control.lqr(sys, Q, R, integral_action=Cf)
    return gains_from(p, np.asarray(K))


def design_inputs(
    p: ModelParams, weights: LqrWeights
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """What :func:`design` hands python-control: A, B, C_f of (39), Q and R."""
    m = linear_model(p)
    Q = np.diag(np.concatenate([weights.q_state, weights.q_integral]))
    return m.A, m.B, m.Cf, Q, np.diag(weights.r_wrench)


def gains_from(p: ModelParams, K: np.ndarray) -> LqrGains:
    """The law's gains from the (4, 16) LQR gain on (x, xi)."""
    if K.shape != (4, N_STATES + N_INTEGRATORS):
        raise ValueError(f"an LQR gain is (4, {N_STATES + N_INTEGRATORS}), got {K.shape}")
    return LqrGains(K[:, :N_STATES].copy(), K[:, N_STATES:].copy(), linear_model(p).Cf)


def design_key(p: ModelParams, weights: LqrWeights) -> str:
    """A hash of what :func:`design` hands python-control: another model or weight is
    another key (the cache adds how it designs: this module's source, the solvers)."""
    h = hashlib.sha256()
    for a in design_inputs(p, weights):
        h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
        h.update(repr(a.shape).encode())
    return h.hexdigest()[:16]


@dataclass(frozen=True)
class ControlTerms:
    """One step of the baseline law, kept for the recorder."""

    wrench_ff: np.ndarray
    wrench_fb: np.ndarray
    pwm_nom: np.ndarray  # unsaturated, before any fault compensation
    integrator: np.ndarray


@dataclass
class LqrController:
    """The discrete-time shell of the law: integrator state and anti-windup."""

    params: ModelParams
    gains: LqrGains
    xi: np.ndarray = field(default_factory=lambda: np.zeros(N_INTEGRATORS))

    def nominal(self, x: np.ndarray, x_ref: np.ndarray, wrench_ff: np.ndarray) -> ControlTerms:
        """u_nom in PWM (unsaturated) from state, reference state and feed-forward wrench."""
        err = x - x_ref
        fb = -self.gains.K_x @ err - self.gains.K_i @ self.xi
        pwm = unmixer(self.params) @ (wrench_ff + fb)
        return ControlTerms(wrench_ff, fb, pwm, self.xi.copy())

    def retarget(
        self, x: np.ndarray, x_ref: np.ndarray, wrench_ff: np.ndarray, wrench: np.ndarray
    ) -> None:
        """Bumpless transfer: set the integrators so that the law outputs ``wrench`` now.

        ``K_i`` is square and invertible (one integrator per flat output), so any wrench
        can be matched exactly at one instant; the proportional terms then act as before.
        """
        err = x - x_ref
        self.xi = np.linalg.solve(self.gains.K_i, wrench_ff - self.gains.K_x @ err - wrench)

    def integrate(
        self,
        x: np.ndarray,
        x_ref: np.ndarray,
        saturated: bool,
        dt_s: float,
        yaw_given_up: float = 0.0,
        thrust_given_up: float = 0.0,
    ) -> None:
        """Advance the integrators one period, unless a motor is saturated (anti-windup).

        ``yaw_given_up``: the yaw torque the allocation did not deliver (N m, demanded
        minus sent; 0 if none). The yaw integrator then holds if its step would ask for
        more of it, and unwinds freely otherwise. ``thrust_given_up`` (N, >= 0): the same
        for the thrust and the height integrator (the others integrate on: holding them
        all would keep what they held when the vehicle was turned another way, a bias
        that the heading frame then points elsewhere)."""
        if not saturated:
            step = dt_s * (self.gains.Cf @ (x - x_ref))
            more = -(self.gains.K_i @ step)
            if more[YAW_TORQUE] * yaw_given_up > 0.0:
                step[YAW_INTEGRATOR] = 0.0
            if more[THRUST] * thrust_given_up > 0.0:
                step[Z_INTEGRATOR] = 0.0
            self.xi = self.xi + step


@dataclass(frozen=True)
class FeedbackForecast:
    """The feedback the law will still add from now on, if the loop behaves as designed.

    ``pwm`` (n, 4) is the effective PWM of the feedback wrench at ``k * dt_s`` from now.
    """

    dt_s: float
    pwm: np.ndarray
    position_error_m: float
    velocity_error_mps: float
    attitude_error_deg: float


@dataclass(frozen=True)
class FeedbackAsk:
    """A forecast to make where it is used (:func:`forecast_feedback`'s arguments but the
    model): the decision at t_r makes it, so in real time it is made beside the control
    loop with the rest of the decision, not in t_r's own period (0.6-0.7 ms of the
    period's 1.3 ms in-process; docs/BENCHMARKS.md, issue 13's twenty-first session)."""

    gains: LqrGains
    err: np.ndarray
    xi: np.ndarray
    horizon_s: float
    dt_s: float

    def made(self, p: ModelParams) -> FeedbackForecast:
        return forecast_feedback(p, self.gains, self.err, self.xi, self.horizon_s, self.dt_s)


def forecast_feedback(
    p: ModelParams,
    gains: LqrGains,
    err: np.ndarray,
    xi: np.ndarray,
    horizon_s: float,
    dt_s: float,
) -> FeedbackForecast:
    """Predict the feedback from the tracking error ``err = x - x_ref`` and the integrators.

    Along a flat reference with its feed-forward (44), the error of the linear model (39)
    obeys ``e' = (A - B K_x) e - B K_i xi``, ``xi' = C_f e``: the closed loop decays from
    where it is now, and the feedback wrench is ``-K_x e - K_i xi`` all the way (mapped to
    PWM by the inverse of (37)). The motor lag the design leaves out is for the reserve.
    """
    m = linear_model(p)
    K = np.hstack([gains.K_x, gains.K_i])
    A_cl = np.block([[m.A, np.zeros((N_STATES, N_INTEGRATORS))], [gains.Cf, np.zeros((4, 4))]])
    A_cl[:N_STATES] -= m.B @ K
    step = expm(A_cl * dt_s)
    n = max(round(horizon_s / dt_s), 1) + 1
    z = np.empty((n, N_STATES + N_INTEGRATORS))
    z[0] = np.concatenate([err, xi])
    for k in range(1, n):
        z[k] = step @ z[k - 1]
    pwm = (z @ -K.T) @ unmixer(p).T
    return FeedbackForecast(
        dt_s,
        pwm,
        float(np.linalg.norm(err[POSITION])),
        float(np.linalg.norm(err[VELOCITY])),
        float(np.degrees(np.max(np.abs(err[ANGLES])))),
    )
