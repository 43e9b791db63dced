"""Level first (companion/recovery.py): the reference it flies, when it counts as level,
and the decision that sends a flight there."""

from dataclasses import replace
from math import radians

import numpy as np
import pytest

from companion.control import LqrWeights, design, forecast_feedback
from companion.decision import Situation, decide
from companion.errors import InfeasibleError, UnflyableStartError
from companion.heading import to_heading_frame
from companion.model import ModelParams
from companion.planning.planner import plan_rest_to_rest
from companion.planning.quadrotor import (
    Limits,
    feedforward_wrench,
    reference_state,
    reserve_share,
    rho_for_hover,
)
from companion.recovery import (
    LEVEL_RAD,
    LEVEL_RATE_RADPS,
    LEVEL_STEP_RAD,
    MIN_S,
    SINK_MPS,
    Recovery,
)
from companion.replan_config import ReplanConfig
from companion.state import IDPH, IDTH, IPH, IPS, ITH, IVZ, IX, IY, IZ, N_STATES, VELOCITY

P = ModelParams()


def tilted(pitch_deg: float = 38.0) -> np.ndarray:
    """A vehicle fallen behind its reference: moving, sinking, pitched and rolled."""
    x = np.zeros(N_STATES)
    x[IX], x[IY], x[IZ] = -0.14, 0.01, 0.44
    x[VELOCITY] = (-1.16, 0.06, -0.39)
    x[ITH], x[IDTH], x[IPH] = radians(-pitch_deg), radians(-60.0), radians(2.0)
    return x


def test_the_reference_follows_the_vehicle_at_the_held_height() -> None:
    rec = Recovery(5.0, 0.5)
    x = tilted()
    d = rec.reference(x, P.gravity_mps2)
    np.testing.assert_array_equal(d[0], [x[IX], x[IY], 0.5])
    np.testing.assert_array_equal(d[1], [x[VELOCITY][0], x[VELOCITY][1], 0.0])
    assert not d[3:].any()  # no jerk or snap: the reference asks no rotation of its own
    xr = reference_state(P, d)
    assert xr[IX] == x[IX] and xr[IZ] == 0.5
    # Pitched 38 deg, the reference is pitched 18: 20 deg (LEVEL_STEP_RAD) towards level.
    assert xr[ITH] == pytest.approx(x[ITH] + LEVEL_STEP_RAD)
    assert xr[IPH] == 0.0  # rolled 2 deg, within the step: level
    np.testing.assert_allclose(feedforward_wrench(P, d)[1:], 0.0, atol=1e-12)  # no torque


def test_the_references_tilt_is_the_vehicles_in_its_heading_frame() -> None:
    """Turned 120 deg (the levelling gives up yaw), the tilt the reference asks is still
    the vehicle's pitch and roll brought towards level, in the frame the LQR works in."""
    x = tilted(-30.0)
    x[IPH], x[IPS] = radians(25.0), radians(120.0)
    d = Recovery(5.0, 0.5).reference(x, P.gravity_mps2)
    _, dh = to_heading_frame(x, d)
    xr = reference_state(P, dh)
    assert xr[ITH] == pytest.approx(x[ITH] - LEVEL_STEP_RAD)
    assert xr[IPH] == pytest.approx(x[IPH] - LEVEL_STEP_RAD)
    level = tilted(10.0)  # within the step of level: a level reference
    assert not Recovery(5.0, 0.5).reference(level, P.gravity_mps2)[2].any()


def test_level_needs_attitude_rates_no_sinking_and_time() -> None:
    rec = Recovery(5.0, 0.5)
    x = np.zeros(N_STATES)
    x[IZ] = 0.3
    assert rec.level(5.0 + 1.5 * MIN_S, x)
    assert not rec.level(5.0 + 0.5 * MIN_S, x)
    for i, bad in (
        (ITH, 1.01 * LEVEL_RAD),
        (IPH, -1.01 * LEVEL_RAD),
        (IDTH, 1.01 * LEVEL_RATE_RADPS),
        (IDPH, -1.01 * LEVEL_RATE_RADPS),
        (IVZ, -1.01 * SINK_MPS),
    ):
        y = x.copy()
        y[i] = bad
        assert not rec.level(6.0, y), i


def test_the_papers_stop_starts_at_the_held_height() -> None:
    p0, v0 = Recovery(5.0, 0.5).stop_from(tilted())
    np.testing.assert_array_equal(p0, [-0.14, 0.01, 0.5])
    np.testing.assert_array_equal(v0, [-1.16, 0.06, 0.0])


def situation(x: np.ndarray, t_r: float, limits: Limits) -> Situation:
    """At t_r in the middle of a 30 deg move, the vehicle in state ``x`` (paper frame)."""
    traj = plan_rest_to_rest(P, np.array([0.0, 0.0, 0.5]), GOAL, limits, 5.0).trajectory
    g = P.gravity_mps2
    measured = np.zeros((5, 3))
    measured[0], measured[1] = x[[IX, IY, IZ]], x[VELOCITY]
    measured[2, 0], measured[3, 0] = g * x[ITH], g * x[IDTH]
    measured[2, 1] = -g * x[IPH]
    err = np.zeros(N_STATES)
    fc = forecast_feedback(P, design(P, LqrWeights()), err, np.zeros(4), 3.0, 0.01)
    return Situation(t_r, measured, traj.derivs(t_r), traj, traj.derivs_many, fc)


GOAL = np.array([-1.5, 0.0, 0.5])


def test_a_start_that_breaks_the_damaged_motors_bound_asks_for_levelling() -> None:
    """Pitched 38 deg and pitching on: the start alone needs more of motor 1 (40 % lost)
    than it has, so no re-plan can start there, and the error says so by its type."""
    nominal = Limits(radians(30), radians(30), 0.9)
    damaged = replace(nominal, gamma=(0.6, 1.0, 1.0, 1.0))
    cfg = ReplanConfig()
    post = replace(  # as the mission makes them (Mission.limits), with the yaw-last shift
        reserve_share(P, rho_for_hover(P, damaged), cfg.pwm_reserve),
        tilt=True,
        yaw_shift_max=cfg.yaw_shift_share * P.pwm_max_norm,
    )
    with pytest.raises(UnflyableStartError, match="current state already needs PWM"):
        decide(P, cfg, situation(tilted(), 5.485, nominal), GOAL, post)
    # Level, the same vehicle is no such case: whatever the decision, not that error.
    level = tilted(0.0)
    level[IDTH] = 0.0
    try:
        decide(P, cfg, situation(level, 5.485, nominal), GOAL, post)
    except InfeasibleError as exc:
        assert not isinstance(exc, UnflyableStartError), exc


def test_without_the_heading_frame_the_tilt_is_not_turned() -> None:
    """With the paper's allocation the LQR takes psi = 0: the reference's tilt is the
    vehicle's pitch and roll as they are, whatever the yaw."""
    x = tilted()
    x[IPS] = radians(90.0)
    xr = reference_state(P, Recovery(5.0, 0.5).reference(x, P.gravity_mps2, turned=False))
    assert xr[ITH] == pytest.approx(x[ITH] + LEVEL_STEP_RAD) and xr[IPH] == 0.0
