"""The mission's move planned ahead (once the command before it is out): the period the
move starts in takes that plan only if it would plan the same one itself."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from companion import mission as mission_mod
from companion import scenario
from companion.mission import Mission
from companion.planning.planner import Plan

PAPER_LAB = Path(__file__).resolve().parents[2] / "scenarios" / "paper-lab.toml"
START_S = 5.0  # paper-lab's start_at_s


def new_mission() -> Mission:
    sc = scenario.load(PAPER_LAB)
    return Mission(sc.model, sc.mission, sc.replan.pwm_reserve)


@pytest.fixture
def plans_made(monkeypatch: pytest.MonkeyPatch) -> list[float]:
    """The start time of every rest-to-rest plan the mission makes."""
    made: list[float] = []
    plan = mission_mod.plan_rest_to_rest

    def counted(*args: Any) -> Plan:
        made.append(args[4])
        return plan(*args)

    monkeypatch.setattr(mission_mod, "plan_rest_to_rest", counted)
    return made


def same_plan(a: Plan, b: Plan) -> bool:
    ta, tb = a.trajectory, b.trajectory
    return (
        ta.t0_s == tb.t0_s
        and ta.duration_s == tb.duration_s
        and np.array_equal(ta.coeffs, tb.coeffs)
        and a.certificate == b.certificate
    )


def test_the_move_planned_ahead_is_the_plan_its_period_would_make(plans_made: list[float]) -> None:
    fresh = new_mission()
    _, events = fresh.reference(START_S)
    assert fresh.plan is not None and plans_made == [START_S]
    ahead = new_mission()
    ahead.plan_ahead(START_S - 0.005)  # too early: the move does not start by then
    assert plans_made == [START_S]
    ahead.plan_ahead(START_S + 0.0025)  # as the companion asks in the period before
    assert plans_made == [START_S, START_S + 0.0025]
    _, events_ahead = ahead.reference(START_S)
    assert plans_made == [START_S, START_S + 0.0025]  # taken, not made again
    assert ahead.plan is not None and same_plan(ahead.plan, fresh.plan)
    assert ahead.plan.trajectory.t0_s == START_S
    assert [e.text for e in events_ahead] == [e.text for e in events]


def test_a_move_planned_ahead_under_other_bounds_is_planned_again(
    plans_made: list[float],
) -> None:
    """A fault diagnosed in between (the move then planned under (30)): planned again."""
    gamma = (1.0, 0.7, 1.0, 1.0)
    fresh = new_mission()
    fresh.gamma = gamma
    fresh.reference(START_S)
    m = new_mission()
    m.plan_ahead(START_S + 0.0025)
    m.gamma = gamma
    m.reference(START_S)
    assert plans_made == [START_S, START_S + 0.0025, START_S]
    assert m.plan is not None and fresh.plan is not None and same_plan(m.plan, fresh.plan)
    assert m.plan.certificate.gamma == gamma
