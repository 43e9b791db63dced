"""The quadrotor's closed forms (A.1)-(A.9), (B.2)-(B.5), (51): the paper, and a numeric oracle."""

from math import radians, sqrt

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.polynomial import Polynomial

from companion.errors import InfeasibleError
from companion.model import ModelParams
from companion.planning import quadrotor as q
from companion.planning.numeric import numeric_min_final_time
from companion.planning.planner import plan_rest_to_rest
from companion.planning.profile import rest_to_rest
from companion.planning.quadrotor import Limits

P = ModelParams()
ORIGIN = np.zeros(3)
PAPER_GOAL = np.array([-1.5, 0.0, 0.0])  # F2(t_f) = -1.5 m


def test_a1_is_the_rest_to_rest_degree_9_profile() -> None:
    s = rest_to_rest(4)
    np.testing.assert_allclose(s.coef, [0, 0, 0, 0, 0, 126, -420, 540, -315, 70], atol=1e-9)
    for k in range(1, 5):
        assert abs(s.deriv(k)(0.0)) < 1e-9 and abs(s.deriv(k)(1.0)) < 1e-9
    assert s(1.0) == pytest.approx(1.0)


def test_extrema_times_a5_a6_b2_and_constant_b3() -> None:
    s = Polynomial([0, 0, 0, 0, 0, 126, -420, 540, -315, 70])
    pwm_roots = np.sort(s.deriv(5).roots().real)
    np.testing.assert_allclose(pwm_roots, sorted(q.TAU_A5 + q.TAU_A6), atol=1e-12)
    angle_roots = [r for r in s.deriv(3).roots().real if 1e-6 < r < 1 - 1e-6]
    np.testing.assert_allclose(sorted(angle_roots), q.TAU_B2, atol=1e-9)
    assert pytest.approx(1215 * sqrt(7) / 343) == q.C_B3
    assert abs(s.deriv(2)(q.TAU_B2[0])) == pytest.approx(q.C_B3, rel=1e-12)
    assert max(abs(s.deriv(2)(np.linspace(0, 1, 100001)))) == pytest.approx(q.C_B3, rel=1e-9)


def test_paper_numbers() -> None:
    angle = plan_rest_to_rest(P, ORIGIN, PAPER_GOAL, Limits(radians(15), radians(15)))
    assert angle.certificate.t_f_s == pytest.approx(2.340, abs=5e-4)
    assert angle.certificate.binding == "pitch"
    assert angle.certificate.peak_pitch_deg == pytest.approx(15.0, abs=1e-9)
    assert angle.certificate.peak_pitch_t_s == pytest.approx(q.TAU_B2[1] * 2.33960, abs=1e-4)
    rho = plan_rest_to_rest(P, ORIGIN, PAPER_GOAL, Limits(radians(15), radians(15), rho=0.8))
    assert rho.certificate.t_f_s == pytest.approx(2.616, abs=5e-4)
    pwm_only = plan_rest_to_rest(P, ORIGIN, PAPER_GOAL, Limits(radians(89), radians(89)))
    assert pwm_only.certificate.t_f_s == pytest.approx(1.291, abs=5e-4)
    assert pwm_only.certificate.binding in ("motor 1 upper", "motor 2 upper")
    assert max(pwm_only.certificate.peak_pwm) == pytest.approx(0.05, abs=1e-12)


def test_every_candidate_of_a9_and_51() -> None:
    cands = q.closed_form_candidates(
        P, np.array([-1.5, 0.7, 0.0]), Limits(radians(15), radians(15))
    )
    names = {c.constraint for c in cands}
    assert {f"motor {i} {b}" for i in range(1, 5) for b in ("upper", "lower")} <= names
    assert {"pitch", "roll"} <= names
    assert len(cands) == 4 * 4 + 2  # every extremum of every motor bounds one side, plus angles


def test_loss_that_cannot_hold_hover_is_infeasible() -> None:
    with pytest.raises(InfeasibleError, match=r"motor 2 .* cannot hold hover"):
        plan_rest_to_rest(
            P, ORIGIN, PAPER_GOAL, Limits(radians(15), radians(15), gamma=(1, 0.55, 1, 1))
        )


def test_linear_model_matches_41_42() -> None:
    m = q.linear_model(P)
    assert m.A.shape == (12, 12) and m.B.shape == (12, 4)
    # Chains: x'' = g theta, theta'' = u_theta / J1, y'' = -g phi, z'' = u_z/m - g.
    assert m.A[q.IVX, q.ITH] == P.gravity_mps2 and m.A[q.IVY, q.IPH] == -P.gravity_mps2
    assert m.B[q.IVZ, 0] == 1 / P.mass_kg and m.Bg[q.IVZ] == -1.0
    derivs = np.zeros((5, 3))
    derivs[2] = [0.4, -0.3, 0.2]
    derivs[3] = [0.1, 0.2, 0.0]
    derivs[4] = [2.0, -1.0, 0.0]
    x = q.reference_state(P, derivs)
    assert x[q.ITH] == pytest.approx(0.4 / P.gravity_mps2)  # (41)
    assert x[q.IPH] == pytest.approx(0.3 / P.gravity_mps2)
    u = q.feedforward_wrench(P, derivs)
    np.testing.assert_allclose(
        u,
        [
            P.mass_kg * (0.2 + P.gravity_mps2),
            P.inertia_pitch_kgm2 * 2.0 / P.gravity_mps2,
            P.inertia_roll_kgm2 / P.gravity_mps2,
            0.0,
        ],
    )  # (42)
    np.testing.assert_allclose(q.unmixer(P) @ q.mixer(P), np.eye(4), atol=1e-12)


moves = st.tuples(st.floats(-3, 3), st.floats(-3, 3), st.floats(-1.5, 1.5)).filter(
    lambda v: max(abs(c) for c in v) > 0.05
)


@settings(max_examples=40, deadline=None)
@given(
    move=moves,
    theta=st.floats(5, 60),
    phi=st.floats(5, 60),
    rho=st.floats(0.6, 1.0),
    motor=st.integers(0, 3),
    loss=st.floats(0.0, 0.4),
)
def test_closed_form_agrees_with_numeric(move, theta, phi, rho, motor, loss) -> None:
    gamma = [1.0] * 4
    gamma[motor] = 1.0 - loss
    limits = Limits(radians(theta), radians(phi), rho, tuple(gamma))  # type: ignore[arg-type]
    goal = np.array(move)
    try:
        ours = plan_rest_to_rest(P, ORIGIN, goal, limits).certificate.t_f_s
    except InfeasibleError:
        with pytest.raises(InfeasibleError):
            numeric_min_final_time(P, ORIGIN, goal, limits)
        return
    assert numeric_min_final_time(P, ORIGIN, goal, limits) == pytest.approx(ours, rel=1e-6)
