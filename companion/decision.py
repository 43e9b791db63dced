"""The decision module (SPEC 3.5; Sections 2.1.2, 3.4 steps 5-7, 4.6).

With Γ̂ known at t_r: does the remaining reference satisfy (28),
``u_lo <= Γ^-1 u*(t) <= u_hi``, i.e. the post-fault bounds Γ·u of (30)? Beyond the paper
the check counts the feedback too: the upper bounds keep a reserve of each motor's
post-fault range (``pwm_reserve``), and the feedback the LQR will still add to correct
the tracking error at t_r (forecast on the closed loop of the design model) must fit
with the feed-forward inside the bounds. If it all fits, continue. If not, re-plan to
the original goal from where the vehicle *is* (the measured state), either directly
(:func:`~companion.planning.planner.plan_from_state`) or the paper's way: a stop, a
hold, then a rest-to-rest minimum-time plan under (30). The stop is a least-snap
polynomial planned inside the post-fault PWM bounds
(:mod:`companion.planning.stop`), or the paper's slow critically damped second-order
reference from the reference state (``stop = "damped"``). ``auto`` takes whichever
arrives sooner.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from companion.control import FeedbackAsk, FeedbackForecast
from companion.errors import InfeasibleError, UnflyableStartError
from companion.model import ModelParams
from companion.planning import memo
from companion.planning.certificate import Certificate, FeedbackCheck, certify
from companion.planning.extrema import affine_map
from companion.planning.planner import Plan, plan_from_state, plan_rest_to_rest
from companion.planning.quadrotor import (
    YAW_PAIRS,
    Limits,
    feedforward_wrench,
    pair_bounds,
    pair_name,
    pair_rows,
    unmixer,
)
from companion.planning.stop import plan_stop
from companion.planning.trajectory import Trajectory
from companion.replan_config import ReplanConfig, StopKind, Strategy
from companion.stopping import StoppingReference

START_GRACE_S = 0.2  # a re-plan from where the vehicle is may start tilted past the bounds


@dataclass(frozen=True)
class Segment:
    """A reference from ``t0_s`` on: a polynomial trajectory or the paper's stop."""

    t0_s: float
    reference: Trajectory | StoppingReference


@dataclass(frozen=True)
class Situation:
    """What the decision sees at t_r (flat-output derivatives are (5, 3), paper frame)."""

    t_r_s: float
    measured: np.ndarray  # the vehicle's state as flat derivatives
    reference_now: np.ndarray  # the reference's
    active: Trajectory | None  # the polynomial in force (None during the paper's stop)
    reference_many: Callable[[np.ndarray], np.ndarray]  # the reference in force, (n, 5, 3)
    forecast: FeedbackForecast | FeedbackAsk  # the feedback still to come (or what makes it)


@dataclass(frozen=True)
class Decision:
    replan: bool
    reason: str
    segments: tuple[Segment, ...]  # empty when continuing
    certificate: Certificate  # of the remaining reference (continue) or of the new plan
    arrival_s: float | None
    strategy: Strategy | None
    from_measured: bool = False  # the new reference starts at the measured state
    stop: Certificate | None = None  # the least-snap stop's, when the paper's way is taken


def remaining(traj: Trajectory, t_r_s: float) -> Trajectory:
    """The part of ``traj`` after ``t_r_s``, re-expressed in its own normalised time."""
    if traj.duration_s <= 0.0 or t_r_s >= traj.t_end_s:
        end = traj.goal_xyz if traj.duration_s > 0 else traj.coeffs[0]
        return Trajectory(t_r_s, 0.0, np.array([end]))
    tau_r = max((t_r_s - traj.t0_s) / traj.duration_s, 0.0)
    coeffs = affine_map(traj.coeffs.shape[0], tau_r).T @ traj.coeffs
    t0 = max(t_r_s, traj.t0_s)
    return Trajectory(t0, traj.t_end_s - t0, coeffs)


def check_remaining(p: ModelParams, traj: Trajectory, t_r_s: float, post: Limits) -> Certificate:
    """(28) over the remaining reference, as a certificate under the post-fault bounds."""
    return certify(p, post, remaining(traj, t_r_s), "remaining")


def check_with_feedback(
    p: ModelParams, sit: Situation, post: Limits, yaw_free: bool = False
) -> Certificate:
    """(28) on the remaining feed-forward (exact extrema, motor by motor), and on
    feed-forward plus the forecast feedback (sampled on the forecast's grid): the
    certificate's PWM margins are the smaller of the two, and its ``feedback`` says what
    was assumed. With ``yaw_free`` (the yaw-last allocation in force) the feedback is
    checked on the yaw pairs' rows: its yaw part is what the allocation gives up first."""
    active = sit.active
    if active is None:  # the paper's stop: its feed-forward is checked on the grid only
        active = Trajectory(sit.t_r_s, 0.0, np.array([sit.reference_now[0]]))
    cert = check_remaining(p, active, sit.t_r_s, post)
    fc = sit.forecast if isinstance(sit.forecast, FeedbackForecast) else sit.forecast.made(p)
    times = sit.t_r_s + fc.dt_s * np.arange(fc.pwm.shape[0])
    # The forecast starts from the command sent at t_r, which already pays what the real tilt
    # costs; the tilt is counted on the feed-forward alone (the exact check above).
    total = _wrenches(p, sit.reference_many(times)) @ unmixer(p).T + fc.pwm
    peak, low = total.max(axis=0), total.min(axis=0)
    hi, lo = post.pwm_hi(p), post.pwm_lo(p)
    margins = dict(cert.margins)
    if yaw_free:  # what the feedback asks of yaw, the yaw-last allocation may give up
        pair_hi, pair_lo = pair_bounds(hi, lo)
        pairs = pair_rows(total.T)
        for k in range(len(YAW_PAIRS)):
            margins[f"{pair_name(k)} upper"] = float(pair_hi[k] - pairs[k].max())
            margins[f"{pair_name(k)} lower"] = float(pairs[k].min() - pair_lo[k])
    else:
        for i in range(4):
            up, down = f"motor {i + 1} upper", f"motor {i + 1} lower"
            margins[up] = min(margins[up], hi[i] - peak[i])
            margins[down] = min(margins[down], low[i] - lo[i])
    check = FeedbackCheck(
        position_error_m=fc.position_error_m,
        velocity_error_mps=fc.velocity_error_mps,
        attitude_error_deg=fc.attitude_error_deg,
        peak_feedback_pwm=tuple(float(v) for v in np.abs(fc.pwm).max(axis=0)),
        peak_pwm=tuple(float(v) for v in peak),
        min_pwm=tuple(float(v) for v in low),
        horizon_s=float(times[-1] - sit.t_r_s),
    )
    return replace(cert, margins=margins, feedback=check)


def _wrenches(p: ModelParams, derivs: np.ndarray) -> np.ndarray:
    """:func:`~companion.planning.quadrotor.feedforward_wrench` (44) at many samples:
    (n, 5, 3) -> (n, 4)."""
    return np.array([feedforward_wrench(p, d) for d in derivs])


def holds(cert: Certificate) -> bool:
    return min(cert.margins.values()) >= 0.0


@memo.remembering()  # its rounds probe the same durations: each computed once
def decide(
    p: ModelParams,
    cfg: ReplanConfig,
    sit: Situation,
    goal_xyz: np.ndarray,
    post: Limits,
) -> Decision:
    """Continue or re-plan at ``sit.t_r_s`` under the post-fault bounds ``post`` (which
    carry the reserve: the check and every new plan keep it). Pure, and it reads only
    ``sit`` (its ``reference_many`` a snapshot): it may run beside the control loop. Raises
    :class:`InfeasibleError` when (28) fails and no re-plan fits, :class:`UnflyableStartError`
    if a direct re-plan was refused because the measured state alone breaks the bounds (the
    core then levels the vehicle first: companion/recovery.py)."""
    cert = check_with_feedback(p, sit, replace(post, yaw_shift_max=0.0), post.yaw_free)
    if holds(cert):
        return Decision(False, "(28) holds with the feedback", (), cert, None, None)
    worst = min(cert.margins, key=lambda k: cert.margins[k])
    why = f"(28) fails: {worst} short by {-cert.margins[worst]:.4g}"
    post = replace(post, grace_s=START_GRACE_S)  # from the measured state, maybe tilted
    failures: list[str] = []
    unflyable = False
    for shift, pwm_grace in _rounds(post):
        options, why_not, stop_cert = _options(
            p, cfg, sit, goal_xyz, replace(post, yaw_shift_max=shift, pwm_grace_s=pwm_grace)
        )
        note = f"yaw shift {shift:.4f}, " if post.yaw_free else ""
        failures += [f"{k}: {e} ({note}PWM grace {pwm_grace:.1f} s)" for k, e in why_not.items()]
        unflyable |= any(isinstance(e, UnflyableStartError) for e in why_not.values())
        if options:
            break
    else:
        error = UnflyableStartError if unflyable else InfeasibleError
        raise error(f"{why}; no re-plan is feasible ({'; '.join(failures)})")
    arrival, strategy, segments, plan = min(options, key=lambda o: o[0])
    new = replace(plan.certificate, feedback=cert.feedback)
    from_measured = strategy is Strategy.DIRECT or cfg.stop is StopKind.LEAST_SNAP
    stop = stop_cert if strategy is Strategy.PAPER else None
    return Decision(True, why, segments, new, arrival, strategy, from_measured, stop)


Option = tuple[float, Strategy, tuple[Segment, ...], Plan]


def _rounds(post: Limits) -> tuple[tuple[float, float], ...]:
    """(yaw shift, PWM grace) to try, in order, until some re-plan fits. With yaw free, the
    shift the plans count on, then twice that (the yaw-last allocation then has less left
    for the feedback, but a re-plan beats continuing). The PWM bounds hold from t_r on;
    only if nothing fits so do they get the angles' grace (a plan that asks more of a motor
    than it has for up to 0.2 s still beats continuing on a reference that cannot be flown).
    """
    c = post.yaw_shift_max
    strict = ((c, 0.0), (2.0 * c, 0.0)) if post.yaw_free else ((0.0, 0.0),)
    return (*strict, (strict[-1][0], START_GRACE_S))


def _options(
    p: ModelParams, cfg: ReplanConfig, sit: Situation, goal_xyz: np.ndarray, post: Limits
) -> tuple[list[Option], dict[str, InfeasibleError], Certificate | None]:
    """The feasible re-plans under ``post`` (arrival, strategy, segments, plan), why the
    others are not (by strategy), and the least-snap stop's certificate if the paper's way
    is one."""
    options: list[Option] = []
    failures: dict[str, InfeasibleError] = {}
    t_r = sit.t_r_s
    if cfg.strategy in (Strategy.AUTO, Strategy.DIRECT):
        try:
            plan = plan_from_state(p, t_r, sit.measured, goal_xyz, post, widen=True)
        except InfeasibleError as exc:
            failures["direct"] = exc
        else:
            seg = (Segment(t_r, plan.trajectory),)
            options.append((plan.trajectory.t_end_s, Strategy.DIRECT, seg, plan))
    stop_cert: Certificate | None = None
    if cfg.strategy in (Strategy.AUTO, Strategy.PAPER):
        try:
            arrival, segments, plan, stop_cert = _paper_way(p, cfg, sit, goal_xyz, post)
        except InfeasibleError as exc:
            failures["paper"] = exc
        else:
            options.append((arrival, Strategy.PAPER, segments, plan))
    return options, failures, stop_cert


def _paper_way(
    p: ModelParams, cfg: ReplanConfig, sit: Situation, goal_xyz: np.ndarray, post: Limits
) -> tuple[float, tuple[Segment, ...], Plan, Certificate | None]:
    """A stop, ``hold_s`` at rest, then the rest-to-rest plan under (30); the arrival, the
    segments, the plan and the least-snap stop's certificate (None for the damped stop)."""
    t_r = sit.t_r_s
    if cfg.stop is StopKind.DAMPED:
        now = sit.reference_now
        segments, plan = damped_stop(p, cfg, t_r, now[0].copy(), now[1].copy(), goal_xyz, post)
        return plan.trajectory.t_end_s, segments, plan, None
    stop_plan = plan_stop(p, t_r, sit.measured, post)
    stop = stop_plan.trajectory
    t_r2 = stop.t_end_s + cfg.hold_s
    plan = plan_rest_to_rest(p, stop.goal_xyz, goal_xyz, replace(post, grace_s=0.0), t_r2)
    segments = (Segment(t_r, stop), Segment(t_r2, plan.trajectory))
    return plan.trajectory.t_end_s, segments, plan, stop_plan.certificate


def damped_stop(
    p: ModelParams,
    cfg: ReplanConfig,
    t_s: float,
    p0_xyz: np.ndarray,
    v0_xyz: np.ndarray,
    goal_xyz: np.ndarray,
    post: Limits,
) -> tuple[tuple[Segment, ...], Plan]:
    """The paper's temporary reference (Section 4.6) from ``p0_xyz``, ``v0_xyz`` at ``t_s``,
    ``hold_s`` at rest, then the rest-to-rest plan under (30): the segments and the plan.
    Raises :class:`InfeasibleError` if no plan from the rest point fits."""
    stop = StoppingReference(t_s, p0_xyz, v0_xyz, cfg.stop_omega_radps)
    t2 = t_s + stop.settle_s() + cfg.hold_s
    plan = plan_rest_to_rest(p, stop.rest_xyz, goal_xyz, replace(post, grace_s=0.0), t2)
    return (Segment(t_s, stop), Segment(t2, plan.trajectory)), plan
