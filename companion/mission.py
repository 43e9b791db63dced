"""The mission (SPEC 3): hover at the start, fly to the goal at ``start_at_s``, hold.

The reference is a list of segments, each active from its start time: the hover, the
planned move, and whatever the decision module or the ground station put after them.
A new goal is planned from the current reference, at rest (rest to rest) or moving
(the moving-state planner).
"""

from __future__ import annotations

import math

import numpy as np

from companion.decision import Segment
from companion.errors import InfeasibleError
from companion.events import Event, EventKind
from companion.frames import ned_to_xyz
from companion.model import ModelParams
from companion.planning.planner import Plan, plan_from_state, plan_rest_to_rest
from companion.planning.quadrotor import Limits
from companion.planning.trajectory import Trajectory, rest_to_rest_trajectory
from companion.scenario import MissionSpec

AT_REST = 1e-6  # |derivative| below which the reference counts as at rest
MAX_GOAL_DISTANCE_M = 100.0
Gamma = tuple[float, float, float, float]


class Mission:
    def __init__(self, p: ModelParams, spec: MissionSpec) -> None:
        self.params = p
        self.spec = spec
        start = np.array(ned_to_xyz(*spec.start_ned_m))
        self.segments: list[Segment] = [
            Segment(0.0, rest_to_rest_trajectory(start, start, 0.0, 0.0))
        ]
        self.goal_xyz = np.array(ned_to_xyz(*spec.goal_ned_m))
        self.plan: Plan | None = None  # the first plan of the mission (t_f_s)
        self.pending = True  # the move has not started yet
        self.gamma: Gamma = (1.0, 1.0, 1.0, 1.0)  # bounds the pending plan is planned under

    def limits(self, gamma: Gamma | None = None) -> Limits:
        s = self.spec
        return Limits(
            math.radians(s.theta_max_deg),
            math.radians(s.phi_max_deg),
            s.rho,
            self.gamma if gamma is None else gamma,
        )

    def active(self, t_s: float) -> Segment:
        return next(s for s in reversed(self.segments) if s.t0_s <= t_s)

    def trajectory(self, t_s: float) -> Trajectory | None:
        """The polynomial trajectory active at ``t_s`` (None during the paper's stop)."""
        ref = self.active(t_s).reference
        return ref if isinstance(ref, Trajectory) else None

    def reference(self, t_s: float) -> tuple[np.ndarray, list[Event]]:
        """Flat-output derivatives (5, 3) to track at ``t_s``, and any event this started."""
        events: list[Event] = []
        if self.pending and t_s >= self.spec.start_at_s:
            self.pending = False
            start = self.active(t_s).reference.derivs(t_s)[0]
            try:
                plan = plan_rest_to_rest(
                    self.params, start, self.goal_xyz, self.limits(), self.spec.start_at_s
                )
            except InfeasibleError as exc:  # e.g. a diagnosed loss the bounds cannot carry
                events.append(Event(t_s, EventKind.GOAL_REFUSED, f"move refused, holding: {exc}"))
            else:
                self.plan = plan
                events.append(self.adopt(plan, t_s, "mission"))
        return self.active(t_s).reference.derivs(t_s), events

    def replace_from(self, t_s: float, segments: tuple[Segment, ...]) -> None:
        """Drop every segment after ``t_s`` and follow ``segments`` instead."""
        self.segments = [s for s in self.segments if s.t0_s <= t_s] + list(segments)

    def adopt(self, plan: Plan, t_s: float, why: str) -> Event:
        self.replace_from(t_s, (Segment(plan.trajectory.t0_s, plan.trajectory),))
        c = plan.certificate
        return Event(
            t_s, EventKind.PLAN, f"plan ({why}): t_f {c.t_f_s:.3f}s, binding {c.binding}", c
        )

    def new_goal(self, t_s: float, goal_ned_m: tuple[float, float, float]) -> Event:
        """Plan to a goal from the ground station, or refuse it with the reason."""
        reason = _goal_problem(goal_ned_m)
        if reason is None:
            goal = np.array(ned_to_xyz(*goal_ned_m))
            now = self.active(t_s).reference.derivs(t_s)
            limits = self.limits()
            try:
                if np.max(np.abs(now[1:])) < AT_REST:
                    plan = plan_rest_to_rest(self.params, now[0], goal, limits, t_s)
                else:
                    plan = plan_from_state(self.params, t_s, now, goal, limits)
            except InfeasibleError as exc:
                reason = str(exc)
            else:
                self.pending = False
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


def _goal_problem(goal_ned_m: tuple[float, float, float]) -> str | None:
    if not all(math.isfinite(v) for v in goal_ned_m):
        return "non-finite position"
    if goal_ned_m[2] > 0.0:
        return f"down {goal_ned_m[2]:.2f} m is below the ground"
    if max(abs(v) for v in goal_ned_m) > MAX_GOAL_DISTANCE_M:
        return f"farther than {MAX_GOAL_DISTANCE_M:.0f} m from the origin"
    return None
