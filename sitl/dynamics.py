"""Nonlinear Qball-X4 dynamics (36) with the lift/torque map (37) and motor lag.

Pure functions on plain tuples of floats: at 200 Hz a numpy array per RK4 stage
costs ~9x more than float arithmetic (docs/BENCHMARKS.md).

State order (paper frame: x forward, y left, z up; angles theta pitch, phi roll,
psi yaw as in (36))::

    x, y, z, vx, vy, vz, theta, phi, psi, theta_dot, phi_dot, psi_dot, F1, F2, F3, F4

``F_i`` is motor i's thrust in newtons, the output of a first-order lag of
bandwidth omega driven by ``K * gamma_i * u_i`` (SPEC 2.1).
"""

from __future__ import annotations

from collections.abc import Sequence
from math import cos, sin
from typing import NamedTuple

from sitl.params import VehicleParams


class PlantState(NamedTuple):
    """True vehicle state in the paper's frame (metres, m/s, radians, rad/s, newtons)."""

    x_m: float
    y_m: float
    z_m: float
    vx_mps: float
    vy_mps: float
    vz_mps: float
    theta_rad: float
    phi_rad: float
    psi_rad: float
    theta_dot_radps: float
    phi_dot_radps: float
    psi_dot_radps: float
    thrust1_n: float
    thrust2_n: float
    thrust3_n: float
    thrust4_n: float


Quad = tuple[float, float, float, float]


def hover_state(params: VehicleParams, x_m: float, y_m: float, z_m: float) -> PlantState:
    """Level hover at a position with every motor already at hover thrust ``mg/4``."""
    f = params.mass_kg * params.gravity_mps2 / 4.0
    return PlantState(x_m, y_m, z_m, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, f, f, f, f)


def wrench(params: VehicleParams, f1: float, f2: float, f3: float, f4: float) -> Quad:
    """Lift and torques (u_z, u_theta, u_phi, u_psi) from motor thrusts, (37)."""
    L = params.arm_length_m
    return (
        f1 + f2 + f3 + f4,
        L * (f1 - f2),
        L * (f3 - f4),
        params.yaw_gain_m * (f1 + f2 - f3 - f4),
    )


def derivative(
    s: Sequence[float], pwm_norm: Quad, gamma: Quad, params: VehicleParams
) -> tuple[float, ...]:
    """Time derivative of the state under (36), (37) and the motor lag.

    Parameters
    ----------
    s : the 16-element state (see module docstring).
    pwm_norm : commanded normalised PWM per motor, already in [0, pwm_max].
    gamma : remaining effectiveness ``1 - w_i`` per motor.
    """
    (_, _, _, vx, vy, vz, th, ph, ps, dth, dph, dps, f1, f2, f3, f4) = s
    m = params.mass_kg
    u_z, u_th, u_ph, u_ps = wrench(params, f1, f2, f3, f4)
    cph, sph, cth, sth, cps, sps = cos(ph), sin(ph), cos(th), sin(th), cos(ps), sin(ps)
    w = params.motor_bandwidth_radps
    k = params.thrust_gain_n
    return (
        vx,
        vy,
        vz,
        u_z * (cph * sth * cps + sph * sps) / m,
        u_z * (cph * sth * sps - sph * cps) / m,
        u_z * cph * cth / m - params.gravity_mps2,
        dth,
        dph,
        dps,
        u_th / params.inertia_pitch_kgm2,
        u_ph / params.inertia_roll_kgm2,
        u_ps / params.inertia_yaw_kgm2,
        w * (k * gamma[0] * pwm_norm[0] - f1),
        w * (k * gamma[1] * pwm_norm[1] - f2),
        w * (k * gamma[2] * pwm_norm[2] - f3),
        w * (k * gamma[3] * pwm_norm[3] - f4),
    )


def rk4_step(
    s: PlantState, pwm_norm: Quad, gamma: Quad, params: VehicleParams, dt_s: float
) -> PlantState:
    """One classical fourth-order Runge-Kutta step of length ``dt_s`` (zero-order-hold input)."""
    h2 = 0.5 * dt_s  # (list comprehensions: 2 us a step less than tuples of generators)
    k1 = derivative(s, pwm_norm, gamma, params)
    k2 = derivative([a + h2 * b for a, b in zip(s, k1, strict=True)], pwm_norm, gamma, params)
    k3 = derivative([a + h2 * b for a, b in zip(s, k2, strict=True)], pwm_norm, gamma, params)
    k4 = derivative([a + dt_s * b for a, b in zip(s, k3, strict=True)], pwm_norm, gamma, params)
    h6 = dt_s / 6.0
    return PlantState._make(
        [
            a + h6 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
            for a, b1, b2, b3, b4 in zip(s, k1, k2, k3, k4, strict=True)
        ]
    )


def apply_ground(s: PlantState, before: PlantState) -> tuple[PlantState, bool]:
    """Keep the vehicle on or above the ground plane z = 0; returns (state, on_ground).

    Touching the ground stops the vehicle's translation and rotation: a resting vehicle
    keeps the horizontal position it had (``before``, the state at the start of the step)
    instead of sliding under its own tilted thrust. A skid model, enough for a fall after
    a failsafe motor cut or a crash.
    """
    if s.z_m > 0.0 or (s.z_m == 0.0 and s.vz_mps > 0.0):
        return s, False
    if s.vz_mps > 0.0:  # on the ground and climbing away: lift-off
        return s._replace(z_m=0.0), False
    return (
        s._replace(
            x_m=before.x_m if before.z_m <= 0.0 else s.x_m,
            y_m=before.y_m if before.z_m <= 0.0 else s.y_m,
            z_m=0.0,
            vx_mps=0.0,
            vy_mps=0.0,
            vz_mps=0.0,
            theta_dot_radps=0.0,
            phi_dot_radps=0.0,
            psi_dot_radps=0.0,
        ),
        True,
    )
