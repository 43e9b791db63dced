"""The general Section 3 path: relative degree, parameterisation, minimal t_f (24)/(29)/(30)."""

from math import radians, sqrt

import numpy as np
import pytest

from companion.errors import ConfigError
from companion.model import ModelParams
from companion.planning import quadrotor as q
from companion.planning.flat_lti import (
    Bounds,
    FlatLTI,
    min_final_time,
    parameterise,
    relative_degree,
)
from companion.planning.planner import plan_rest_to_rest
from companion.planning.quadrotor import Limits

P = ModelParams()
QUINTIC_ACC_PEAK = 10 / sqrt(3)  # max |s''| of 10t^3 - 15t^4 + 6t^5, at t = (3 -+ sqrt 3)/6
QUINTIC_VEL_PEAK = 15 / 8  # max s', at t = 1/2


def test_quadrotor_relative_degree_and_42() -> None:
    m = q.linear_model(P)
    sys = FlatLTI(m.A, m.B, m.Cf, m.Bg * P.gravity_mps2)
    assert relative_degree(sys) == (2, 4, 4, 2)
    par = parameterise(sys)
    g = P.gravity_mps2
    np.testing.assert_allclose(
        par.Lambda1,
        np.diag(
            [
                1 / P.mass_kg,
                g / P.inertia_pitch_kgm2,
                -g / P.inertia_roll_kgm2,
                1 / P.inertia_yaw_kgm2,
            ]
        ),
    )
    np.testing.assert_allclose(par.Lambda3, 0.0)  # pure integrator chains
    np.testing.assert_allclose(par.e_r, [-g, 0, 0, 0])  # the B_g g term of (39)


def test_double_integrator_by_hand() -> None:
    """m x'' = u, |u| <= U, quintic profile: u = m D s''(t/T)/T^2 so T = sqrt(m D 10/sqrt3 / U)."""
    mass, D, U = 2.0, 3.0, 1.5
    sys = FlatLTI(
        np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1 / mass]]), np.array([[1.0, 0.0]])
    )
    t = min_final_time(sys, Bounds(np.array([-U]), np.array([U])), np.array([0.0]), np.array([D]))
    assert t == pytest.approx(sqrt(mass * D * QUINTIC_ACC_PEAK / U), rel=1e-9)
    # A velocity bound (7) on the state: v = D s'/T, so T = 15 D / (8 V) when it binds.
    V = 0.5
    t_v = min_final_time(
        sys,
        Bounds(np.array([-100.0]), np.array([100.0]), {1: (-V, V)}),
        np.array([0.0]),
        np.array([D]),
    )
    assert t_v == pytest.approx(QUINTIC_VEL_PEAK * D / V, rel=1e-9)
    # A 50 % loss halves the usable input (30): T grows by sqrt 2.
    t_f = min_final_time(
        sys,
        Bounds(np.array([-U]), np.array([U]), gamma=np.array([0.5])),
        np.array([0.0]),
        np.array([D]),
    )
    assert t_f == pytest.approx(t * sqrt(2.0), rel=1e-9)


def test_coupled_two_input_system_by_hand() -> None:
    """x1'' = u1 + u2, x2'' = u1 - u2: u1 = (F1'' + F2'')/2, T = sqrt((D1 + D2) 10/sqrt3/(2U))."""
    A = np.zeros((4, 4))
    A[0, 1] = A[2, 3] = 1.0
    B = np.array([[0, 0], [1, 1], [0, 0], [1, -1.0]])
    Cf = np.array([[1.0, 0, 0, 0], [0, 0, 1.0, 0]])
    D1, D2, U = 1.0, 0.5, 2.0
    t = min_final_time(
        FlatLTI(A, B, Cf),
        Bounds(np.array([-U, -U]), np.array([U, U])),
        np.zeros(2),
        np.array([D1, D2]),
    )
    assert t == pytest.approx(sqrt((D1 + D2) * QUINTIC_ACC_PEAK / (2 * U)), rel=1e-9)


def test_missing_relative_degree_is_a_clear_error() -> None:
    A = np.zeros((4, 4))
    A[0, 1] = A[2, 3] = 1.0
    B = np.array([[0, 0], [1, 0], [0, 0], [2, 0.0]])  # both outputs driven by input 1 only
    Cf = np.array([[1.0, 0, 0, 0], [0, 0, 1.0, 0]])
    with pytest.raises(ConfigError, match="decoupling matrix has rank 1 < 2"):
        relative_degree(FlatLTI(A, B, Cf))
    with pytest.raises(ConfigError, match="never reached"):
        relative_degree(FlatLTI(np.zeros((2, 2)), np.array([[1.0], [0.0]]), np.array([[0.0, 1.0]])))


def test_general_path_on_the_quadrotor_matches_the_closed_form() -> None:
    sys = q.pwm_lti(P)  # (39) with motor PWM as inputs
    goal = np.array([-1.5, 0.4, 0.0])
    for limits in (
        Limits(radians(15), radians(15)),
        Limits(radians(80), radians(80), 0.9, (1, 0.7, 1, 1)),
    ):
        hi = limits.pwm_hi(P)
        bounds = Bounds(
            limits.pwm_lo(P),
            hi / limits.rho,
            {
                q.ITH: (-limits.theta_max_rad, limits.theta_max_rad),
                q.IPH: (-limits.phi_max_rad, limits.phi_max_rad),
            },
            rho=limits.rho,
        )
        F0, F1 = np.zeros(4), np.array([goal[2], goal[0], goal[1], 0.0])
        general = min_final_time(
            sys, bounds, F0 + np.array([0.5, 0, 0, 0]), F1 + np.array([0.5, 0, 0, 0])
        )
        closed = plan_rest_to_rest(P, np.zeros(3), goal, limits).certificate.t_f_s
        assert general == pytest.approx(closed, rel=1e-8)
