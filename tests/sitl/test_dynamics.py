"""Physics: hover equilibrium, (36)-(37) against an independent transcription, motor lag."""

from math import exp

import numpy as np
import pytest

from sitl import dynamics
from sitl.params import VehicleParams

P = VehicleParams()


def paper_model(s: np.ndarray, u: np.ndarray, gamma: np.ndarray, p: VehicleParams) -> np.ndarray:
    """(36), (37) and the motor lag transcribed independently from the paper, in numpy."""
    _x, _y, _z, vx, vy, vz, th, ph, ps, dth, dph, dps = s[:12]
    F = s[12:]
    uz = F.sum()
    uth = p.arm_length_m * (F[0] - F[1])
    uph = p.arm_length_m * (F[2] - F[3])
    ups = p.yaw_gain_m * (F[0] + F[1] - F[2] - F[3])
    m = p.mass_kg
    acc = np.array(
        [
            uz * (np.cos(ph) * np.sin(th) * np.cos(ps) + np.sin(ph) * np.sin(ps)) / m,
            uz * (np.cos(ph) * np.sin(th) * np.sin(ps) - np.sin(ph) * np.cos(ps)) / m,
            uz * np.cos(ph) * np.cos(th) / m - p.gravity_mps2,
        ]
    )
    ang = np.array(
        [uth / p.inertia_pitch_kgm2, uph / p.inertia_roll_kgm2, ups / p.inertia_yaw_kgm2]
    )
    dF = p.motor_bandwidth_radps * (p.thrust_gain_n * gamma * u - F)
    return np.concatenate([[vx, vy, vz], acc, [dth, dph, dps], ang, dF])


def test_hover_pwm_is_mg_over_4k() -> None:
    assert P.hover_pwm_norm == pytest.approx(1.4 * 9.81 / (4 * 120))
    assert P.hover_pwm_norm == pytest.approx(0.02861, abs=5e-6)


def test_hover_is_an_equilibrium() -> None:
    s = dynamics.hover_state(P, 0.3, -0.2, 0.5)
    h = P.hover_pwm_norm
    d = dynamics.derivative(s, (h, h, h, h), (1.0, 1.0, 1.0, 1.0), P)
    np.testing.assert_allclose(d, 0.0, atol=1e-12)
    for _ in range(2000):  # 10 s
        s = dynamics.rk4_step(s, (h, h, h, h), (1.0, 1.0, 1.0, 1.0), P, P.control_period_s)
    np.testing.assert_allclose(s[:12], [0.3, -0.2, 0.5] + [0.0] * 9, atol=1e-9)


@pytest.mark.parametrize("scale", [0.01, 0.3])
def test_derivative_matches_paper_model(scale: float) -> None:
    rng = np.random.default_rng(7)
    for _ in range(200):
        s = rng.normal(size=16) * scale
        s[12:] = 3.4 + rng.normal(size=4)
        u = rng.uniform(0.0, 0.05, size=4)
        g = rng.uniform(0.5, 1.0, size=4)
        ours = dynamics.derivative(tuple(s), tuple(u), tuple(g), P)
        np.testing.assert_allclose(ours, paper_model(s, u, g, P), rtol=1e-12, atol=1e-12)


def test_rk4_converges_at_fourth_order() -> None:
    s0 = dynamics.hover_state(P, 0.0, 0.0, 0.5)
    u = (0.03, 0.028, 0.029, 0.0285)
    g = (1.0, 0.7, 1.0, 1.0)

    def run(n: int) -> np.ndarray:
        s = s0
        for _ in range(n):
            s = dynamics.rk4_step(s, u, g, P, 0.2 / n)
        return np.array(s)

    e1 = np.abs(run(10) - run(400)).max()
    e2 = np.abs(run(20) - run(400)).max()
    assert e1 / e2 == pytest.approx(16.0, rel=0.25)


def test_motor_lag_time_constant() -> None:
    s = dynamics.hover_state(P, 0.0, 0.0, 0.5)._replace(
        thrust1_n=0.0, thrust2_n=0.0, thrust3_n=0.0, thrust4_n=0.0
    )
    u = (0.04, 0.04, 0.04, 0.04)
    final = P.thrust_gain_n * 0.04
    tau_steps = round(1.0 / P.motor_bandwidth_radps / 1e-4)
    for _ in range(tau_steps):
        s = dynamics.rk4_step(s, u, (1.0,) * 4, P, 1e-4)
    t = tau_steps * 1e-4
    assert s.thrust1_n / final == pytest.approx(1.0 - exp(-P.motor_bandwidth_radps * t), abs=1e-9)
    assert s.thrust1_n / final == pytest.approx(1.0 - exp(-1.0), abs=2e-3)


def test_loss_of_effectiveness_scales_steady_thrust() -> None:
    s = dynamics.hover_state(P, 0.0, 0.0, 0.5)
    h = P.hover_pwm_norm
    d = dynamics.derivative(s, (h, h, h, h), (1.0, 0.7, 1.0, 1.0), P)
    # Motor 2 lags toward 70 % of its hover thrust; the others stay put.
    assert d[13] == pytest.approx(P.motor_bandwidth_radps * (0.7 - 1.0) * s.thrust2_n)
    assert d[12] == d[14] == d[15] == 0.0


def test_ground_stops_a_fall() -> None:
    s = dynamics.hover_state(P, 0.0, 0.0, 0.01)
    for _ in range(200):
        s, on_ground = dynamics.apply_ground(
            dynamics.rk4_step(s, (0.0,) * 4, (1.0,) * 4, P, P.control_period_s), s
        )
    assert on_ground
    assert s.z_m == 0.0
    assert s.vz_mps == 0.0
    # Tilted on the ground with the motors running below lift-off: it does not slide.
    s = s._replace(theta_rad=0.4)
    x0 = s.x_m
    for _ in range(400):
        s, on_ground = dynamics.apply_ground(
            dynamics.rk4_step(s, (0.02,) * 4, (1.0,) * 4, P, P.control_period_s), s
        )
    assert on_ground and s.x_m == x0
