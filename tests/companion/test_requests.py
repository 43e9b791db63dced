"""The core's answers to a ground station's requests, flown in process against the plant.

Parameters (set at a safe point, refused in flight), routes (successive minimum-time
moves, after a fault planned under (30)), landing and termination.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavwp

from companion.core import CompanionCore, StepOutput
from companion.events import Event, EventKind
from companion.geodesy import TangentPlane
from companion.requests import (
    GoTo,
    Land,
    Request,
    SetParam,
    StartRoute,
    Terminate,
    UploadRoute,
    Waypoint,
    from_record,
    to_record,
)
from companion.scenario import CompanionScenario, MissionSpec, Mode, load
from companion.state import POSITION, state_vector
from companion.tunables import BY_NAME, TUNABLES
from sitl.faults import ScheduledFault
from sitl.plant import Plant
from sitl.scenario import PlantScenario

HOVER = MissionSpec(start_ned_m=(0.0, 0.0, -0.5), goal_ned_m=(0.0, 0.0, -0.5), start_at_s=100.0)


def fly(
    core: CompanionCore,
    until_s: float,
    requests: dict[float, Request] | None = None,
    plant: Plant | None = None,
    on_step: Callable[[StepOutput, np.ndarray], None] | None = None,
) -> tuple[list[Event], dict[float, Event], Plant]:
    """Plant and core in one loop; ``requests`` at their times (after that period's step,
    as the session applies them). Returns every event, the answers, and the plant."""
    plant = plant or Plant(PlantScenario(), np.random.default_rng(1))
    pending = dict(requests or {})
    events: list[Event] = []
    answers: dict[float, Event] = {}
    while plant.t_s < until_s - 1e-9:
        m = plant.measure()
        x = state_vector(m.pos_xyz_m, m.vel_xyz_mps, m.euler_rad, m.rates_radps)
        t = round(plant.t_s, 3)
        out = core.step(t, x)
        events.extend(out.events)
        if on_step is not None:
            on_step(out, x)
        if t in pending:
            answers[t] = core.request(t, pending.pop(t))
        plant.step(tuple(float(v) for v in out.pwm_norm))  # type: ignore[arg-type]
    assert not pending, f"requests never applied: {pending}"
    return events, answers, plant


def position(plant: Plant) -> np.ndarray:
    return np.asarray(plant.measure().pos_xyz_m)


def kinds(events: list[Event]) -> list[str]:
    return [e.kind.value for e in events]


def test_a_parameter_is_set_in_hover_and_takes_effect() -> None:
    core = CompanionCore(CompanionScenario(mission=HOVER))
    _, answers, _ = fly(core, 1.5, {1.0: SetParam("FDD_THRESH", 0.12)})
    assert answers[1.0].kind is EventKind.PARAM, answers[1.0]
    assert answers[1.0].text == "param FDD_THRESH 0.08 -> 0.12"
    assert core.scenario.diagnosis.threshold == 0.12
    assert core.diagnoser.cfg.threshold == 0.12  # the rule in force, not just the record


def test_a_parameter_is_refused_while_the_reference_moves_and_out_of_range() -> None:
    mission = dataclasses.replace(HOVER, goal_ned_m=(1.0, 0.0, -0.5), start_at_s=1.0)
    core = CompanionCore(CompanionScenario(mission=mission))
    _, answers, _ = fly(
        core,
        2.0,
        {
            0.5: SetParam("RPL_RESERVE", 0.9),  # out of range
            1.2: SetParam("RPL_RESERVE", 0.05),  # the move is under way
            1.3: SetParam("NO_SUCH", 1.0),
        },
    )
    assert [a.kind for a in answers.values()] == [EventKind.REQUEST_REFUSED] * 3
    assert "outside [0, 0.5]" in answers[0.5].text
    assert "reference is moving" in answers[1.2].text
    assert "no such parameter" in answers[1.3].text
    assert core.scenario.replan.pwm_reserve == CompanionScenario().replan.pwm_reserve


@pytest.mark.parametrize("tunable", TUNABLES, ids=lambda t: t.name)
def test_every_tunable_reads_back_what_it_writes(tunable: object) -> None:
    t = BY_NAME[tunable.name]  # type: ignore[attr-defined]
    sc = CompanionScenario()
    for v in (t.lo, t.hi):
        assert t.check(v) is None
        assert t.get(t.put(sc, v)) == pytest.approx(v)
    assert t.check(t.hi + 1.0) is not None
    assert len(t.name) <= 16


def test_a_route_is_flown_item_by_item_and_reported() -> None:
    core = CompanionCore(CompanionScenario(mission=HOVER))
    route = (
        Waypoint(0, (0.6, 0.0, -0.8), radius_m=0.05),
        Waypoint(1, (0.6, -0.6, -0.8), radius_m=0.05, hold_s=0.5),
        Waypoint(2, (0.0, 0.0, -0.5), radius_m=0.05),
    )
    closest = {w.seq: np.inf for w in route}
    targets = {
        w.seq: np.array([w.goal_ned_m[0], -w.goal_ned_m[1], -w.goal_ned_m[2]]) for w in route
    }

    def watch(out: StepOutput, x: np.ndarray) -> None:
        for seq, target in targets.items():
            closest[seq] = min(closest[seq], float(np.linalg.norm(x[POSITION] - target)))

    events, answers, _ = fly(
        core, 14.0, {1.0: UploadRoute(route), 1.5: StartRoute(0)}, on_step=watch
    )
    assert answers[1.0].kind is EventKind.MISSION and answers[1.5].kind is EventKind.PLAN
    reached = [e for e in events if e.kind is EventKind.WAYPOINT_REACHED]
    assert [e.seq for e in reached] == [0, 1, 2], kinds(events)
    assert [e.text for e in events if e.kind is EventKind.MISSION][-1] == "mission complete"
    plans = [e.text for e in events if e.kind is EventKind.PLAN]
    assert [p.split(":")[0] for p in plans] == [f"plan (mission item {k})" for k in range(3)]
    assert max(closest.values()) < 0.05, closest
    # the hold: item 2's plan starts 0.5 s after item 1 is reached
    plan2 = next(e for e in events if e.text.startswith("plan (mission item 2)"))
    assert plan2.t_s - reached[1].t_s == pytest.approx(0.5, abs=0.006)


def test_the_scenarios_waypoints_follow_the_goal() -> None:
    mission = dataclasses.replace(
        HOVER,
        goal_ned_m=(0.5, 0.0, -0.5),
        start_at_s=1.0,
        waypoints_ned_m=((0.5, 0.5, -0.7), (0.0, 0.0, -0.5)),
    )
    core = CompanionCore(CompanionScenario(mission=mission))
    events, _, plant = fly(core, 10.0)
    assert [e.seq for e in events if e.kind is EventKind.WAYPOINT_REACHED] == [0, 1]
    assert np.linalg.norm(position(plant) - [0.0, 0.0, 0.5]) < 0.03


def test_after_a_fault_every_leg_of_the_route_is_planned_under_30() -> None:
    sc = CompanionScenario(mission=HOVER, mode=Mode.FTC_REPLAN)
    core = CompanionCore(sc)
    plant = Plant(
        dataclasses.replace(PlantScenario(), faults=(ScheduledFault(2, 0.3, 1.0),)),
        np.random.default_rng(1),
    )
    route = (Waypoint(0, (0.8, 0.0, -0.5)), Waypoint(1, (0.0, 0.0, -0.5)))
    events, _, _ = fly(core, 14.0, {4.0: UploadRoute(route), 4.5: StartRoute(0)}, plant=plant)
    assert core.gamma_hat is not None and core.gamma_hat[1] < 0.8  # diagnosed before the route
    legs = [e for e in events if e.text.startswith("plan (mission item")]
    assert len(legs) == 2
    for leg in legs:
        assert leg.certificate is not None
        bound = leg.certificate.pwm_upper_bound
        assert bound[1] < 0.8 * sc.model.pwm_max_norm, bound  # motor 2's post-fault bound
        # Yaw free: within the allocation's shift of the bound, the pairs inside theirs.
        c = leg.certificate.yaw_shift_max
        assert c > 0.0 and leg.certificate.peak_pwm[1] <= bound[1] + c + 1e-12
        assert min(leg.certificate.margins.values()) >= 0.0
    assert [e.seq for e in events if e.kind is EventKind.WAYPOINT_REACHED] == [0, 1]


def test_land_comes_down_where_it_is_and_stops_the_motors() -> None:
    core = CompanionCore(CompanionScenario(mission=HOVER))
    pwm: list[np.ndarray] = []
    events, answers, plant = fly(
        core,
        9.0,
        {1.0: GoTo((0.4, 0.3, -0.8)), 3.5: Land(), 8.5: GoTo((0.0, 0.0, -0.5))},
        on_step=lambda out, x: pwm.append(out.pwm_norm),
    )
    assert answers[3.5].kind is EventKind.COMMAND and "landing at (0.40, 0.30)" in answers[3.5].text
    landed = next(e for e in events if e.kind is EventKind.LANDED)
    assert position(plant)[2] < 0.05 and abs(position(plant)[0] - 0.4) < 0.03
    assert not np.any(pwm[round(landed.t_s / 0.005) + 1])  # motors stopped from then on
    assert landed.t_s == pytest.approx(3.5 + 0.8 / 0.2, abs=0.05)  # 0.2 m/s on average
    assert answers[8.5].kind is EventKind.REQUEST_REFUSED  # no take-off: motors are off
    assert EventKind.CRASH not in {e.kind for e in events}


def test_terminate_cuts_the_motors_at_once_and_is_not_a_crash() -> None:
    core = CompanionCore(CompanionScenario(mission=HOVER))
    pwm: list[np.ndarray] = []
    events, answers, _ = fly(
        core, 4.0, {1.0: Terminate(), 2.0: Terminate()}, on_step=lambda o, x: pwm.append(o.pwm_norm)
    )
    assert answers[1.0].text == "flight terminated: motors cut"
    assert answers[2.0].kind is EventKind.REQUEST_REFUSED
    assert not np.any(pwm[201:])  # from the period after the request on
    assert EventKind.CRASH not in {e.kind for e in events}


@pytest.mark.parametrize(
    "request_",
    [
        GoTo((1.0, -2.0, -0.5)),
        SetParam("MIS_RHO", 0.9),
        Land(),
        Terminate(),
        UploadRoute((Waypoint(3, (1.0, 2.0, -1.0), 0.2, 1.5),)),
        StartRoute(2),
    ],
)
def test_a_request_survives_the_log(request_: Request) -> None:
    assert from_record(to_record(request_)) == request_


def test_the_example_mission_file_and_scenario_are_one_mission() -> None:
    root = Path(__file__).resolve().parents[2] / "examples"
    sc = load(root / "square-mission.toml")
    plane = TangentPlane(*sc.mission.origin_lla)
    loader = mavwp.MAVWPLoader()  # pymavlink's reader of the QGC WPL format (as MAVProxy's)
    loader.load(str(root / "square.waypoints"))
    points = [
        plane.to_local(w.x, w.y, plane.alt_m + w.z)
        for w in (loader.wp(k) for k in range(loader.count()))
    ]
    want = [sc.mission.goal_ned_m, *sc.mission.waypoints_ned_m]
    assert len(points) == len(want)
    for got, expect in zip(points, want, strict=True):
        assert got == pytest.approx(expect, abs=0.002)
    events, _, plant = fly(CompanionCore(sc), 14.0)
    assert [e.seq for e in events if e.kind is EventKind.WAYPOINT_REACHED] == [0, 1, 2]
    assert np.linalg.norm(position(plant) - [0.0, 0.0, 0.5]) < 0.03


def test_a_settling_window_set_from_the_ground_station_is_the_one_in_force() -> None:
    """FDD_SETTLE 20: the diagnosis comes once 20 steady samples are in, well before the
    100-sample identification limit (which a window stuck at its old length would hit)."""
    core = CompanionCore(CompanionScenario(mission=HOVER, mode=Mode.FTC))
    plant = Plant(
        dataclasses.replace(PlantScenario(), faults=(ScheduledFault(2, 0.3, 2.0),)),
        np.random.default_rng(1),
    )
    _, answers, _ = fly(core, 4.0, {1.0: SetParam("FDD_SETTLE", 20)}, plant=plant)
    assert answers[1.0].kind is EventKind.PARAM
    (d,) = core.diagnoser.history
    limit = core.scenario.diagnosis.max_identify_steps * core.params.control_period_s
    assert d.t_diagnose_s - d.t_detect_s < limit - 0.1, d


def test_land_again_while_landing_changes_nothing_and_a_mission_started_then_flies() -> None:
    core = CompanionCore(CompanionScenario(mission=HOVER))
    route = (Waypoint(0, (0.3, 0.0, -0.5), radius_m=0.05),)
    events, answers, plant = fly(
        core,
        8.0,
        {0.5: UploadRoute(route), 1.0: Land(), 1.2: Land(), 1.5: StartRoute(0), 7.5: Land()},
    )
    assert answers[1.0].text.endswith("t_f 2.50s")  # the slow descent
    assert answers[1.2].text == "landing already under way"
    assert answers[1.5].kind is EventKind.PLAN  # the landing is called off for the mission
    assert [e.seq for e in events if e.kind is EventKind.WAYPOINT_REACHED] == [0]
    assert EventKind.LANDED not in {e.kind for e in events}
    assert np.linalg.norm(position(plant) - [0.3, 0.0, 0.5]) < 0.03
    assert answers[7.5].text.startswith("landing at (0.30, 0.00)")  # a new landing, planned
