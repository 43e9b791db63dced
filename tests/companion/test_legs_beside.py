"""A route's next leg planned beside the loop in real time (Mission.plan_leg_beside): the
legs flown are those the loop would have planned, bit for bit, and the periods that reach
a leg after a fault no longer plan it."""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import Future
from dataclasses import replace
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

ROUTE_NED_M = ((-1.5, 0.8, -0.7), (-0.5, 0.8, -0.5), (-0.5, -0.5, -0.6))


class CountingSearches(HeldSearches):
    def __init__(self) -> None:
        super().__init__()
        self.legs = 0  # the legs handed beside the loop

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future[Any]:
        self.legs += fn is plan_rest_to_rest
        return super().submit(fn, *args, **kwargs)


def route_core(held: HeldSearches) -> CompanionCore:
    sc = cs.load(PAPER_LAB)
    return CompanionCore(
        replace(sc, mission=replace(sc.mission, waypoints_ned_m=ROUTE_NED_M)), searches=held
    )


def fly_route(
    core: CompanionCore, held: HeldSearches, until_s: float
) -> tuple[list[Any], list[str]]:
    """paper-lab's plant under ``core``, the session's order: step, then prepare (after the
    send), then whatever was handed beside the loop comes back before the next period."""
    plant = Plant(ss.load(PAPER_LAB), np.random.default_rng(1))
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


def test_the_legs_after_a_fault_are_planned_beside_the_loop_and_fly_as_in_it(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    in_loop: list[float] = []  # when a leg was planned in its period
    real = Mission._plan_from_reference

    def spied(self: Mission, t_s: float, goal: np.ndarray) -> Plan:
        in_loop.append(t_s)
        return real(self, t_s, goal)

    monkeypatch.setattr(Mission, "_plan_from_reference", spied)
    held = CountingSearches()
    beside = route_core(held)
    flown = fly_route(beside, held, 22.0)

    legs_in_loop = list(in_loop)
    in_loop.clear()
    held_too = HeldSearches()
    alone = route_core(held_too)
    monkeypatch.setattr(alone.mission, "plan_leg_beside", lambda submit: None)
    assert fly_route(alone, held_too, 22.0) == flown  # every command and event the same

    legs = [t for t in (s.split(" ", 1) for s in flown[1]) if "plan (mission item" in t[1]]
    assert [t[1].split(")")[0] for t in legs] == [f"plan (mission item {k}" for k in range(3)]
    times = {float(t[0]) for t in legs}
    assert times <= set(in_loop)  # planned in their periods there
    assert not times & set(legs_in_loop)  # and not here
    diagnosed = next(float(t.split()[0]) for t in flown[1] if "fault diagnosed" in t)
    assert min(times) > diagnosed  # each under (30)
    assert held.legs >= 3  # asked again when the t_r re-plan changed the first leg's start


def hovering_route(held: HeldSearches) -> Mission:
    m = route_core(held).mission
    m.pending = False  # the move to the goal is flown: the route's first leg is next
    return m


def test_a_leg_is_taken_only_if_in_and_planned_from_what_it_starts_from() -> None:
    held = HeldSearches()
    m = hovering_route(held)
    goal = np.array(ned_to_xyz(*ROUTE_NED_M[0]))
    m.plan_leg_beside(held.submit)
    m.plan_leg_beside(held.submit)  # nothing changed: asked once
    assert len(held.waiting) == 1
    held.finish()
    taken = m._leg_planned(40.0, goal)
    alone = plan_rest_to_rest(m.params, m.reference_at(40.0)[0], goal, m.limits(), 40.0)
    assert taken is not None and taken.trajectory.t0_s == 40.0
    assert np.array_equal(taken.trajectory.coeffs, alone.trajectory.coeffs)
    assert taken.certificate == alone.certificate
    m.revision += 1  # (as a flown leg would) asked again
    m.plan_leg_beside(held.submit)
    assert m._leg_planned(40.0, goal) is None  # not in yet: the period plans it
    held.finish()
    m.revision += 1
    m.plan_leg_beside(held.submit)
    held.finish()
    assert m._leg_planned(40.0, np.array(ned_to_xyz(*ROUTE_NED_M[1]))) is None  # another goal


def test_a_leg_planned_under_bounds_since_changed_is_not_taken() -> None:
    held = HeldSearches()
    m = hovering_route(held)
    goal = np.array(ned_to_xyz(*ROUTE_NED_M[0]))
    m.plan_leg_beside(held.submit)
    held.finish()
    m.gamma = (1.0, 0.7, 1.0, 1.0)  # a diagnosis in between
    assert m._leg_planned(40.0, goal) is None
    m.plan_leg_beside(held.submit)  # asked again, under (30)
    held.finish()
    taken = m._leg_planned(40.0, goal)
    assert taken is not None and taken.certificate.binding.startswith("motor")


def test_a_leg_the_planner_cannot_fly_is_refused_as_in_the_loop() -> None:
    held = HeldSearches()
    m = hovering_route(held)
    m.gamma = (1.0, 0.05, 1.0, 1.0)  # too little left of motor 2 to hover on
    m.plan_leg_beside(held.submit)
    held.finish()
    with pytest.raises(InfeasibleError):
        m._leg_planned(40.0, np.array(ned_to_xyz(*ROUTE_NED_M[0])))
