"""The FDD's model: (36)-(37) with the motor lag, as the measurement map d = G(x, w) of (52).

The loss of effectiveness w_i is the parameter. The lag is linear, so for a constant w
the thrust is ``(1 - w_i)`` times the lag of the *commanded* PWM, which the companion
computes itself (:class:`MotorLag`). One control period ahead of the measured state
``x_k``, the model predicts the velocities and body rates the sensors will report at
``k+1``; those six numbers are the observation.
"""

from __future__ import annotations

from math import cos, exp, sin

import numpy as np

from companion.model import ModelParams
from companion.state import ANGLES

N_OBS = 6  # vx, vy, vz, theta', phi', psi' at k+1
I_VEL = (1, 3, 5)
I_RATE = (7, 9, 11)


class MotorLag:
    """Nominal (fault-free) thrust of each motor: a first-order lag of ``K u`` (SPEC 2.1)."""

    def __init__(self, p: ModelParams) -> None:
        self.p = p
        self.thrust_n = np.full(4, p.mass_kg * p.gravity_mps2 / 4.0)  # starts at hover

    def advance(self, pwm_norm: np.ndarray, dt_s: float) -> np.ndarray:
        """Hold ``pwm_norm`` for ``dt_s``; returns the mean thrust over the period and advances.
        (Plain floats, numpy's element-by-element operations in the same order.)"""
        k = self.p.thrust_gain_n
        wdt = self.p.motor_bandwidth_radps * dt_s
        a = exp(-wdt)
        targets = [k * float(u) for u in np.asarray(pwm_norm, dtype=float).tolist()]
        now = self.thrust_n.tolist()
        mean = [t + (f - t) * (1.0 - a) / wdt for t, f in zip(targets, now, strict=True)]
        self.thrust_n = np.array([t + (f - t) * a for t, f in zip(targets, now, strict=True)])
        return np.array(mean)


def predict_outputs(
    w: np.ndarray, x: np.ndarray, thrust_nom_n: np.ndarray, p: ModelParams, dt_s: float
) -> np.ndarray:
    """G(x, w) for every row of ``w`` at once: shapes (n, 4) -> (n, 6).

    Euler step of (36)-(37) from the measured state ``x`` (12, paper order) with motor
    thrusts ``(1 - w) * thrust_nom_n``. Plain floats row by row: for the UKF's 9 sigma
    points 2.6x faster than numpy's per-call overhead on columns of 9, and the same
    operations in the same order (bit-identical to the array form it replaced).
    """
    th, ph, ps = x[ANGLES].tolist()
    cph, sph, cth, sth, cps, sps = cos(ph), sin(ph), cos(th), sin(th), cos(ps), sin(ps)
    m, g = p.mass_kg, p.gravity_mps2
    tilt_x = cph * sth * cps + sph * sps  # (36): the thrust's share along x, y
    tilt_y = cph * sth * sps - sph * cps
    vx, vy, vz, q, r, s = x[[*I_VEL, *I_RATE]].tolist()
    t1, t2, t3, t4 = np.asarray(thrust_nom_n, dtype=float).tolist()
    dt_arm, dt_yaw = dt_s * p.arm_length_m, dt_s * p.yaw_gain_m
    i_pitch, i_roll, i_yaw = p.inertia_pitch_kgm2, p.inertia_roll_kgm2, p.inertia_yaw_kgm2
    rows = []
    for w1, w2, w3, w4 in np.atleast_2d(w).tolist():
        f1, f2, f3, f4 = (1.0 - w1) * t1, (1.0 - w2) * t2, (1.0 - w3) * t3, (1.0 - w4) * t4
        uz = f1 + f2 + f3 + f4
        dt_uz = dt_s * uz
        rows.append(
            (
                vx + dt_uz * tilt_x / m,
                vy + dt_uz * tilt_y / m,
                vz + dt_s * (uz * cph * cth / m - g),
                q + dt_arm * (f1 - f2) / i_pitch,
                r + dt_arm * (f3 - f4) / i_roll,
                s + dt_yaw * (f1 + f2 - f3 - f4) / i_yaw,
            )
        )
    return np.array(rows).reshape(-1, N_OBS)


def predict_outputs_one(
    w: np.ndarray, x: np.ndarray, thrust_nom_n: np.ndarray, p: ModelParams, dt_s: float
) -> np.ndarray:
    """The same map for one parameter vector, written plainly: the reference for tests."""
    F = [(1.0 - w[i]) * thrust_nom_n[i] for i in range(4)]
    uz = sum(F)
    th, ph, ps = x[ANGLES]
    acc = (
        uz * (cos(ph) * sin(th) * cos(ps) + sin(ph) * sin(ps)) / p.mass_kg,
        uz * (cos(ph) * sin(th) * sin(ps) - sin(ph) * cos(ps)) / p.mass_kg,
        uz * cos(ph) * cos(th) / p.mass_kg - p.gravity_mps2,
    )
    ang = (
        p.arm_length_m * (F[0] - F[1]) / p.inertia_pitch_kgm2,
        p.arm_length_m * (F[2] - F[3]) / p.inertia_roll_kgm2,
        p.yaw_gain_m * (F[0] + F[1] - F[2] - F[3]) / p.inertia_yaw_kgm2,
    )
    vel = [x[i] + dt_s * a for i, a in zip(I_VEL, acc, strict=True)]
    rates = [x[i] + dt_s * a for i, a in zip(I_RATE, ang, strict=True)]
    return np.array(vel + rates)


def observation(x: np.ndarray) -> np.ndarray:
    """What the sensors report of the predicted quantities: velocities and body rates."""
    return x[[*I_VEL, *I_RATE]]
