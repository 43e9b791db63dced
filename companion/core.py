"""The companion's algorithmic core: one control period, no I/O (SPEC 3).

``telemetry -> state -> FDD -> decision -> reference (planner) -> LQR -> FTC -> PWM``;
the same object runs live, in lockstep and in replay.
"""

from __future__ import annotations

import math
from concurrent.futures import Executor, Future
from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np

from companion.allocation import YAW_DIRECTION, allocate, ceiling, shift_window
from companion.control import (
    YAW_INTEGRATOR,
    ControlTerms,
    FeedbackAsk,
    LqrController,
    LqrGains,
    design,
)
from companion.decision import Decision, Segment, Situation, damped_stop, decide
from companion.errors import InfeasibleError, UnflyableStartError
from companion.events import Event, EventKind
from companion.fdd.diagnosis import Diagnoser, Diagnosis, Phase
from companion.fdd.evidence import LINK_GOOD_SHARE, LINK_MIN_SHARE, LinkQuality
from companion.fdd.ukf import Estimate, FaultEstimator
from companion.frames import ned_to_xyz
from companion.heading import to_heading_frame
from companion.mission import Mission, plan_from_reference, plan_landing
from companion.model import ModelParams
from companion.planning.certificate import Certificate
from companion.planning.planner import Plan
from companion.planning.quadrotor import Limits, feedforward_wrench, mixer, reference_state
from companion.pwm import sent
from companion.recovery import Recovery
from companion.replan_config import AllocationKind
from companion.requests import (
    GoTo,
    Land,
    Request,
    SetParam,
    StartRoute,
    Terminate,
    UploadRoute,
    Waypoint,
)
from companion.safety import CrashDetector
from companion.scenario import CompanionScenario, Mode
from companion.state import IDPH, IDPS, IDTH, IPH, IPS, ITH, IZ, POSITION, VELOCITY
from companion.stopping import StoppingReference
from companion.tunables import BY_NAME

COMPENSATING = (Mode.FTC, Mode.FTC_REPLAN)


@dataclass(frozen=True)
class StepOutput:
    """Everything one period decided, for the link and for the recorder."""

    t_s: float
    pwm_norm: np.ndarray  # the command sent: compensated, saturated, on the 1 us grid
    pwm_us: list[int]  # the same on the wire (SPEC 2.2)
    saturated: np.ndarray  # which motors the saturation clipped
    reference: np.ndarray  # flat-output derivatives (5, 3), paper frame
    x_ref: np.ndarray  # expected state (43)
    terms: ControlTerms  # u_nom and its parts
    pwm_add: np.ndarray  # u_add of (33) (zero until t_r, and in passive/nominal)
    estimate: Estimate
    gamma_hat: tuple[float, float, float, float] | None  # the Γ̂ in force (None: none yet)
    events: tuple[Event, ...]
    yaw_shift: float = 0.0  # the yaw-last allocation's shift (effective PWM; 0: none)
    thrust_shift: float = 0.0  # what it took off each motor's thrust (effective PWM; 0: none)


def measured_flat_state(p: ModelParams, x: np.ndarray) -> np.ndarray:
    """Flat-output derivatives (5, 3) of the measured state, by inverting (41).

    Position and velocity as measured; x acceleration and jerk ``g theta``, ``g theta_dot``;
    y acceleration and jerk ``-g phi``, ``-g phi_dot``. The vertical acceleration and the
    snaps, which the sensors do not give, are taken as zero.
    """
    g = p.gravity_mps2
    d = np.zeros((5, 3))
    d[0] = x[POSITION]
    d[1] = x[VELOCITY]
    d[2, 0], d[3, 0] = g * x[ITH], g * x[IDTH]
    d[2, 1], d[3, 1] = -g * x[IPH], -g * x[IDPH]
    return d


def _assumed(cert: Certificate, post: Limits) -> str:
    """What a decision assumed: the reserve on the weakest motor, the error at t_r."""
    fb = cert.feedback
    assert fb is not None
    weakest = int(np.argmin(post.gamma))
    return (
        f"reserve {post.pwm_reserve[weakest]:.4f} on motor {weakest + 1}, "
        f"error {fb.position_error_m * 100:.1f} cm"
    )


GROUND_CONTACT_M = 0.02  # measured height below which the vehicle touches the ground
UNTRUSTED_AFTER_GROUND_S = 1.0
FORECAST_DT_S = 0.01  # grid of the feedback forecast at t_r
FORECAST_SETTLE_S = 2.0  # the forecast runs on this long after the reference comes to rest
FORECAST_MAX_S = 20.0
Planned = GoTo | Land | StartRoute  # the requests that are planned beside the loop in real time
SUPERSEDED = "superseded by a later request"  # a request still being planned
GOAL_LEAD_S = 0.25  # real time: a goal is planned beside the loop from the reference this far on
MAX_INTEGRATION_STEP_S = 0.05  # a gap in the telemetry never winds the integrators up further
LANDED_M = 0.05  # a landing's reference at rest and the vehicle this low: motors stop


class _Unsettled(NamedTuple):
    """What a step leaves to :meth:`CompanionCore.settle`: the PWM sent, for the motor lag,
    and the integrators' step (:meth:`LqrController.integrate`'s arguments)."""

    pwm: np.ndarray
    x: np.ndarray
    x_ref: np.ndarray
    hold: bool
    dt_s: float
    yaw_given_up_nm: float
    thrust_given_up_n: float


@dataclass(frozen=True)
class _Search:
    """A decision asked for at t_r: answered at once, or later from beside the loop."""

    t_r_s: float
    post: Limits
    integrators_at_tr: np.ndarray
    revision: int  # the mission's reference it was made on
    future: Future[Decision]
    levelled: bool = False  # asked at the end of a recovery (failing: the paper's stop)


@dataclass(frozen=True)
class _Goal:
    """A ground station's goal, landing or mission start planned beside the loop (real
    time), from the reference at ``from_s`` under ``limits``; ``answer`` is what the
    request returned."""

    asked_s: float
    from_s: float
    request: Planned
    to_ned_m: tuple[float, float, float] | None  # where it goes (None: a landing)
    revision: int
    limits: Limits
    plan: Future[Plan]
    answer: Future[Event]

    def answered(self, event: Event) -> Event:
        """``event`` marked as this goal's answer (the replay of a real-time log reads it)."""
        event = replace(
            event, text=f"{event.text} [planned from the reference at {self.from_s:.3f}s, "
            f"asked at {self.asked_s:.3f}s]",
        )  # fmt: skip
        self.answer.set_result(event)
        return event


def _goal_of(
    req: GoTo | StartRoute, route: tuple[Waypoint, ...]
) -> tuple[float, float, float] | None:
    """Where a goal or a mission start goes (None: the mission has no such item)."""
    if isinstance(req, GoTo):
        return req.goal_ned_m
    return route[req.first].goal_ned_m if 0 <= req.first < len(route) else None


def _refusal(t_s: float, req: Planned, why: str) -> Event:
    """A request planned beside the loop, refused: as :meth:`Mission.new_goal`,
    :meth:`Mission.land` and :meth:`Mission.start_route` refuse theirs."""
    if isinstance(req, Land):
        return Event(t_s, EventKind.REQUEST_REFUSED, f"land refused: {why}")
    if isinstance(req, StartRoute):
        return Event(t_s, EventKind.REQUEST_REFUSED, f"mission start refused: {why}")
    return Event(t_s, EventKind.GOAL_REFUSED, f"goal refused: {why}")


class CompanionCore:
    def __init__(
        self,
        scenario: CompanionScenario,
        gains: LqrGains | None = None,
        searches: Executor | None = None,
    ) -> None:
        """``gains``: the LQR design of ``scenario`` made elsewhere (a cache, the core this
        one replaces); None designs it here. ``searches``: where the decision at t_r (the
        check (28) and the search for a re-plan) runs; None (lockstep) inside the period,
        an executor (real time) beside the loop, which flies on meanwhile with the
        compensation in force and takes the answer, made on the state at t_r, in the
        period it is in."""
        self.scenario = scenario
        self.searches = searches
        self._search: _Search | None = None
        self._goal: _Goal | None = None  # a ground station's request being planned beside the loop
        self.params = scenario.model
        self.mode = scenario.mode
        self.mission = Mission(scenario.model, scenario.mission, scenario.replan.pwm_reserve)
        if gains is None:
            gains = design(scenario.model, scenario.lqr)
        self.controller = LqrController(scenario.model, gains)
        self.estimator = FaultEstimator(scenario.model, scenario.ukf)
        self.diagnoser = Diagnoser(scenario.diagnosis)
        self.crash = CrashDetector(scenario.crash)
        self.link_quality = LinkQuality(scenario.model.control_period_s)
        self.link_too_poor = False  # no new detection while it is (fdd/evidence.py)
        self.gamma_hat: tuple[float, float, float, float] | None = None
        self.replanned = False
        self._applied: Diagnosis | None = None  # the diagnosis the compensation follows
        self._t_frep_s: float | None = None
        self._last_t_s: float | None = None
        self._pending_events: list[Event] = []
        self._last_pwm = np.full(4, scenario.model.hover_pwm_norm)
        self._untrusted_until_s = -math.inf  # no new detection before (ground contact)
        self.cut: str | None = None  # why the motors are stopped on request (landed, ...)
        # Yaw torque (N m) per unit of the allocation's shift: (37) along (1, 1, -1, -1).
        self._yaw_torque_nm = float((mixer(scenario.model) @ YAW_DIRECTION)[3])
        self._thrust_n = float((mixer(scenario.model) @ np.ones(4))[0])  # per effective PWM
        # The most yaw shift a post-fault plan of this flight counts on: the allocation
        # grants it past the yaw limit (allocation.shift_window).
        self._plans_shift = 0.0
        self._recovery: Recovery | None = None  # levelling first (companion/recovery.py)
        # A levelled vehicle stopped while it spins keeps yaw free until the spin is slower
        # than the yaw limit (stopping the spin would cost thrust it has not got).
        self._spinning_stop = False
        self._unsettled: _Unsettled | None = None  # the last step's rest (settle)

    def step(self, t_s: float, x: np.ndarray) -> StepOutput:
        """One control period from the measured state ``x`` (12, paper frame) at ``t_s``."""
        self.settle()
        p = self.params
        first = self._last_t_s is None
        dt = p.control_period_s if self._last_t_s is None else t_s - self._last_t_s
        self._last_t_s = t_s
        events, self._pending_events = self._pending_events, []
        if first:  # a companion restarted in flight picks the vehicle up where it is
            events.extend(self.mission.join(t_s, measured_flat_state(p, x)))
        est = self.estimator.step(x, None if first else dt)
        if est.reset is not None:
            events.append(Event(t_s, EventKind.ESTIMATOR_RESET, f"FDD reset: {est.reset}"))
        events.extend(self._link_events(t_s))
        # a ground station's request first: asked after the decision's search began, it is
        # the later wish, and the decision, made on the reference it replaces, is dropped
        if self._goal is not None and self._goal.plan.done():
            events.append(self._take_goal(t_s, self._goal))
        if self._search is not None and self._search.future.done():
            events.append(self._conclude(t_s, self._search))
        events.extend(self._diagnosis_events(t_s, x, est))
        events.extend(self.mission.advance(t_s, x[POSITION]))
        derivs, started = self.mission.reference(t_s)
        events.extend(started)
        x_ref = reference_state(p, derivs)
        due = self._due_diagnosis(t_s)
        if due is not None:  # t_r: compensate, hand over, decide on the reference
            events.extend(self._reconfigure(t_s, due, x, derivs))
            derivs = self.mission.reference_at(t_s)
            x_ref = reference_state(p, derivs)
        if self._recovery is not None and self.motors_stopped:
            self._recovery = None  # nothing left to level
        if self._recovery is not None:  # level first: the reference follows the vehicle
            events.extend(self._recover(t_s, x))
            derivs = self._flown(t_s, x)
            x_ref = reference_state(p, derivs)
        xc, x_ref_c, ff_c = self._control_frame(x, derivs, x_ref)
        terms = self.controller.nominal(xc, x_ref_c, ff_c)
        pwm_cmd = terms.pwm_nom
        yaw_shift = thrust_shift = 0.0
        if self.gamma_hat is not None:
            pwm_nom, gamma = terms.pwm_nom, np.asarray(self.gamma_hat)
            if self._yaw_last and not self.motors_stopped:  # beyond the paper: yaw first
                window = shift_window(
                    float(x[IPS]),
                    float(x[IDPS]),
                    self._yaw_limit_rad,
                    pwm_nom,
                    self._plans_shift,
                )
                if abs(x[IDPS]) < self._yaw_limit_rad:
                    self._spinning_stop = False
                if self._recovery is not None or self._spinning_stop:
                    window = (-math.inf, math.inf)  # yaw given up as it must be
                alloc = allocate(pwm_nom, gamma, self._ceiling, *window)
                pwm_nom, yaw_shift, thrust_shift = (
                    alloc.pwm_nom,
                    alloc.yaw_shift,
                    alloc.thrust_shift,
                )
            pwm_cmd = pwm_nom / gamma  # (33)-(34): u_i = u_nom,i / γ̂_i
        if self.mission.landing and self.cut is None and self._landed(t_s, x):
            self.cut = "landed"
            events.append(Event(t_s, EventKind.LANDED, "landed: motors stopped"))
        crash = self.crash.update(t_s, x, x_ref) if self.cut is None else None
        if crash is not None:
            events.append(Event(t_s, EventKind.CRASH, f"crash: motors cut ({crash})"))
        if self.motors_stopped:
            pwm_cmd = np.zeros(4)  # lost control (never spin up a vehicle on its back), or asked
        pwm, pwm_us, clipped, any_clipped = sent(pwm_cmd, p.pwm_max_norm)  # as the plant has it
        self._last_pwm = pwm
        hold = any_clipped or self.motors_stopped  # anti-windup, or stopped
        dt_int = min(max(dt, 0.0), MAX_INTEGRATION_STEP_S)
        self._unsettled = _Unsettled(
            pwm,
            xc,
            x_ref_c,
            hold,
            dt_int,
            -yaw_shift * self._yaw_torque_nm,
            thrust_shift * self._thrust_n,
        )
        return StepOutput(
            t_s,
            pwm,
            pwm_us,
            clipped,
            derivs,
            x_ref,
            terms,
            pwm_cmd - terms.pwm_nom,
            est,
            self.gamma_hat,
            tuple(events),
            yaw_shift,
            thrust_shift,
        )

    def settle(self) -> None:
        """The rest of the period :meth:`step` decided, which its command does not wait for:
        the estimator's motor lag advanced under the PWM sent and the integrators' step
        (anti-windup). The session calls it once the command is out; :meth:`step`,
        :meth:`prepare` and :meth:`request` call it first if it was not, so nothing sees
        the core in between."""
        u, self._unsettled = self._unsettled, None
        if u is None:
            return
        self.estimator.commanded(u.pwm)
        self.controller.integrate(
            u.x, u.x_ref, u.hold, u.dt_s, u.yaw_given_up_nm, u.thrust_given_up_n
        )

    def prepare(self) -> None:
        """Work for the next period that needs no new state, done once the command is out
        (while the plant steps): the estimator's next gain, and the mission's move if it
        starts then (:meth:`Mission.plan_ahead`); in real time the next move (the mission's,
        a route's leg) is handed to ``searches`` instead, well before it starts
        (:meth:`Mission.plan_next_beside`). Optional: :meth:`step` gives the same output
        without it."""
        self.settle()
        self.estimator.prepare()
        if self.searches is not None:  # real time: the next move, beside the loop
            self.mission.plan_next_beside(self.searches.submit)
        elif self._last_t_s is not None:  # by the next period, with half of one for rounding
            self.mission.plan_ahead(self._last_t_s + 1.5 * self.params.control_period_s)

    @property
    def _yaw_last(self) -> bool:
        """The yaw-last allocation is in force (ftc+replan, from t_r on)."""
        return (
            self.mode is Mode.FTC_REPLAN
            and self.gamma_hat is not None
            and self.scenario.replan.allocation is AllocationKind.YAW_LAST
        )

    @property
    def _yaw_limit_rad(self) -> float:
        return math.radians(self.scenario.replan.yaw_limit_deg)

    @property
    def _ceiling(self) -> float:
        return ceiling(self.params.pwm_max_norm)

    @property
    def motors_stopped(self) -> bool:
        return self.crash.reason is not None or self.cut is not None

    def _landed(self, t_s: float, x: np.ndarray) -> bool:
        return bool(self.mission.rest_at_s() <= t_s and x[IZ] < LANDED_M)

    def _diagnosis_events(self, t_s: float, x: np.ndarray, est: Estimate) -> list[Event]:
        """Run the decision rule on the estimate; an event when its phase changes."""
        if x[IZ] < GROUND_CONTACT_M:  # (36) has no ground: the estimates mean nothing there
            self._untrusted_until_s = t_s + UNTRUSTED_AFTER_GROUND_S
        trusted = t_s >= self._untrusted_until_s and not self.link_too_poor
        phase = self.diagnoser.update(t_s, est.w_hat, trusted)
        first = not self.diagnoser.history
        if phase is Phase.DETECTED:
            motors = ", ".join(str(m) for m in self.diagnoser.motors)
            what = "fault detected" if first else "fault change detected"
            w = max(est.w_hat[m - 1] for m in self.diagnoser.motors)
            return [Event(t_s, EventKind.FAULT_DETECTED, f"{what}: motor {motors} (w_hat {w:.2f})")]
        if phase is Phase.DIAGNOSED:
            d = self.diagnoser.diagnosis
            assert d is not None
            text = ", ".join(
                f"motor {m} loss {w:.2f}" for m, w in zip(d.motors, d.losses, strict=True)
            )
            return [Event(t_s, EventKind.FAULT_DIAGNOSED, f"fault diagnosed: {text or 'none'}")]
        return []

    def _link_events(self, t_s: float) -> list[Event]:
        """Whether the samples still come often enough to be evidence (fdd/evidence.py)."""
        share = self.link_quality.sample(t_s)
        poor = share < (LINK_GOOD_SHARE if self.link_too_poor else LINK_MIN_SHARE)
        if poor == self.link_too_poor:
            return []
        self.link_too_poor = poor
        if poor:
            text = f"link too poor to diagnose: {share:.0%} of samples in the last second"
        else:
            text = f"link good enough to diagnose again: {share:.0%} of samples"
        return [Event(t_s, EventKind.LINK_QUALITY, text)]

    def _due_diagnosis(self, t_s: float) -> Diagnosis | None:
        """A diagnosis the compensation does not follow yet, once ``ftc_delay_s`` has passed."""
        d = self.diagnoser.diagnosis
        if (
            d is None
            or d is self._applied
            or self.mode not in COMPENSATING
            or t_s < d.t_diagnose_s + self.scenario.ftc_delay_s
        ):
            return None
        return d

    def _reconfigure(
        self, t_s: float, d: Diagnosis, x: np.ndarray, derivs: np.ndarray
    ) -> list[Event]:
        """t_r: apply the compensation and, in ftc+replan, decide on the reference."""
        self._applied = d
        self.gamma_hat = d.gamma
        self._search = None  # a search for the diagnosis before is out of date
        integrators_at_tr = self.controller.xi.copy()
        if self.scenario.bumpless:
            # The feedback has already been fighting the fault; hand over without a jump
            # (on the reference being flown: while levelling, the levelling's).
            self._hand_over(x, self._flown(t_s, x) if self._recovery is not None else derivs)
        gamma = ", ".join(f"{g:.2f}" for g in d.gamma)
        events = [Event(t_s, EventKind.FTC_ON, f"FTC on: gamma_hat {gamma}")]
        if self.mode is not Mode.FTC_REPLAN:
            return events
        mission = self.mission
        mission.gamma = d.gamma  # every plan from now on is made under (30)
        if self._yaw_last:
            mission.yaw_shift_max = self.scenario.replan.yaw_shift_share * self.params.pwm_max_norm
            self._plans_shift = max(self._plans_shift, mission.yaw_shift_max)
        if mission.pending:  # diagnosed before the move: plan it under (30) from the start
            self.replanned = True
            events.append(
                Event(t_s, EventKind.REPLAN, "re-plan: the move will be planned under (30)")
            )
        events.extend(self._decide(t_s, x, derivs, integrators_at_tr))
        return events

    def _control_frame(
        self, x: np.ndarray, derivs: np.ndarray, x_ref: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """State, reference state ``x_ref`` (of ``derivs``) and the feed-forward (44) as the
        LQR takes them: turned into the heading frame while the yaw-last allocation lets
        the vehicle yaw."""
        if not self._yaw_last:
            return x, x_ref, feedforward_wrench(self.params, derivs)
        xh, dh = to_heading_frame(x, derivs)
        return xh, reference_state(self.params, dh), feedforward_wrench(self.params, dh)

    def _hand_over(self, x: np.ndarray, derivs: np.ndarray) -> None:
        """Bumpless transfer: the integrators take the nominal wrench that, compensated by
        the Γ̂ now in force, repeats the last PWM sent."""
        assert self.gamma_hat is not None
        p = self.params
        target = mixer(p) @ (np.asarray(self.gamma_hat) * self._last_pwm)
        yaw = float(self.controller.xi[YAW_INTEGRATOR])
        xc, x_ref, ff = self._control_frame(x, derivs, reference_state(p, derivs))
        self.controller.retarget(xc, x_ref, ff, target)
        if self._yaw_last:
            # Yaw is not handed over: what the fault did to yaw before t_r (the yaw torque of
            # a weak motor) would stay in the integrator as a bias that only the damaged
            # motor's pair can unwind, and the allocation gives that pair's room to thrust.
            self.controller.xi[YAW_INTEGRATOR] = yaw

    def _decide(
        self,
        t_s: float,
        x: np.ndarray,
        derivs: np.ndarray,
        integrators_at_tr: np.ndarray,
        levelled: bool = False,
    ) -> list[Event]:
        """(28) with the feedback on the remaining reference; continue or re-plan. The
        feedback is forecast from the error in the frame the LQR works in, by the
        decision, which runs here, or beside the loop (``searches``) on a snapshot of the
        reference and the error, and :meth:`_conclude` takes its answer. ``levelled``: asked
        at the end of a recovery (its answer failing, the paper's stop follows)."""
        mission, p = self.mission, self.params
        horizon = min(max(mission.rest_at_s() - t_s, 0.0) + FORECAST_SETTLE_S, FORECAST_MAX_S)
        xc, x_ref, _ = self._control_frame(x, derivs, reference_state(p, derivs))
        situation = Situation(
            t_s,
            measured_flat_state(p, x),
            mission.reference_at(t_s),
            mission.trajectory(t_s),
            mission.snapshot().reference_many,
            FeedbackAsk(
                self.controller.gains, xc - x_ref, self.controller.xi.copy(), horizon, FORECAST_DT_S
            ),
        )
        post = mission.limits()
        args = (p, self.scenario.replan, situation, mission.target_xyz.copy(), post)
        if self.searches is not None:
            running = self.searches.submit(decide, *args)
            self._search = _Search(
                t_s, post, integrators_at_tr, mission.revision, running, levelled
            )
            return []
        future: Future[Decision] = Future()
        try:
            future.set_result(decide(*args))
        except InfeasibleError as exc:
            future.set_exception(exc)
        asked = _Search(t_s, post, integrators_at_tr, mission.revision, future, levelled)
        return [self._conclude(t_s, asked)]

    def _conclude(self, t_s: float, done: _Search) -> Event:
        """Take a finished decision at ``t_s`` (t_r itself unless it ran beside the loop).

        A re-plan from the measured state leaves the LQR no error to hide, so it is not
        handed over: the integrators go back to what they held at t_r. (A hand-over would
        write into them what the saturated motor delivered before t_r, a torque bias the
        new reference then drags along while it drains.)"""
        self._search = None
        mission, late = self.mission, ""
        if t_s > done.t_r_s:  # beside the loop: say on what state, and how late
            late = f" [on the state at {done.t_r_s:.3f}s, in force {t_s - done.t_r_s:.3f}s later]"
            stale = self._stale(done)
            if stale:
                return Event(t_s, EventKind.CONTINUE, f"decision dropped: {stale}{late}")
        try:
            dec = done.future.result()
        except InfeasibleError as exc:
            if done.levelled:
                return self._stop_next(t_s, f"no re-plan fits ({exc}){late}")
            if isinstance(exc, UnflyableStartError):
                return self._start_recovery(t_s, done, f"{exc}{late}")
            return Event(t_s, EventKind.CONTINUE, f"continue (no feasible re-plan): {exc}{late}")
        except Exception as exc:  # beside the loop, a bug must not stop the flight
            if not late:
                raise
            why = f"{type(exc).__name__}: {exc}"
            if done.levelled:
                return self._stop_next(t_s, f"decision failed ({why}){late}")
            return Event(t_s, EventKind.CONTINUE, f"decision failed ({why}){late}")
        self._recovery = None
        c = dec.certificate
        assumed = _assumed(c, done.post)
        if not dec.replan:
            text = f"continue: {dec.reason}, least margin {min(c.margins.values()):.4f}"
            return Event(t_s, EventKind.CONTINUE, f"{text} ({assumed}){late}", c)
        mission.replace_from(done.t_r_s, dec.segments)
        # A later round of the search may count on more shift than the mission's (twice it).
        self._plans_shift = max(self._plans_shift, c.yaw_shift_max)
        if dec.from_measured:
            self.controller.xi[:] = done.integrators_at_tr
        self.replanned = True
        if not mission.pending:  # a re-plan of the hold before the move is not the move's
            self._t_frep_s = c.t_f_s
        assert dec.strategy is not None and dec.arrival_s is not None
        stop = ""
        if dec.stop is not None:
            stop = (
                f"; stop {dec.stop.t_f_s:.2f}s, pitch up to {dec.stop.peak_pitch_deg:.1f} deg "
                f"(bound {dec.stop.theta_max_deg:.1f})"
            )
        return Event(
            t_s,
            EventKind.REPLAN,
            f"re-plan ({dec.strategy.value}): {dec.reason} ({assumed}); "
            f"t_frep {c.t_f_s:.2f}s, arrive at {dec.arrival_s:.2f}s{stop}{late}",
            c,
        )

    def _start_recovery(self, t_s: float, done: _Search, why: str) -> Event:
        """No plan can start from where the vehicle is: level it first, at the height the
        reference had at t_r, with the integrators it had then (companion/recovery.py)."""
        height = float(self.mission.reference_at(done.t_r_s)[0, 2])
        self._recovery = Recovery(t_s, height)
        self.controller.xi[:] = done.integrators_at_tr
        return Event(
            t_s, EventKind.RECOVER, f"recover: level and hold {height:.2f} m first ({why})"
        )

    def _flown(self, t_s: float, x: np.ndarray) -> np.ndarray:
        """The reference flown now: the levelling's while it lasts, else the mission's."""
        rec = self._recovery
        if rec is None:
            return self.mission.reference_at(t_s)
        return rec.reference(x, self.params.gravity_mps2, turned=self._yaw_last)

    def _recover(self, t_s: float, x: np.ndarray) -> list[Event]:
        """While levelling: once level, decide again from here, or (spinning faster than
        the yaw limit, or no re-plan fitting) take the paper's stop from here."""
        rec = self._recovery
        assert rec is not None
        if self._search is not None:
            return []
        if rec.stop_why is None and not rec.level(t_s, x):
            return []
        if rec.stop_why is None and abs(x[IDPS]) >= self._yaw_limit_rad:
            return [self._stop_levelled(t_s, x, f"spinning at {math.degrees(x[IDPS]):.0f} deg/s")]
        events: list[Event] = []
        if rec.stop_why is None:
            derivs = self.mission.reference_at(t_s)
            events = self._decide(t_s, x, derivs, self.controller.xi.copy(), levelled=True)
        rec = self._recovery
        if rec is not None and rec.stop_why is not None and self._search is None:
            events.append(self._stop_levelled(t_s, x, rec.stop_why))
        return events

    def _stop_next(self, t_s: float, why: str) -> Event:
        """The decision after a recovery found nothing: the paper's stop comes next, from
        the state of the period it is taken in."""
        assert self._recovery is not None
        self._recovery = replace(self._recovery, stop_why=why)
        return Event(t_s, EventKind.CONTINUE, f"levelled: {why}; the paper's stop follows")

    def _stop_levelled(self, t_s: float, x: np.ndarray, why: str) -> Event:
        """After a recovery with no re-plan: the paper's stop from the state ``x`` at
        ``t_s`` at the held height, the hold, the rest-to-rest plan under (30); if no plan
        fits from the rest point, the stop alone (the vehicle then holds where it rests)."""
        rec = self._recovery
        assert rec is not None
        mission = self.mission
        p0, v0 = rec.stop_from(x)
        cfg = self.scenario.replan
        self._recovery = None
        self._spinning_stop = abs(x[IDPS]) >= self._yaw_limit_rad
        self.replanned = True
        try:
            segments, plan = damped_stop(
                self.params, cfg, t_s, p0, v0, mission.target_xyz.copy(), mission.limits()
            )
        except InfeasibleError as exc:
            stop = StoppingReference(t_s, p0, v0, cfg.stop_omega_radps)
            mission.replace_from(t_s, (Segment(t_s, stop),))
            return Event(t_s, EventKind.REPLAN, f"re-plan (levelled, stop only): {why}; {exc}")
        mission.replace_from(t_s, segments)
        if not mission.pending:  # as in _conclude: a hold's re-plan is not the move's
            self._t_frep_s = plan.certificate.t_f_s
        return Event(
            t_s,
            EventKind.REPLAN,
            f"re-plan (levelled, stop): {why}; t_frep {plan.certificate.t_f_s:.2f}s, "
            f"arrive at {plan.trajectory.t_end_s:.2f}s",
            plan.certificate,
        )

    def _stale(self, done: _Search) -> str:
        """Why a decision made beside the loop no longer applies ('' if it does): the
        reference changed meanwhile (a goal, a route, a landing, the move's start; all
        planned under (30) already), or the motors were stopped."""
        if self.motors_stopped:
            return "the motors are stopped"
        if self.mission.revision != done.revision:
            return "the reference changed while it was made"
        return ""

    @property
    def t_frep_s(self) -> float | None:
        """Duration of the re-planned move (the paper's t_frep - t_r); a move planned under
        (30) because the fault came before it counts, with its own t_f."""
        if self._t_frep_s is None and self.replanned and self.mission.plan is not None:
            return self.mission.plan.certificate.t_f_s
        return self._t_frep_s

    def request(self, t_s: float, req: Request) -> Event | Future[Event]:
        """A ground station's request (companion/requests.py), carried out or refused; the
        event also comes out of the next step. With ``searches`` (real time) a goal, a
        landing or a mission start is planned beside the loop instead, from the reference
        :data:`GOAL_LEAD_S` on (a plan under the post-fault bounds takes 6-50 ms, periods of
        the loop): the answer is then a future, which the step that takes the plan
        completes (:meth:`_take_goal`)."""
        self.settle()
        if self.searches is not None and isinstance(req, Planned) and self._flyable(req):
            return self._goal_beside(t_s, req)
        event = self._carry_out(t_s, req)
        self.report(event)
        return event

    def _flyable(self, req: Planned) -> bool:
        """Whether :meth:`_carry_out` would plan ``req`` rather than answer it at once."""
        if self.motors_stopped or self._recovery is not None:
            return False
        if isinstance(req, Land):  # a goal still being planned would end the landing
            return not self.mission.landing or self._goal is not None
        if isinstance(req, StartRoute):
            return 0 <= req.first < len(self.mission.route)
        return self.mission.goal_problem(req.goal_ned_m) is None

    def _goal_beside(self, t_s: float, req: Planned) -> Future[Event]:
        assert self.searches is not None
        if self._goal is not None:  # the latest request is the one wanted
            self._goal.plan.cancel()  # not planned at all if it has not started
            self.report(self._goal.answered(_refusal(t_s, self._goal.request, SUPERSEDED)))
        m, from_s = self.mission, t_s + GOAL_LEAD_S
        now, limits = m.reference_at(from_s), m.limits()
        ned = None if isinstance(req, Land) else _goal_of(req, m.route)
        if ned is None:
            plan = self.searches.submit(plan_landing, self.params, from_s, now, limits)
        else:
            goal = np.array(ned_to_xyz(*ned))
            plan = self.searches.submit(plan_from_reference, self.params, from_s, now, goal, limits)
        self._goal = _Goal(t_s, from_s, req, ned, m.revision, limits, plan, Future())
        return self._goal.answer

    def _take_goal(self, t_s: float, g: _Goal) -> Event:
        """A request planned beside the loop: flown from ``g.from_s`` on (the reference until
        then kept as it was planned from), or refused if what it was planned from has
        changed meanwhile or its plan came after its start."""
        self._goal = None
        why = self._goal_stale(t_s, g)
        if why:
            return g.answered(_refusal(t_s, g.request, why))
        if isinstance(g.request, Land):
            return g.answered(self.mission.land(t_s, g.plan.result, g.from_s))
        if isinstance(g.request, StartRoute):
            return g.answered(self.mission.start_route(t_s, g.request.first, g.plan.result))
        return g.answered(self.mission.new_goal(t_s, g.request.goal_ned_m, g.plan.result))

    def _goal_stale(self, t_s: float, g: _Goal) -> str:
        error = g.plan.exception()
        if error is not None and not isinstance(error, InfeasibleError):
            # beside the loop, a bug must not stop the flight (new_goal refuses the others)
            return f"its planning failed ({type(error).__name__}: {error})"
        if self.motors_stopped:
            return "the motors are stopped"
        if self._recovery is not None:
            return "levelling the vehicle first; ask again once it is level"
        if self.mission.revision != g.revision:
            return "the reference changed while it was planned; ask again"
        if (
            isinstance(g.request, StartRoute)
            and _goal_of(g.request, self.mission.route) != g.to_ned_m
        ):
            return "the mission changed while it was planned; ask again"
        if self.mission.limits() != g.limits:
            return "the bounds changed while it was planned (a diagnosis); ask again"
        if t_s > g.from_s:  # the old reference has been flown past where the plan starts
            return f"planned too late ({t_s - g.from_s:.3f} s after its start); ask again"
        return ""

    def _carry_out(self, t_s: float, req: Request) -> Event:
        if isinstance(req, Terminate):
            if self.motors_stopped:
                return Event(t_s, EventKind.REQUEST_REFUSED, "terminate: motors already stopped")
            self.cut = "terminated"
            return Event(t_s, EventKind.COMMAND, "flight terminated: motors cut")
        if isinstance(req, SetParam):
            return self._set_param(t_s, req)
        if isinstance(req, UploadRoute):
            return self.mission.set_route(t_s, req.waypoints)
        if self.motors_stopped:
            why = self.cut or "crashed"
            return Event(t_s, EventKind.REQUEST_REFUSED, f"refused: motors stopped ({why})")
        if self._recovery is not None:
            return Event(
                t_s,
                EventKind.REQUEST_REFUSED,
                "refused: levelling the vehicle first (no plan can start from its state); "
                "ask again once it is level",
            )
        if isinstance(req, GoTo):
            return self.mission.new_goal(t_s, req.goal_ned_m)
        if isinstance(req, Land):
            return self.mission.land(t_s)
        assert isinstance(req, StartRoute)
        return self.mission.start_route(t_s, req.first)

    def _set_param(self, t_s: float, req: SetParam) -> Event:
        """A tunable, set at a safe point: the reference at rest and no fault being
        identified; otherwise refused with the reason (set it again while holding)."""
        tunable = BY_NAME.get(req.name)
        if tunable is None:
            return Event(t_s, EventKind.REQUEST_REFUSED, f"param {req.name}: no such parameter")
        reason = tunable.check(req.value)
        if reason is None and not self.mission.rest_at_s() <= t_s:
            reason = f"{req.name} not set in flight: the reference is moving; set it in hover"
        if reason is None and self.diagnoser.phase is Phase.DETECTED:
            reason = f"{req.name} not set: a fault is being identified"
        if reason is not None:
            return Event(t_s, EventKind.REQUEST_REFUSED, f"param refused: {reason}")
        old = tunable.get(self.scenario)
        self._apply_scenario(tunable.put(self.scenario, req.value))
        return Event(
            t_s, EventKind.PARAM, f"param {req.name} {old:g} -> {tunable.get(self.scenario):g}"
        )

    def _apply_scenario(self, scenario: CompanionScenario) -> None:
        """The tunables in force from now on (the estimator, the LQR and the mode stay)."""
        self.scenario = scenario
        self.diagnoser.configure(scenario.diagnosis)
        self.mission.spec = scenario.mission
        self.mission.pwm_reserve = scenario.replan.pwm_reserve

    def report(self, event: Event) -> None:
        """An event from outside the period (a goal, the link): it comes out of the next step."""
        self._pending_events.append(event)
