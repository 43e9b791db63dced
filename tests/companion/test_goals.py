"""Goals from a ground station: refused with the reason when they are not finite, below
the ground or outside the configured fence (``[mission] fence_ned_m``)."""

from __future__ import annotations

import math

import pytest

from companion import scenario
from companion.errors import ConfigError
from companion.events import EventKind
from companion.mission import Mission
from companion.model import ModelParams

FENCE = {"fence_ned_m": [[-3.0, 3.0], [-2.0, 2.0], [-2.5, 0.0]]}


def mission() -> Mission:
    spec = scenario.parse({"mission": FENCE}).mission
    return Mission(ModelParams(), spec)


@pytest.mark.parametrize(
    ("goal", "reason"),
    [
        ((math.nan, 0.0, -0.5), "non-finite position"),
        ((0.0, math.inf, -0.5), "non-finite position"),
        ((0.0, 0.0, 0.3), "below the ground"),
        ((3.5, 0.0, -0.5), "north 3.50 m is outside the fence [-3, 3]"),
        ((0.0, -2.1, -0.5), "east -2.10 m is outside the fence [-2, 2]"),
        ((0.0, 0.0, -2.6), "down -2.60 m is outside the fence [-2.5, 0]"),
    ],
)
def test_a_goal_outside_the_bounds_is_refused_with_the_reason(
    goal: tuple[float, float, float], reason: str
) -> None:
    m = mission()
    event = m.new_goal(1.0, goal)
    assert event.kind is EventKind.GOAL_REFUSED and reason in event.text
    assert list(m.goal_xyz) == [-1.5, 0.0, 0.5]  # the mission's own goal, unchanged


def test_a_goal_inside_the_fence_is_planned() -> None:
    assert mission().new_goal(1.0, (2.9, 1.9, -2.4)).kind is EventKind.GOAL_ACCEPTED


@pytest.mark.parametrize(
    "fence", [[[-1, 1], [-1, 1]], [[1, -1], [-1, 1], [-1, 0]], [[-1, 1], [-1, 1], [-1, "x"]]]
)
def test_a_bad_fence_is_one_line(fence: object) -> None:
    with pytest.raises(ConfigError, match=r"\[mission\] fence_ned_m must be three"):
        scenario.parse({"mission": {"fence_ned_m": fence}})
