"""The decision module: (28) with the feedback on the remaining reference, continue or re-plan."""

import dataclasses
import itertools
from math import radians

import numpy as np
import pytest

from companion.control import LqrWeights, design, forecast_feedback
from companion.decision import (
    ReplanConfig,
    Situation,
    StopKind,
    Strategy,
    check_with_feedback,
    decide,
    holds,
    remaining,
)
from companion.model import ModelParams
from companion.planning.planner import plan_rest_to_rest
from companion.planning.quadrotor import Limits, reserve_share
from companion.planning.trajectory import Trajectory
from companion.state import N_STATES
from companion.stopping import StoppingReference

P = ModelParams()
GAINS = design(P, LqrWeights())
START, GOAL = np.array([0.0, 0.0, 0.5]), np.array([-1.5, 0.0, 0.5])
POST_GAMMA = (1.0, 0.7, 1.0, 1.0)


def situation(traj: Trajectory, t_r: float, err: np.ndarray | None = None) -> Situation:
    """At t_r on ``traj``; the vehicle is ``err`` off the reference (zero by default)."""
    err = np.zeros(N_STATES) if err is None else err
    now = traj.derivs(t_r)
    measured = now.copy()
    measured[0] += err[[0, 2, 4]]
    measured[1] += err[[1, 3, 5]]
    horizon = max(traj.t_end_s - t_r, 0.0) + 2.0
    fc = forecast_feedback(P, GAINS, err, np.zeros(4), horizon, 0.01)
    return Situation(t_r, measured, now, traj, traj.derivs_many, fc)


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
    post = Limits(radians(15), radians(15), 1.0, POST_GAMMA)
    dec = decide(P, ReplanConfig(), situation(traj, 6.0), GOAL, post)
    assert not dec.replan and holds(dec.certificate)
    assert dec.certificate.peak_pwm[1] < 0.035


def test_the_check_counts_the_reserve_and_the_feedback() -> None:
    """The same remaining reference: on the nose it holds; with a reserve, or with the
    vehicle 10 cm behind (the feedback then needs room), motor 2's margin shrinks."""
    limits = Limits(radians(15), radians(15))
    traj = plan_rest_to_rest(P, START, GOAL, limits, 5.0).trajectory
    post = Limits(radians(15), radians(15), 1.0, POST_GAMMA)
    clean = check_with_feedback(P, situation(traj, 6.0), post)
    reserved = reserve_share(P, post, 0.03)
    with_reserve = check_with_feedback(P, situation(traj, 6.0), reserved)
    err = np.zeros(N_STATES)
    err[0] = 0.1  # x ahead of the vehicle's direction of travel: it is behind
    behind = check_with_feedback(P, situation(traj, 6.0, err), post)
    m2 = "motor 2 upper"
    assert reserved.pwm_reserve[1] == pytest.approx(0.03 * 0.7 * 0.05)
    assert with_reserve.pwm_reserve == reserved.pwm_reserve  # stated in the certificate
    assert with_reserve.margins[m2] == pytest.approx(clean.margins[m2] - 0.00105, abs=1e-9)
    assert behind.feedback is not None and behind.feedback.position_error_m == pytest.approx(0.1)
    assert max(behind.feedback.peak_feedback_pwm) > 1e-3
    assert behind.margins[m2] < clean.margins[m2] - 1e-4
    assert clean.feedback is not None and max(clean.feedback.peak_feedback_pwm) == 0.0


def test_reserve_never_takes_hover_away() -> None:
    heavy = ModelParams(mass_kg=1.6)  # hover 0.0327; 30 % loss leaves 0.035
    lim = reserve_share(heavy, Limits(radians(15), radians(15), 1.0, POST_GAMMA), 0.5)
    top = 0.7 * 0.05
    assert lim.pwm_reserve[1] == pytest.approx(0.5 * (top - heavy.hover_pwm_norm))
    assert lim.pwm_hi(heavy)[1] > heavy.hover_pwm_norm


@pytest.mark.parametrize("strategy", [Strategy.AUTO, Strategy.DIRECT, Strategy.PAPER])
def test_fast_move_is_replanned_from_the_measured_state(strategy: Strategy) -> None:
    limits = Limits(radians(35), radians(35), 0.9)
    traj = plan_rest_to_rest(P, START, GOAL, limits, 5.0).trajectory
    post = Limits(radians(35), radians(35), 0.9, POST_GAMMA)
    t_r = 5.1
    err = np.zeros(N_STATES)
    err[0], err[1] = 0.02, 0.05
    sit = situation(traj, t_r, err)
    dec = decide(P, ReplanConfig(strategy, 1.0, 2.0), sit, GOAL, post)
    assert dec.replan and "motor 2 upper" in dec.reason
    assert dec.from_measured
    assert min(dec.certificate.margins.values()) >= 0.0  # the new plan respects (30)
    if strategy is not Strategy.AUTO:
        assert dec.strategy is strategy
    first = dec.segments[0].reference
    np.testing.assert_allclose(first.derivs(t_r)[:2], sit.measured[:2], atol=1e-9)
    if dec.strategy is Strategy.PAPER:
        stop, plan = dec.segments
        assert isinstance(stop.reference, Trajectory)
        assert plan.t0_s == pytest.approx(stop.reference.t_end_s + 2.0)
        np.testing.assert_allclose(plan.reference.derivs(plan.t0_s)[0], stop.reference.goal_xyz)
    np.testing.assert_allclose(dec.segments[-1].reference.derivs(1e3)[0], GOAL, atol=1e-7)


def test_the_papers_damped_stop_is_still_selectable() -> None:
    limits = Limits(radians(35), radians(35), 0.9)
    traj = plan_rest_to_rest(P, START, GOAL, limits, 5.0).trajectory
    post = Limits(radians(35), radians(35), 0.9, POST_GAMMA)
    cfg = ReplanConfig(Strategy.PAPER, 1.0, 2.0, stop=StopKind.DAMPED)
    dec = decide(P, cfg, situation(traj, 5.3), GOAL, post)
    stop, plan = dec.segments
    assert isinstance(stop.reference, StoppingReference) and not dec.from_measured
    assert plan.t0_s == pytest.approx(5.3 + 5.0 + 2.0)
    np.testing.assert_allclose(plan.reference.derivs(plan.t0_s)[0], stop.reference.rest_xyz)


def test_auto_takes_the_earlier_arrival() -> None:
    limits = Limits(radians(35), radians(35), 0.9)
    traj = plan_rest_to_rest(P, START, GOAL, limits, 5.0).trajectory
    post = Limits(radians(35), radians(35), 0.9, POST_GAMMA)
    sit = situation(traj, 5.1)
    arrivals = {
        s: decide(P, ReplanConfig(s), sit, GOAL, post).arrival_s
        for s in (Strategy.DIRECT, Strategy.PAPER)
    }
    auto = decide(P, ReplanConfig(Strategy.AUTO), sit, GOAL, post)
    assert auto.arrival_s == min(arrivals.values())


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


def test_forecast_matches_the_controller_stepped_on_the_linear_model() -> None:
    """The forecast against the controller itself: LqrController's own law and integrators,
    Euler-stepped on (39) at 0.1 ms, with the feed-forward cancelling the reference."""
    from companion.control import LqrController
    from companion.planning.quadrotor import linear_model

    err = np.zeros(N_STATES)
    err[[0, 4, 6, 1, 10]] = (0.05, -0.03, 0.02, 0.1, 0.2)
    xi = np.array([0.01, -0.02, 0.0, 0.03])
    fc = forecast_feedback(P, GAINS, err, xi, 1.0, 0.01)
    m = linear_model(P)
    ctl = LqrController(P, GAINS, xi.copy())
    e, dt, out = err.copy(), 1e-4, []
    zero = np.zeros(N_STATES)
    for k in range(10001):
        terms = ctl.nominal(e, zero, np.zeros(4))
        if k % 100 == 0:
            out.append(terms.pwm_nom)
        e = e + dt * (m.A @ e + m.B @ terms.wrench_fb)
        ctl.integrate(e, zero, False, dt)
    np.testing.assert_allclose(fc.pwm, np.array(out), atol=2e-5)
    assert np.abs(fc.pwm).max() > 1e-3  # the check is not between two zeros


def test_forecast_matches_a_python_control_simulation() -> None:
    """The forecast's closed loop against python-control's own simulation of the LQR loop
    on (39) with integrators (an independent construction of the same system)."""
    import control

    from companion.planning.quadrotor import linear_model, unmixer

    err = np.zeros(N_STATES)
    err[[0, 4, 6, 1]] = (0.05, -0.03, 0.02, 0.1)
    xi = np.array([0.01, -0.02, 0.0, 0.0])
    fc = forecast_feedback(P, GAINS, err, xi, 3.0, 0.01)
    m = linear_model(P)
    K = np.hstack([GAINS.K_x, GAINS.K_i])
    A = np.block([[m.A, np.zeros((12, 4))], [m.Cf, np.zeros((4, 4))]])
    B = np.vstack([m.B, np.zeros((4, 4))])
    loop = control.ss(A - B @ K, np.zeros((16, 1)), -unmixer(P) @ K, np.zeros((4, 1)))
    t = np.arange(fc.pwm.shape[0]) * 0.01
    sim = control.initial_response(loop, t, np.concatenate([err, xi]))
    np.testing.assert_allclose(fc.pwm, np.asarray(sim.outputs).T, atol=1e-9)
    assert fc.position_error_m == pytest.approx(np.hypot(0.05, 0.03))


def test_references_sampled_at_many_times_match_one_at_a_time() -> None:
    from companion.mission import Mission
    from companion.scenario import MissionSpec

    traj = plan_rest_to_rest(P, START, GOAL, Limits(radians(15), radians(15)), 5.0).trajectory
    stop = StoppingReference(2.0, np.array([1.0, 0.0, 0.5]), np.array([-0.6, 0.2, 0.0]), 0.8)
    times = np.linspace(0.0, 9.0, 61)
    for ref in (traj, stop):
        np.testing.assert_allclose(
            ref.derivs_many(times), np.array([ref.derivs(t) for t in times]), atol=1e-12
        )
    mission = Mission(P, MissionSpec())
    mission.reference(5.0)  # the move starts
    mission.replace_from(6.0, (dataclasses.replace(mission.segments[-1], t0_s=6.5),))
    many = mission.reference_many(times)
    np.testing.assert_allclose(many, np.array([mission.reference_at(t) for t in times]))


def test_the_move_waits_for_a_recovery_reference_to_come_to_rest() -> None:
    """A re-plan after a fault in hover may still be moving at start_at_s; the move then
    starts when it has come to rest (it used to be refused from the moving state)."""
    from companion.decision import Segment
    from companion.mission import Mission
    from companion.scenario import MissionSpec

    mission = Mission(P, MissionSpec(start_at_s=5.0))
    hover = mission.start_xyz
    back = plan_rest_to_rest(
        P, hover + np.array([0.2, 0.0, -0.05]), hover, Limits(radians(15), radians(15)), 4.5
    )
    mission.replace_from(4.5, (Segment(4.5, back.trajectory),))
    _, events = mission.reference(5.0)
    assert mission.pending and not events
    _, events = mission.reference(back.trajectory.t_end_s + 0.005)
    assert not mission.pending and [e.kind.value for e in events] == ["plan"]
    np.testing.assert_allclose(mission.plan.trajectory.start_xyz, hover, atol=1e-12)
