"""Re-planning from a moving state: continuity, exact bounds between grid points, optimality."""

from math import radians

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.polynomial import polynomial as Pn

from companion.errors import InfeasibleError, UnflyableStartError
from companion.model import ModelParams
from companion.planning.extrema import extrema, extrema_reference
from companion.planning.planner import REPLAN_XTOL_S, plan_from_state, violation
from companion.planning.profile import boundary_coeffs
from companion.planning.quadrotor import Limits, expected_signals

P = ModelParams()
GOAL = np.array([-1.5, 0.0, 0.5])


def moving_state(vx: float, ax: float, jx: float, sx: float, vy: float) -> np.ndarray:
    d = np.zeros((5, 3))
    d[0] = [-0.4, 0.1, 0.5]
    d[1] = [vx, vy, 0.0]
    d[2] = [ax, 0.0, 0.0]
    d[3] = [jx, 0.0, 0.0]
    d[4] = [sx, 0.0, 0.0]
    return d


@settings(max_examples=60, deadline=None)
@given(
    vx=st.floats(-0.8, 0.3),
    ax=st.floats(-1.0, 1.0),
    jx=st.floats(-2.0, 2.0),
    sx=st.floats(-5.0, 5.0),
    vy=st.floats(-0.3, 0.3),
    loss=st.floats(0.0, 0.35),
)
def test_moving_state_plan(vx, ax, jx, sx, vy, loss) -> None:
    limits = Limits(radians(15), radians(15), 1.0, (1.0, 1.0 - loss, 1.0, 1.0))
    start = moving_state(vx, ax, jx, sx, vy)
    try:
        plan = plan_from_state(P, 3.0, start, GOAL, limits)
    except InfeasibleError as exc:
        assert "already" in str(exc) or "no duration" in str(exc)
        return
    traj = plan.trajectory
    # Joins the current state continuously, position to snap, and ends at rest on the goal.
    np.testing.assert_allclose(traj.derivs(3.0), start, atol=1e-9)
    end = np.zeros((5, 3))
    end[0] = GOAL
    np.testing.assert_allclose(traj.derivs(traj.t_end_s), end, atol=1e-7)
    # Never violates its bounds between the points the planner looked at.
    sig = expected_signals(P, traj.coeffs, traj.duration_s)
    tau = np.linspace(0.0, 1.0, 20001)
    pwm = Pn.polyval(tau, sig.pwm.T)
    assert np.all(pwm <= limits.pwm_hi(P)[:, None] + 1e-12)
    assert np.all(pwm >= limits.pwm_lo(P)[:, None] - 1e-12)
    assert np.max(np.abs(Pn.polyval(tau, sig.theta))) <= limits.theta_max_rad + 1e-12
    assert np.max(np.abs(Pn.polyval(tau, sig.phi))) <= limits.phi_max_rad + 1e-12
    # And is minimal: a plan shorter by twice the tolerance breaks a bound.
    shorter = traj.duration_s - 2 * REPLAN_XTOL_S
    assert violation(P, limits, boundary_coeffs(start, end, shorter), shorter) > 0.0


def test_start_beyond_the_bound_is_refused_with_the_reason() -> None:
    start = moving_state(0.0, 3.0, 0.0, 0.0, 0.0)  # 3 m/s^2 forward: pitch 17.8 deg
    with pytest.raises(InfeasibleError, match="acceleration already exceeds"):
        plan_from_state(P, 0.0, start, GOAL, Limits(radians(15), radians(15)))
    start = moving_state(0.0, 0.0, 0.0, 150.0, 0.0)  # a large snap: motor 1 far above hover
    # The start alone breaks a PWM bound: the type says so (the core levels the vehicle).
    with pytest.raises(UnflyableStartError, match="motor 1, outside its bounds"):
        plan_from_state(P, 0.0, start, GOAL, Limits(radians(15), radians(15), 1.0, (0.7, 1, 1, 1)))


@settings(max_examples=200, deadline=None)
@given(
    st.lists(
        st.one_of(st.just(0.0), st.floats(1e-3, 10), st.floats(-10, -1e-3)), min_size=8, max_size=8
    ),
    st.integers(0, 7),
)
def test_batched_extrema_match_the_reference(coeffs, zero_from) -> None:
    c = np.array(coeffs)
    c[zero_from + 1 :] = 0.0  # lower effective degrees too
    rows = np.vstack([c, -c, np.zeros(8), c * 1e-6])
    a, b = extrema(rows), extrema_reference(rows)
    np.testing.assert_allclose(a.max_value, b.max_value, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(a.min_value, b.min_value, rtol=1e-9, atol=1e-12)
