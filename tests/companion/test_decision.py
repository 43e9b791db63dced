"""The decision module: (28) on the remaining reference, continue or re-plan two ways."""

import itertools
from math import radians

import numpy as np
import pytest

from companion.decision import ReplanConfig, Strategy, decide, holds, remaining
from companion.model import ModelParams
from companion.planning.planner import plan_rest_to_rest
from companion.planning.quadrotor import Limits
from companion.stopping import StoppingReference

P = ModelParams()
START, GOAL = np.array([0.0, 0.0, 0.5]), np.array([-1.5, 0.0, 0.5])


def test_remaining_is_the_same_curve() -> None:
    traj = plan_rest_to_rest(P, START, GOAL, Limits(radians(15), radians(15)), 5.0).trajectory
    rest = remaining(traj, 6.0)
    assert rest.t0_s == 6.0 and rest.t_end_s == pytest.approx(traj.t_end_s)
    for t in np.linspace(6.0, traj.t_end_s, 7):
        np.testing.assert_allclose(rest.derivs(t), traj.derivs(t), atol=1e-9)
    after = remaining(traj, 100.0)
    assert after.duration_s == 0.0
    np.testing.assert_allclose(after.derivs(100.0)[0], GOAL)


def test_paper_move_continues_after_30_percent_on_motor_2() -> None:
    limits = Limits(radians(15), radians(15))
    traj = plan_rest_to_rest(P, START, GOAL, limits, 5.0).trajectory
    post = Limits(radians(15), radians(15), 1.0, (1.0, 0.7, 1.0, 1.0))
    dec = decide(P, ReplanConfig(), traj, 6.0, (traj.derivs(6.0),), GOAL, post)
    assert not dec.replan and holds(dec.certificate)
    assert dec.certificate.peak_pwm[1] < 0.035


@pytest.mark.parametrize("strategy", [Strategy.AUTO, Strategy.DIRECT, Strategy.PAPER])
def test_fast_move_is_replanned(strategy: Strategy) -> None:
    limits = Limits(radians(35), radians(35), 0.9)
    traj = plan_rest_to_rest(P, START, GOAL, limits, 5.0).trajectory
    post = Limits(radians(35), radians(35), 0.9, (1.0, 0.7, 1.0, 1.0))
    # From an aggressive moving state the direct plan is often infeasible (the start's snap
    # already needs more than motor 2 has left); just after the start it is not.
    t_r = 5.3 if strategy is Strategy.PAPER else 5.02
    dec = decide(P, ReplanConfig(strategy, 1.0, 2.0), traj, t_r, (traj.derivs(t_r),), GOAL, post)
    assert dec.replan and "motor 2 upper" in dec.reason
    assert min(dec.certificate.margins.values()) >= 0.0  # the new plan respects (30)
    assert dec.strategy is (Strategy.DIRECT if strategy is Strategy.AUTO else strategy)
    first = dec.segments[0]
    np.testing.assert_allclose(first.reference.derivs(t_r)[:2], traj.derivs(t_r)[:2], atol=1e-9)
    if dec.strategy is Strategy.PAPER:
        stop, plan = dec.segments
        assert isinstance(stop.reference, StoppingReference)
        assert plan.t0_s == pytest.approx(t_r + 5.0 + 2.0)
        np.testing.assert_allclose(plan.reference.derivs(plan.t0_s)[0], stop.reference.rest_xyz)
    np.testing.assert_allclose(dec.segments[-1].reference.derivs(1e3)[0], GOAL, atol=1e-7)


def test_auto_takes_the_earlier_arrival() -> None:
    limits = Limits(radians(35), radians(35), 0.9)
    traj = plan_rest_to_rest(P, START, GOAL, limits, 5.0).trajectory
    post = Limits(radians(35), radians(35), 0.9, (1.0, 0.7, 1.0, 1.0))
    now = (traj.derivs(5.02),)
    arrivals = {
        s: decide(P, ReplanConfig(s), traj, 5.02, now, GOAL, post).arrival_s
        for s in (Strategy.DIRECT, Strategy.PAPER)
    }
    auto = decide(P, ReplanConfig(Strategy.AUTO), traj, 5.02, now, GOAL, post)
    assert auto.arrival_s == min(arrivals.values())
    # Where the direct plan is infeasible, auto falls back to the paper's way.
    late = decide(P, ReplanConfig(Strategy.AUTO), traj, 5.3, (traj.derivs(5.3),), GOAL, post)
    assert late.strategy is Strategy.PAPER


def test_stopping_reference() -> None:
    stop = StoppingReference(2.0, np.array([1.0, 0.0, 0.5]), np.array([-0.6, 0.2, 0.0]), 0.8)
    d0 = stop.derivs(2.0)
    np.testing.assert_allclose(d0[0], [1.0, 0.0, 0.5])
    np.testing.assert_allclose(d0[1], [-0.6, 0.2, 0.0])
    speeds = [abs(stop.derivs(t)[1, 0]) for t in np.linspace(2.0, 12.0, 50)]
    assert all(a >= b for a, b in itertools.pairwise(speeds))  # never reverses
    np.testing.assert_allclose(stop.derivs(60.0)[0], stop.rest_xyz, atol=1e-9)
    np.testing.assert_allclose(stop.rest_xyz, [1.0 - 0.6 / 0.8, 0.2 / 0.8, 0.5])
    # Critically damped second order: r'' + 2 w r' + w^2 (r - c) = 0 along the curve.
    d = stop.derivs(3.3)
    np.testing.assert_allclose(
        d[2] + 2 * 0.8 * d[1] + 0.8**2 * (d[0] - stop.rest_xyz), 0.0, atol=1e-12
    )
