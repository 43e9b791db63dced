"""The companion's algorithmic core: one control period, no I/O (SPEC 3).

``telemetry -> state -> FDD -> decision -> reference (planner) -> LQR -> FTC -> PWM``;
the same object runs live, in lockstep and in replay.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from companion.control import ControlTerms, LqrController, design, saturate
from companion.decision import decide
from companion.errors import InfeasibleError
from companion.events import Event, EventKind
from companion.fdd.diagnosis import Diagnoser, Diagnosis, Phase
from companion.fdd.ukf import Estimate, FaultEstimator
from companion.mission import Mission
from companion.model import ModelParams
from companion.planning.quadrotor import feedforward_wrench, mixer, reference_state
from companion.scenario import CompanionScenario, Mode
from companion.wire import quantize

COMPENSATING = (Mode.FTC, Mode.FTC_REPLAN)


@dataclass(frozen=True)
class StepOutput:
    """Everything one period decided, for the link and for the recorder."""

    t_s: float
    pwm_norm: np.ndarray  # the command sent: compensated, saturated, on the 1 us grid
    saturated: np.ndarray  # which motors the saturation clipped
    reference: np.ndarray  # flat-output derivatives (5, 3), paper frame
    x_ref: np.ndarray  # expected state (43)
    terms: ControlTerms  # u_nom and its parts
    pwm_add: np.ndarray  # u_add of (33) (zero until t_r, and in passive/nominal)
    estimate: Estimate
    gamma_hat: tuple[float, float, float, float] | None  # the Γ̂ in force (None: none yet)
    events: tuple[Event, ...]


def measured_flat_state(p: ModelParams, x: np.ndarray) -> np.ndarray:
    """Flat-output derivatives (5, 3) of the measured state, by inverting (41).

    Position and velocity as measured; x acceleration and jerk ``g theta``, ``g theta_dot``;
    y acceleration and jerk ``-g phi``, ``-g phi_dot``. The vertical acceleration and the
    snaps, which the sensors do not give, are taken as zero.
    """
    g = p.gravity_mps2
    d = np.zeros((5, 3))
    d[0] = x[[0, 2, 4]]
    d[1] = x[[1, 3, 5]]
    d[2, 0], d[3, 0] = g * x[6], g * x[7]
    d[2, 1], d[3, 1] = -g * x[8], -g * x[9]
    return d


class CompanionCore:
    def __init__(self, scenario: CompanionScenario) -> None:
        self.scenario = scenario
        self.params = scenario.model
        self.mode = scenario.mode
        self.mission = Mission(scenario.model, scenario.mission)
        self.controller = LqrController(scenario.model, design(scenario.model, scenario.lqr))
        self.estimator = FaultEstimator(scenario.model, scenario.ukf)
        self.diagnoser = Diagnoser(scenario.diagnosis)
        self.gamma_hat: tuple[float, float, float, float] | None = None
        self.replanned = False
        self._t_frep_s: float | None = None
        self._last_t_s: float | None = None
        self._pending_events: list[Event] = []
        self._last_pwm = np.full(4, scenario.model.hover_pwm_norm)
        self._bumpless_from: np.ndarray | None = None

    def step(self, t_s: float, x: np.ndarray) -> StepOutput:
        """One control period from the measured state ``x`` (12, paper frame) at ``t_s``."""
        p = self.params
        dt = p.control_period_s if self._last_t_s is None else t_s - self._last_t_s
        self._last_t_s = t_s
        events, self._pending_events = self._pending_events, []
        self._x = x
        est = self.estimator.step(x)
        if est.reset is not None:
            events.append(Event(t_s, EventKind.ESTIMATOR_RESET, f"FDD reset: {est.reset}"))
        events.extend(self._diagnose(t_s, est))
        derivs, started = self.mission.reference(t_s)
        events.extend(started)
        x_ref = reference_state(p, derivs)
        wrench_ff = feedforward_wrench(p, derivs)
        if self._bumpless_from is not None and self.gamma_hat is not None:
            # t_r: the feedback has already been fighting the fault; hand over without a jump
            # (the integrators take the nominal wrench that, compensated, gives the last PWM).
            target = mixer(p) @ (np.asarray(self.gamma_hat) * self._bumpless_from)
            self.controller.retarget(x, x_ref, wrench_ff, target)
            self._bumpless_from = None
        terms = self.controller.nominal(x, x_ref, wrench_ff)
        pwm_cmd = terms.pwm_nom
        if self.gamma_hat is not None:
            pwm_cmd = terms.pwm_nom / np.asarray(self.gamma_hat)  # (33)-(34): u_i = u_nom,i / γ̂_i
        pwm, clipped = saturate(pwm_cmd, p.pwm_max_norm)
        pwm = quantize(pwm, p.pwm_max_norm)
        self.estimator.commanded(pwm)
        self._last_pwm = pwm
        self.controller.integrate(x, x_ref, bool(clipped.any()), min(max(dt, 0.0), 0.05))
        return StepOutput(
            t_s,
            pwm,
            clipped,
            derivs,
            x_ref,
            terms,
            pwm_cmd - terms.pwm_nom,
            est,
            self.gamma_hat,
            tuple(events),
        )

    def _diagnose(self, t_s: float, est: Estimate) -> list[Event]:
        events = []
        phase = self.diagnoser.update(t_s, est.w_hat)
        if phase is Phase.DETECTED:
            motors = ", ".join(str(m) for m in self.diagnoser.motors)
            w = max(est.w_hat)
            events.append(
                Event(
                    t_s, EventKind.FAULT_DETECTED, f"fault detected: motor {motors} (w_hat {w:.2f})"
                )
            )
        elif phase is Phase.DIAGNOSED:
            d = self.diagnoser.diagnosis
            assert d is not None
            text = ", ".join(
                f"motor {m} loss {w:.2f}" for m, w in zip(d.motors, d.losses, strict=True)
            )
            events.append(Event(t_s, EventKind.FAULT_DIAGNOSED, f"fault diagnosed: {text}"))
        d = self.diagnoser.diagnosis
        if (
            d is not None
            and self.gamma_hat is None
            and self.mode in COMPENSATING
            and t_s >= d.t_diagnose_s + self.scenario.ftc_delay_s
        ):
            events.extend(self._reconfigure(t_s, d))
        return events

    def _reconfigure(self, t_s: float, d: Diagnosis) -> list[Event]:
        """t_r: apply the compensation and, in ftc+replan, decide on the reference."""
        self.gamma_hat = d.gamma
        if self.scenario.bumpless:
            self._bumpless_from = self._last_pwm.copy()
        gamma = ", ".join(f"{g:.2f}" for g in d.gamma)
        events = [Event(t_s, EventKind.FTC_ON, f"FTC on: gamma_hat {gamma}")]
        if self.mode is not Mode.FTC_REPLAN:
            return events
        mission = self.mission
        if mission.pending:  # diagnosed before the move: plan it under (30) from the start
            mission.gamma = d.gamma
            self.replanned = True
            events.append(
                Event(t_s, EventKind.REPLAN, "re-plan: the move will be planned under (30)")
            )
            return events
        traj = mission.trajectory(t_s)
        if traj is None:
            return events
        post = mission.limits(d.gamma)
        try:
            dec = decide(
                self.params,
                self.scenario.replan,
                traj,
                t_s,
                (
                    measured_flat_state(self.params, self._x),
                    mission.active(t_s).reference.derivs(t_s),
                ),
                mission.goal_xyz,
                post,
            )
        except InfeasibleError as exc:
            events.append(Event(t_s, EventKind.CONTINUE, f"continue (no feasible re-plan): {exc}"))
            return events
        c = dec.certificate
        if not dec.replan:
            events.append(
                Event(
                    t_s,
                    EventKind.CONTINUE,
                    f"continue: {dec.reason}, least margin {min(c.margins.values()):.4f}",
                    c,
                )
            )
            return events
        mission.replace_from(t_s, dec.segments)
        mission.gamma = d.gamma
        self.replanned = True
        self._t_frep_s = c.t_f_s
        assert dec.strategy is not None and dec.arrival_s is not None
        events.append(
            Event(
                t_s,
                EventKind.REPLAN,
                f"re-plan ({dec.strategy.value}): {dec.reason}; t_frep {c.t_f_s:.2f}s, "
                f"arrive at {dec.arrival_s:.2f}s",
                c,
            )
        )
        return events

    @property
    def t_frep_s(self) -> float | None:
        """Duration of the re-planned move (the paper's t_frep - t_r); a move planned under
        (30) because the fault came before it counts, with its own t_f."""
        if self._t_frep_s is None and self.replanned and self.mission.plan is not None:
            return self.mission.plan.certificate.t_f_s
        return self._t_frep_s

    def set_goal(self, t_s: float, goal_ned_m: tuple[float, float, float]) -> Event:
        """A goal from the ground station; the event also comes out of the next step."""
        event = self.mission.new_goal(t_s, goal_ned_m)
        self._pending_events.append(event)
        return event
