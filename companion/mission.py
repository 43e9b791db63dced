"""The mission (SPEC 3): hover at the start, fly to the goal at ``start_at_s``, hold.

The reference is a list of segments, each active from its start time: the hover, the
planned move, and whatever the decision module or the ground station put after them.
A new goal is planned from the current reference, at rest (rest to rest) or moving
(the moving-state planner). A route (the scenario's ``waypoints_ned_m`` after the goal,
or a mission from a ground station) is flown as successive minimum-time moves, each
planned when the last one is reached, under the bounds in force then: after a fault,
under (30). In real time each of these moves is planned beside the loop before it starts
(:meth:`Mission.plan_next_beside`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from concurrent.futures import Future
from dataclasses import dataclass, replace

import numpy as np

from companion.decision import Segment
from companion.errors import InfeasibleError
from companion.events import Event, EventKind
from companion.frames import ned_to_xyz, xyz_to_ned
from companion.model import ModelParams
from companion.planning.certificate import certify
from companion.planning.planner import Plan, plan_from_state, plan_rest_to_rest
from companion.planning.quadrotor import Limits, reserve_share, rho_for_hover
from companion.planning.stop import plan_stop
from companion.planning.trajectory import Trajectory, rest_to_rest_trajectory
from companion.requests import Waypoint
from companion.scenario import MissionSpec

AT_REST = 1e-6  # |derivative| below which the reference counts as at rest
JOIN_OFFSET_M = 0.1  # a first state farther than this from the start: joined in flight
JOIN_SPEED_MPS = 0.1  # or faster than this
JOIN_MIN_HEIGHT_M = 0.1  # a hold lower than this is taken at the start's height instead
LAND_SPEED_MPS = 0.2  # average descent speed of a landing
DEFAULT_RADIUS_M = 0.1  # a waypoint is reached this close (a mission item's radius 0)
Gamma = tuple[float, float, float, float]
PlanInputs = tuple[bytes, bytes, Limits]  # a rest-to-rest plan's: reference, goal, bounds


@dataclass(frozen=True)
class Reference:
    """A mission's segments at one instant (each segment is immutable)."""

    segments: tuple[Segment, ...]

    def reference_many(self, times_s: np.ndarray) -> np.ndarray:
        """The reference at many (increasing) times: shape (len(times_s), 5, 3)."""
        times = np.asarray(times_s, float)
        out = np.empty((times.size, 5, 3))
        starts = np.array([s.t0_s for s in self.segments])
        which = np.searchsorted(starts, times, side="right") - 1
        for k in np.unique(which):
            sel = which == k
            out[sel] = self.segments[int(k)].reference.derivs_many(times[sel])
        return out


class Mission:
    def __init__(self, p: ModelParams, spec: MissionSpec, pwm_reserve: float = 0.0) -> None:
        self.params = p
        self.spec = spec
        self.pwm_reserve = pwm_reserve  # share kept for the feedback in plans under (30)
        self.yaw_shift_max = 0.0  # plans under (30) may count on the yaw-last allocation
        start = np.array(ned_to_xyz(*spec.start_ned_m))
        self.start_xyz = start
        self.segments: list[Segment] = [
            Segment(0.0, rest_to_rest_trajectory(start, start, 0.0, 0.0))
        ]
        self.revision = 0  # counts the changes of the reference (a decision beside the loop)
        self.goal_xyz = np.array(ned_to_xyz(*spec.goal_ned_m))
        self.plan: Plan | None = None  # the first plan of the mission (t_f_s)
        self.pending = True  # the move has not started yet
        self.gamma: Gamma = (1.0, 1.0, 1.0, 1.0)  # bounds the pending plan is planned under
        # The route: the stored mission, the items still to fly, the one being flown.
        self.route: tuple[Waypoint, ...] = tuple(
            Waypoint(k, ned) for k, ned in enumerate(spec.waypoints_ned_m)
        )
        self.queue: list[Waypoint] = list(self.route)  # the scenario's: after the goal
        self.leg: Waypoint | None = None  # None: the scenario's goal, or a goal from a GCS
        self.current_seq = 0  # the mission item flown or next (MISSION_CURRENT)
        self._reached_at_s: float | None = None
        self.landing = False
        self.route_complete = False  # the stored route has been flown to its end
        self._ahead: tuple[PlanInputs, Plan] | None = None  # plan_ahead's
        self._beside: tuple[PlanInputs, Future[Plan]] | None = None  # plan_next_beside's
        self._beside_asked: tuple[object, ...] | None = None  # what it was last asked on

    def limits(self, gamma: Gamma | None = None) -> Limits:
        """The plan bounds under ``gamma`` (default: the Γ̂ in force); a plan under a
        diagnosed fault, (30), keeps ``pwm_reserve`` of every motor's range for the
        feedback, a nominal plan does not (the paper's (29)); with ``yaw_shift_max``
        it is bounded on what the motors deliver with yaw given up (``Limits.yaw_free``)."""
        s = self.spec
        gamma = self.gamma if gamma is None else gamma
        limits = Limits(math.radians(s.theta_max_deg), math.radians(s.phi_max_deg), s.rho, gamma)
        if min(gamma) < 1.0:
            limits = replace(
                reserve_share(self.params, rho_for_hover(self.params, limits), self.pwm_reserve),
                tilt=True,
                yaw_shift_max=self.yaw_shift_max,
            )
        return limits

    def active(self, t_s: float) -> Segment:
        return next(s for s in reversed(self.segments) if s.t0_s <= t_s)

    def trajectory(self, t_s: float) -> Trajectory | None:
        """The polynomial trajectory active at ``t_s`` (None during the paper's stop)."""
        ref = self.active(t_s).reference
        return ref if isinstance(ref, Trajectory) else None

    def reference_at(self, t_s: float) -> np.ndarray:
        """Flat-output derivatives (5, 3) of the reference in force at ``t_s`` as it stands."""
        return self.active(t_s).reference.derivs(t_s)

    def reference_many(self, times_s: np.ndarray) -> np.ndarray:
        """:meth:`reference_at` at many (increasing) times: shape (len(times_s), 5, 3)."""
        return self.snapshot().reference_many(times_s)

    def snapshot(self) -> Reference:
        """The reference as it stands now, frozen: what a decision beside the loop reads."""
        return Reference(tuple(self.segments))

    def rest_at_s(self) -> float:
        """When the last segment comes to rest."""
        ref = self.segments[-1].reference
        return ref.t_end_s if isinstance(ref, Trajectory) else ref.t0_s + ref.settle_s()

    def reference(self, t_s: float) -> tuple[np.ndarray, list[Event]]:
        """Flat-output derivatives (5, 3) to track at ``t_s``, and any event this started."""
        events: list[Event] = []
        if self.pending and t_s >= self.spec.start_at_s and self._at_rest(t_s):
            # (a re-plan after a fault in hover may still be bringing the vehicle back: the
            # move starts once that reference has come to rest)
            self.pending = False
            try:
                plan = (
                    self._planned_ahead(t_s)
                    or self._planned_beside(t_s, self.goal_xyz)
                    or self._plan_from_reference(t_s, self.goal_xyz)
                )
            except InfeasibleError as exc:  # e.g. a diagnosed loss the bounds cannot carry
                events.append(Event(t_s, EventKind.GOAL_REFUSED, f"move refused, holding: {exc}"))
            else:
                self.plan = plan
                events.append(self.adopt(plan, t_s, "mission"))
        return self.active(t_s).reference.derivs(t_s), events

    def plan_ahead(self, t_s: float) -> None:
        """Plan the pending move now if it starts by ``t_s`` (the next period's time), so that
        the period it starts in takes the plan instead of making it: the companion calls
        this once a period's command is out, and in real time the plan (1 ms in-process,
        3-4 ms at the pace of a real-time companion) then falls in the wait for the next
        state instead of delaying a command. The period takes it only if the reference and
        the bounds it would plan from are still those (:meth:`_planned_ahead`), so the move
        is the same plan either way, bit for bit."""
        if self.pending and t_s >= self.spec.start_at_s and self._at_rest(t_s):
            key = self._plan_inputs(t_s)
            if self._ahead is None or self._ahead[0] != key:
                try:
                    self._ahead = (key, self._plan_from_reference(t_s, self.goal_xyz))
                except InfeasibleError:  # the move's period plans it again, and says why
                    self._ahead = None

    def _planned_ahead(self, t_s: float) -> Plan | None:
        """The plan made ahead for the move starting at ``t_s``, if made from the same
        reference, goal and bounds (a plan does not depend on when it starts)."""
        ahead, self._ahead = self._ahead, None
        if ahead is None or ahead[0] != self._plan_inputs(t_s):
            return None
        return ahead[1].starting_at(t_s)

    def _plan_inputs(self, t_s: float, goal: np.ndarray | None = None) -> PlanInputs:
        """What :meth:`_plan_from_reference` plans a move to ``goal`` (default: the
        mission's) from, but its start time."""
        goal = self.goal_xyz if goal is None else goal
        return self.reference_at(t_s).tobytes(), goal.tobytes(), self.limits()

    def plan_next_beside(self, submit: Callable[..., Future[Plan]]) -> None:
        """Real time: have the next move (the mission's, while it is pending, or the route's
        next leg) planned by ``submit`` (the decision's worker, beside the loop) as soon as
        what it starts from is known: the reference at rest at the end of the one flown
        (at ``start_at_s`` for the mission's), so that the period it starts in takes the
        plan instead of making it (after a fault such a plan counts the tilt's thrust and
        searches on exact extrema: 6.6 ms in-process, 20-140 ms in the real-time loop).
        Asked again whenever what it would be planned from changes (a decision, a
        diagnosis, a new goal or route); the move takes it only if made from the reference,
        goal and bounds it starts from (:meth:`_planned_beside`), so it is the same plan
        either way, bit for bit. Cheap when nothing changed: the companion calls this once
        a period's command is out (in place of :meth:`plan_ahead`)."""
        asked = (self.revision, self.spec, self.gamma, self.yaw_shift_max, self.pwm_reserve,
                 self.pending, self.landing, self.goal_xyz.tobytes(),
                 tuple(self.queue[:1]))  # fmt: skip
        if asked == self._beside_asked:
            return
        if self._beside is not None:  # not wanted any more: not started, if it has not been
            self._beside[1].cancel()
        self._beside_asked, self._beside = asked, None
        if self.pending:
            goal, from_s = self.goal_xyz, max(self.rest_at_s(), self.spec.start_at_s)
        elif self.queue and not self.landing:
            goal, from_s = np.array(ned_to_xyz(*self.queue[0].goal_ned_m)), self.rest_at_s()
        else:
            return
        now = self.reference_at(from_s + 1.0)  # at rest: its end, whenever the move starts
        if np.max(np.abs(now[1:])) >= AT_REST:
            return
        limits = self.limits()
        plan = submit(plan_rest_to_rest, self.params, now[0], goal, limits, from_s)
        self._beside = ((now.tobytes(), goal.tobytes(), limits), plan)

    def _planned_beside(self, t_s: float, goal: np.ndarray) -> Plan | None:
        """The move to ``goal`` planned beside the loop, if in and made from the reference,
        goal and bounds of ``t_s`` (raises the planner's InfeasibleError as planning here
        would; a plan that failed otherwise is made here again)."""
        ahead = self._beside
        if ahead is None or not ahead[1].done() or ahead[0] != self._plan_inputs(t_s, goal):
            return None
        self._beside = None
        error = ahead[1].exception()
        if error is not None and not isinstance(error, InfeasibleError):
            return None
        return ahead[1].result().starting_at(t_s)

    def join(self, t_s: float, measured: np.ndarray) -> list[Event]:
        """The first state the companion sees, as flat derivatives (5, 3). A flight that
        starts where the mission does changes nothing. One that finds the vehicle
        elsewhere or moving (a companion restarted in flight) holds where the vehicle is,
        after a stop planned inside the bounds if it moves; the move to the goal then
        starts from there (at once if ``start_at_s`` has passed)."""
        offset = float(np.linalg.norm(measured[0] - self.start_xyz))
        speed = float(np.linalg.norm(measured[1]))
        if offset <= JOIN_OFFSET_M and speed <= JOIN_SPEED_MPS:
            return []
        hold = rest_to_rest_trajectory(measured[0], measured[0], t_s, 0.0)
        if speed > JOIN_SPEED_MPS:
            hold = plan_stop(self.params, t_s, measured, self.limits()).trajectory
        if hold.goal_xyz[2] < JOIN_MIN_HEIGHT_M:  # falling, or down already: back up there
            up = np.array([measured[0][0], measured[0][1], self.start_xyz[2]])
            hold = rest_to_rest_trajectory(up, up, t_s, 0.0)
        self.segments = [Segment(t_s, hold)]
        self.revision += 1
        self.start_xyz = hold.goal_xyz
        if float(np.linalg.norm(self.goal_xyz - self.start_xyz)) <= JOIN_OFFSET_M:
            self.pending = False  # already there: hold
        n, e, d = xyz_to_ned(*self.start_xyz)
        return [
            Event(
                t_s,
                EventKind.PLAN,
                f"joined in flight {offset:.2f} m from the start at {speed:.2f} m/s: "
                f"holding at ({n:.2f}, {e:.2f}, {d:.2f}) NED",
            )
        ]

    @property
    def target_xyz(self) -> np.ndarray:
        """Where the vehicle is meant to be at rest next: the start before the move."""
        return self.start_xyz if self.pending else self.goal_xyz

    def advance(self, t_s: float, position_xyz: np.ndarray) -> list[Event]:
        """The route: when the leg in flight is reached (its reference at rest, the vehicle
        within its radius), say so, hold its ``hold_s``, then plan the next item."""
        if self.pending or (self.leg is None and not self.queue):
            return []
        events: list[Event] = []
        if self._reached_at_s is None:
            radius = self.leg.radius_m if self.leg is not None else DEFAULT_RADIUS_M
            near = float(np.linalg.norm(position_xyz - self.goal_xyz)) <= radius
            if not (self._at_rest(t_s) and near):
                return []
            self._reached_at_s = t_s
            if self.leg is not None:
                text = f"mission item {self.leg.seq} reached"
                events.append(Event(t_s, EventKind.WAYPOINT_REACHED, text, seq=self.leg.seq))
        hold = self.leg.hold_s if self.leg is not None else 0.0
        if t_s < self._reached_at_s + hold:
            return events
        self._reached_at_s = None
        self.leg = None
        if not self.queue:
            self.route_complete = True
            return [*events, Event(t_s, EventKind.MISSION, "mission complete")]
        return [*events, self._fly(t_s, self.queue.pop(0))]

    def start_route(
        self, t_s: float, first: int, planned: Callable[[], Plan] | None = None
    ) -> Event:
        """Fly the stored route from item ``first`` now, from the reference in force;
        ``planned`` gives its first leg planned beside the loop (as :meth:`new_goal`)."""
        if not 0 <= first < len(self.route):
            return Event(
                t_s, EventKind.REQUEST_REFUSED,
                f"mission start refused: no item {first} (the mission has {len(self.route)})",
            )  # fmt: skip
        event = self._fly(t_s, self.route[first], planned)
        if event.kind is EventKind.PLAN:  # flying it: the route replaces the scenario's move
            self.queue = list(self.route[first + 1 :])
            self.pending = False
            self.landing = False
            self._reached_at_s = None
        return event

    def set_route(self, t_s: float, waypoints: tuple[Waypoint, ...]) -> Event:
        """Store a mission (flown on :meth:`start_route`); one being flown stops: the move
        under way ends and the vehicle holds there. Refused whole, with the item, if an item
        is outside the fence."""
        for w in waypoints:
            reason = _goal_problem(w.goal_ned_m, self.spec.fence_ned_m)
            if reason is not None:
                return Event(
                    t_s, EventKind.REQUEST_REFUSED, f"mission refused: item {w.seq}: {reason}"
                )
        self.route = waypoints
        self.queue = []
        self.leg = None
        self._reached_at_s = None
        self.route_complete = False
        return Event(t_s, EventKind.MISSION, f"mission stored: {len(waypoints)} items")

    def _fly(self, t_s: float, w: Waypoint, planned: Callable[[], Plan] | None = None) -> Event:
        goal = np.array(ned_to_xyz(*w.goal_ned_m))
        self.current_seq = w.seq
        try:
            if planned is not None:
                plan = planned()
            else:
                plan = self._planned_beside(t_s, goal) or self._plan_from_reference(t_s, goal)
        except InfeasibleError as exc:
            self.queue = []
            return Event(t_s, EventKind.REQUEST_REFUSED, f"mission item {w.seq} refused: {exc}")
        self.leg = w
        self.route_complete = False
        self.goal_xyz = goal
        self.plan = self.plan or plan
        return self.adopt(plan, t_s, f"mission item {w.seq}")

    def land(
        self, t_s: float, planned: Callable[[], Plan] | None = None, from_s: float | None = None
    ) -> Event:
        """Plan down to the ground below the reference in force (:func:`plan_landing`); the
        route is dropped. ``planned`` gives the descent planned beside the loop from the
        reference at ``from_s`` (it raises what the planner raised) instead of planning here."""
        if self.landing:  # already coming down (a ground station may send it again)
            return Event(t_s, EventKind.COMMAND, "landing already under way")
        at_s = t_s if from_s is None else from_s
        now = self.reference_at(at_s)
        try:
            plan = (
                plan_landing(self.params, at_s, now, self.limits())
                if planned is None
                else planned()
            )
        except InfeasibleError as exc:
            return Event(t_s, EventKind.REQUEST_REFUSED, f"land refused: {exc}")
        self._drop_route()
        self.landing = True
        self.goal_xyz = _ground_below(now[0])
        self.adopt(plan, t_s, "land")
        n, e = (round(v, 2) + 0.0 for v in xyz_to_ned(*self.goal_xyz)[:2])  # no "-0.00"
        return Event(
            t_s, EventKind.COMMAND,
            f"landing at ({n:.2f}, {e:.2f}) NED: t_f {plan.certificate.t_f_s:.2f}s",
            plan.certificate,
        )  # fmt: skip

    def _drop_route(self) -> None:
        self.pending = False
        self.queue = []
        self.leg = None
        self._reached_at_s = None

    def _at_rest(self, t_s: float) -> bool:
        return bool(np.max(np.abs(self.reference_at(t_s)[1:])) < AT_REST)

    def _plan_from_reference(self, t_s: float, goal: np.ndarray) -> Plan:
        """From the reference in force at ``t_s``: rest to rest, or from its moving state."""
        return plan_from_reference(self.params, t_s, self.reference_at(t_s), goal, self.limits())

    def replace_from(self, t_s: float, segments: tuple[Segment, ...]) -> None:
        """Drop every segment after ``t_s`` and follow ``segments`` instead."""
        self.segments = [s for s in self.segments if s.t0_s <= t_s] + list(segments)
        self.revision += 1

    def adopt(self, plan: Plan, t_s: float, why: str) -> Event:
        """Fly ``plan`` from its start: now, or (a plan made beside the loop from the
        reference ahead) later, the reference until then kept as it was planned from."""
        start_s = max(t_s, plan.trajectory.t0_s)
        self.replace_from(start_s, (Segment(plan.trajectory.t0_s, plan.trajectory),))
        c = plan.certificate
        return Event(
            t_s, EventKind.PLAN, f"plan ({why}): t_f {c.t_f_s:.3f}s, binding {c.binding}", c
        )

    def goal_problem(self, goal_ned_m: tuple[float, float, float]) -> str | None:
        """Why a goal cannot be flown at all (not finite, underground, outside the fence)."""
        return _goal_problem(goal_ned_m, self.spec.fence_ned_m)

    def new_goal(
        self,
        t_s: float,
        goal_ned_m: tuple[float, float, float],
        planned: Callable[[], Plan] | None = None,
    ) -> Event:
        """Plan to a goal from the ground station, or refuse it with the reason. ``planned``
        gives the plan made beside the loop (:func:`plan_from_reference`; it raises what
        the planner raised) instead of planning here."""
        reason = self.goal_problem(goal_ned_m)
        if reason is None:
            goal = np.array(ned_to_xyz(*goal_ned_m))
            try:
                plan = self._plan_from_reference(t_s, goal) if planned is None else planned()
            except InfeasibleError as exc:
                reason = str(exc)
            else:
                self._drop_route()  # a goal from the ground station replaces the route
                self.landing = False
                self.goal_xyz = goal
                self.plan = self.plan or plan
                self.adopt(plan, t_s, "goal")
                return Event(
                    t_s,
                    EventKind.GOAL_ACCEPTED,
                    f"goal accepted: t_f {plan.certificate.t_f_s:.2f}s, "
                    f"binding {plan.certificate.binding}",
                    plan.certificate,
                )
        return Event(t_s, EventKind.GOAL_REFUSED, f"goal refused: {reason}")


def plan_from_reference(
    p: ModelParams, t_s: float, now: np.ndarray, goal: np.ndarray, limits: Limits
) -> Plan:
    """The move to ``goal`` from a reference whose derivatives at ``t_s`` are ``now`` (5, 3):
    rest to rest, or from its moving state. Pure: in real time a ground station's goal is
    planned so beside the loop (:meth:`CompanionCore.request`)."""
    if np.max(np.abs(now[1:])) < AT_REST:
        return plan_rest_to_rest(p, now[0], goal, limits, t_s)
    return plan_from_state(p, t_s, now, goal, limits)


def plan_landing(p: ModelParams, t_s: float, now: np.ndarray, limits: Limits) -> Plan:
    """The descent to the ground below a reference whose derivatives at ``t_s`` are ``now``
    (5, 3). From rest it is the rest-to-rest shape (48) stretched to ``LAND_SPEED_MPS`` on
    average: a minimum-time descent would bring the motors to their lower bound, and with
    no thrust there is no attitude control to hold the position. Pure, as
    :func:`plan_from_reference`: in real time a landing is planned beside the loop."""
    here, ground = now[0], _ground_below(now[0])
    plan = plan_from_reference(p, t_s, now, ground, limits)
    slow_s = float(here[2]) / LAND_SPEED_MPS
    if np.max(np.abs(now[1:])) < AT_REST and slow_s > plan.certificate.t_f_s:
        traj = rest_to_rest_trajectory(here, ground, t_s, slow_s)
        plan = Plan(traj, certify(p, limits, traj, "closed-form", "landing speed"))
    return plan


def _ground_below(here_xyz: np.ndarray) -> np.ndarray:
    return np.array([here_xyz[0], here_xyz[1], 0.0])


def _goal_problem(
    goal_ned_m: tuple[float, float, float], fence_ned_m: tuple[tuple[float, float], ...]
) -> str | None:
    if not all(math.isfinite(v) for v in goal_ned_m):
        return "non-finite position"
    if goal_ned_m[2] > 0.0:
        return f"down {goal_ned_m[2]:.2f} m is below the ground"
    for name, v, (lo, hi) in zip(("north", "east", "down"), goal_ned_m, fence_ned_m, strict=True):
        if not lo <= v <= hi:
            return f"{name} {v:.2f} m is outside the fence [{lo:g}, {hi:g}]"
    return None
