"""The companion's algorithmic core: one control period, no I/O (SPEC 3).

``telemetry -> state -> reference (planner) -> LQR -> PWM``; the same object runs live,
in lockstep and in replay.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from companion.control import ControlTerms, LqrController, design, saturate
from companion.events import Event
from companion.mission import Mission
from companion.planning.quadrotor import feedforward_wrench, reference_state
from companion.scenario import CompanionScenario, Mode


@dataclass(frozen=True)
class StepOutput:
    """Everything one period decided, for the link and for the recorder."""

    t_s: float
    pwm_norm: np.ndarray  # the command sent, saturated to [0, pwm_max]
    saturated: np.ndarray  # which motors the saturation clipped
    reference: np.ndarray  # flat-output derivatives (5, 3), paper frame
    x_ref: np.ndarray  # expected state (43)
    terms: ControlTerms
    events: tuple[Event, ...]


class CompanionCore:
    def __init__(self, scenario: CompanionScenario) -> None:
        if scenario.mode in (Mode.FTC, Mode.FTC_REPLAN):
            from companion.errors import ConfigError

            raise ConfigError(f"mode {scenario.mode.value} needs the FDD, not built yet")
        self.scenario = scenario
        self.params = scenario.model
        self.mission = Mission(scenario.model, scenario.mission)
        self.controller = LqrController(scenario.model, design(scenario.model, scenario.lqr))
        self._last_t_s: float | None = None
        self._pending_events: list[Event] = []

    def step(self, t_s: float, x: np.ndarray) -> StepOutput:
        """One control period from the measured state ``x`` (12, paper frame) at ``t_s``."""
        dt = self.params.control_period_s if self._last_t_s is None else t_s - self._last_t_s
        self._last_t_s = t_s
        derivs, events = self.mission.reference(t_s)
        events = self._pending_events + events
        self._pending_events = []
        x_ref = reference_state(self.params, derivs)
        terms = self.controller.nominal(x, x_ref, feedforward_wrench(self.params, derivs))
        pwm, clipped = saturate(terms.pwm_nom, self.params.pwm_max_norm)
        self.controller.integrate(x, x_ref, bool(clipped.any()), min(max(dt, 0.0), 0.05))
        return StepOutput(t_s, pwm, clipped, derivs, x_ref, terms, tuple(events))

    def set_goal(self, t_s: float, goal_ned_m: tuple[float, float, float]) -> Event:
        """A goal from the ground station; the event also comes out of the next step."""
        event = self.mission.new_goal(t_s, goal_ned_m, self.mission.limits())
        self._pending_events.append(event)
        return event
