"""The next move planned beside the loop in real time (Mission.plan_next_beside): the
mission's move while it is pending, a route's next leg while the one before is flown. The
moves flown are those the loop would have planned, bit for bit, and the periods they
start in no longer plan them."""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import Future
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from companion import scenario as cs
from companion.core import CompanionCore
from companion.errors import InfeasibleError
from companion.frames import ned_to_xyz
from companion.mission import Mission
from companion.planning.planner import Plan, plan_rest_to_rest
from companion.state import state_vector
from sitl import scenario as ss
from sitl.plant import Plant
from tests.companion.test_search_beside import PAPER_LAB, HeldSearches

SATURATING = PAPER_LAB.with_name("saturating.toml")  # its fault (4 s) before its move (5 s)
ROUTE_NED_M = ((-1.5, 0.8, -0.7), (-0.5, 0.8, -0.5), (-0.5, -0.5, -0.6))


class CountingSearches(HeldSearches):
    def __init__(self) -> None:
        super().__init__()
        self.moves = 0  # the moves handed beside the loop

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future[Any]:
        self.moves += fn is plan_rest_to_rest
        return super().submit(fn, *args, **kwargs)


def core_for(path: Path, held: HeldSearches, route: tuple[Any, ...] = ()) -> CompanionCore:
    sc = cs.load(path)
    return CompanionCore(
        replace(sc, mission=replace(sc.mission, waypoints_ned_m=route)), searches=held
    )


def fly_beside(
    path: Path, core: CompanionCore, held: HeldSearches, until_s: float
) -> tuple[list[Any], list[str]]:
    """The plant of ``path`` under ``core``, the session's order: step, then prepare (after
    the send), then whatever was handed beside the loop comes back before the next period."""
    plant = Plant(ss.load(path), np.random.default_rng(1))
    pwm, texts = [], []
    while plant.t_s < until_s - 1e-9:
        m = plant.measure()
        t = round(plant.t_s, 3)
        out = core.step(t, state_vector(m.pos_xyz_m, m.vel_xyz_mps, m.euler_rad, m.rates_radps))
        pwm.append(tuple(out.pwm_us))
        texts.extend(f"{e.t_s:.3f} {e.text}" for e in out.events)
        core.prepare()
        held.finish()
        plant.step(tuple(float(u) for u in out.pwm_norm))  # type: ignore[arg-type]
    return pwm, texts


@pytest.mark.parametrize(
    ("path", "route", "until_s", "moves"),
    [
        (PAPER_LAB, ROUTE_NED_M, 22.0, [f"plan (mission item {k})" for k in range(3)]),
        (SATURATING, (), 6.0, ["plan (mission)"]),
    ],
)
def test_the_moves_after_a_fault_are_planned_beside_the_loop_and_fly_as_in_it(
    monkeypatch: pytest.MonkeyPatch,
    path: Path,
    route: tuple[Any, ...],
    until_s: float,
    moves: list[str],
) -> None:
    in_loop: list[float] = []  # when a move was planned in its period
    real = Mission._plan_from_reference

    def spied(self: Mission, t_s: float, goal: np.ndarray) -> Plan:
        in_loop.append(t_s)
        return real(self, t_s, goal)

    monkeypatch.setattr(Mission, "_plan_from_reference", spied)
    held = CountingSearches()
    flown = fly_beside(path, core_for(path, held, route), held, until_s)
    beside_in_loop = list(in_loop)
    in_loop.clear()
    held_too = HeldSearches()
    alone = core_for(path, held_too, route)
    monkeypatch.setattr(alone.mission, "plan_next_beside", lambda submit: None)
    assert fly_beside(path, alone, held_too, until_s) == flown  # every command and event

    started = [t.split(" ", 1) for t in flown[1] if t.split(" ", 1)[1].startswith("plan (")]
    assert not {float(t) for t, _ in started} & set(beside_in_loop)  # none planned here
    diagnosed = next(float(t.split()[0]) for t in flown[1] if "fault diagnosed" in t)
    after = [(float(t), text) for t, text in started if float(t) > diagnosed]  # under (30)
    assert [text.split(":")[0] for _, text in after] == moves
    assert {t for t, _ in after} <= set(in_loop)  # planned in their periods there
    assert held.moves > len(moves)  # asked again when the diagnosis changed the bounds


def hovering_route(held: HeldSearches) -> Mission:
    m = core_for(PAPER_LAB, held, ROUTE_NED_M).mission
    m.pending = False  # the move to the goal is flown: the route's first leg is next
    return m


def test_a_leg_is_taken_only_if_in_and_planned_from_what_it_starts_from() -> None:
    held = HeldSearches()
    m = hovering_route(held)
    goal = np.array(ned_to_xyz(*ROUTE_NED_M[0]))
    m.plan_next_beside(held.submit)
    m.plan_next_beside(held.submit)  # nothing changed: asked once
    assert len(held.waiting) == 1
    held.finish()
    taken = m._planned_beside(40.0, goal)
    alone = plan_rest_to_rest(m.params, m.reference_at(40.0)[0], goal, m.limits(), 40.0)
    assert taken is not None and taken.trajectory.t0_s == 40.0
    assert np.array_equal(taken.trajectory.coeffs, alone.trajectory.coeffs)
    assert taken.certificate == alone.certificate
    m.revision += 1  # (as a flown leg would) asked again
    m.plan_next_beside(held.submit)
    assert m._planned_beside(40.0, goal) is None  # not in yet: the period plans it
    held.finish()
    m.revision += 1
    m.plan_next_beside(held.submit)
    held.finish()
    assert m._planned_beside(40.0, np.array(ned_to_xyz(*ROUTE_NED_M[1]))) is None  # another goal


def test_a_planned_beside_under_bounds_since_changed_is_not_taken() -> None:
    held = HeldSearches()
    m = hovering_route(held)
    goal = np.array(ned_to_xyz(*ROUTE_NED_M[0]))
    m.plan_next_beside(held.submit)
    held.finish()
    m.gamma = (1.0, 0.7, 1.0, 1.0)  # a diagnosis in between
    assert m._planned_beside(40.0, goal) is None
    m.plan_next_beside(held.submit)  # asked again, under (30)
    held.finish()
    taken = m._planned_beside(40.0, goal)
    assert taken is not None and taken.certificate.binding.startswith("motor")


def test_a_leg_the_planner_cannot_fly_is_refused_as_in_the_loop() -> None:
    held = HeldSearches()
    m = hovering_route(held)
    m.gamma = (1.0, 0.05, 1.0, 1.0)  # too little left of motor 2 to hover on
    m.plan_next_beside(held.submit)
    held.finish()
    with pytest.raises(InfeasibleError):
        m._planned_beside(40.0, np.array(ned_to_xyz(*ROUTE_NED_M[0])))
