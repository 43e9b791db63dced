"""The mission (SPEC 3, issue 4): hover at the start, fly to the goal at ``start_at_s``, hold.

It owns the current trajectory; a new goal (from the ground station) is planned from
the current reference, at rest (rest to rest) or moving (the moving-state planner).
"""

from __future__ import annotations

import math

import numpy as np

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


class Mission:
    def __init__(self, p: ModelParams, spec: MissionSpec) -> None:
        self.params = p
        self.spec = spec
        start = np.array(ned_to_xyz(*spec.start_ned_m))
        self.trajectory: Trajectory = rest_to_rest_trajectory(start, start, 0.0, 0.0)
        self.goal_xyz = np.array(ned_to_xyz(*spec.goal_ned_m))
        self.plan: Plan | None = None
        self._pending = True

    def limits(self, gamma: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)) -> Limits:
        s = self.spec
        return Limits(math.radians(s.theta_max_deg), math.radians(s.phi_max_deg), s.rho, gamma)

    def reference(self, t_s: float) -> tuple[np.ndarray, list[Event]]:
        """Flat-output derivatives (5, 3) to track at ``t_s``, and any event this started."""
        events: list[Event] = []
        if self._pending and t_s >= self.spec.start_at_s:
            self._pending = False
            events.append(
                self._adopt(
                    plan_rest_to_rest(
                        self.params,
                        self.trajectory.derivs(t_s)[0],
                        self.goal_xyz,
                        self.limits(),
                        self.spec.start_at_s,
                    ),
                    t_s,
                    "mission",
                )
            )
        return self.trajectory.derivs(t_s), events

    def new_goal(self, t_s: float, goal_ned_m: tuple[float, float, float], limits: Limits) -> Event:
        """Plan to a goal from the ground station, or refuse it with the reason."""
        reason = _goal_problem(goal_ned_m)
        if reason is None:
            goal = np.array(ned_to_xyz(*goal_ned_m))
            now = self.trajectory.derivs(t_s)
            try:
                if np.max(np.abs(now[1:])) < AT_REST:
                    plan = plan_rest_to_rest(self.params, now[0], goal, limits, t_s)
                else:
                    plan = plan_from_state(self.params, t_s, now, goal, limits)
            except InfeasibleError as exc:
                reason = str(exc)
            else:
                self._pending = False
                self.goal_xyz = goal
                self._adopt(plan, t_s, "goal")
                return Event(
                    t_s,
                    EventKind.GOAL_ACCEPTED,
                    f"goal accepted: t_f {plan.certificate.t_f_s:.2f}s, "
                    f"binding {plan.certificate.binding}",
                    plan.certificate,
                )
        return Event(t_s, EventKind.GOAL_REFUSED, f"goal refused: {reason}")

    def _adopt(self, plan: Plan, t_s: float, why: str) -> Event:
        self.plan = plan
        self.trajectory = plan.trajectory
        c = plan.certificate
        return Event(
            t_s, EventKind.PLAN, f"plan ({why}): t_f {c.t_f_s:.3f}s, binding {c.binding}", c
        )


def _goal_problem(goal_ned_m: tuple[float, float, float]) -> str | None:
    if not all(math.isfinite(v) for v in goal_ned_m):
        return "non-finite position"
    if goal_ned_m[2] > 0.0:
        return f"down {goal_ned_m[2]:.2f} m is below the ground"
    if max(abs(v) for v in goal_ned_m) > MAX_GOAL_DISTANCE_M:
        return f"farther than {MAX_GOAL_DISTANCE_M:.0f} m from the origin"
    return None
