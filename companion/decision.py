"""The decision module (SPEC 3.5; Sections 2.1.2, 3.4 steps 5-7, 4.6).

With Γ̂ known at t_r: does the remaining reference satisfy (28),
``u_lo <= Γ^-1 u*(t) <= u_hi``, i.e. the post-fault bounds Γ·u of (30)? If so, continue.
If not, re-plan to the original goal, the paper's way (a slow critically damped stop,
a hold, then a rest-to-rest minimum-time plan under (30)) or directly from the moving
reference state (:func:`~companion.planning.planner.plan_from_state`); ``auto`` takes
whichever arrives sooner.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np
from numpy.polynomial import Polynomial

from companion.errors import InfeasibleError
from companion.model import ModelParams
from companion.planning.certificate import Certificate, certify
from companion.planning.planner import Plan, plan_from_state, plan_rest_to_rest
from companion.planning.quadrotor import Limits
from companion.planning.trajectory import Trajectory
from companion.stopping import StoppingReference


class Strategy(enum.Enum):
    AUTO = "auto"
    PAPER = "paper"
    DIRECT = "direct"


@dataclass(frozen=True)
class ReplanConfig:
    strategy: Strategy = Strategy.AUTO
    stop_omega_radps: float = 1.0  # the temporary reference's natural frequency
    hold_s: float = 2.0  # at rest before the new plan (the paper held 30 s)


@dataclass(frozen=True)
class Segment:
    """A reference from ``t0_s`` on: a polynomial trajectory or the paper's stop."""

    t0_s: float
    reference: Trajectory | StoppingReference


@dataclass(frozen=True)
class Decision:
    replan: bool
    reason: str
    segments: tuple[Segment, ...]  # empty when continuing
    certificate: Certificate  # of the remaining reference (continue) or of the new plan
    arrival_s: float | None
    strategy: Strategy | None


def remaining(traj: Trajectory, t_r_s: float) -> Trajectory:
    """The part of ``traj`` after ``t_r_s``, re-expressed in its own normalised time."""
    if traj.duration_s <= 0.0 or t_r_s >= traj.t_end_s:
        end = traj.goal_xyz if traj.duration_s > 0 else traj.coeffs[0]
        return Trajectory(t_r_s, 0.0, np.array([end]))
    tau_r = max((t_r_s - traj.t0_s) / traj.duration_s, 0.0)
    remap = Polynomial([tau_r, 1.0 - tau_r])
    coeffs = np.zeros_like(traj.coeffs)
    for k in range(3):
        c = Polynomial(traj.coeffs[:, k])(remap).coef  # trailing zeros are trimmed
        coeffs[: c.size, k] = c
    t0 = max(t_r_s, traj.t0_s)
    return Trajectory(t0, traj.t_end_s - t0, coeffs)


def check_remaining(p: ModelParams, traj: Trajectory, t_r_s: float, post: Limits) -> Certificate:
    """(28) over the remaining reference, as a certificate under the post-fault bounds."""
    return certify(p, post, remaining(traj, t_r_s), "remaining")


def holds(cert: Certificate) -> bool:
    return min(cert.margins.values()) >= 0.0


def decide(
    p: ModelParams,
    cfg: ReplanConfig,
    traj: Trajectory,
    t_r_s: float,
    starts: tuple[np.ndarray, ...],
    goal_xyz: np.ndarray,
    post: Limits,
) -> Decision:
    """Continue or re-plan at ``t_r_s``.

    ``starts`` are flat-output derivatives (5, 3) to re-plan from, in order of preference:
    the measured state (no tracking error left for the feedback to correct, which would
    push the damaged motor into saturation), then the reference state. The paper's stop
    starts from the last of them, the reference.
    """
    cert = check_remaining(p, traj, t_r_s, post)
    if holds(cert):
        return Decision(False, "(28) holds on the remaining reference", (), cert, None, None)
    worst = min(cert.margins, key=lambda k: cert.margins[k])
    why = f"(28) fails: {worst} short by {-cert.margins[worst]:.4g}"
    options: list[tuple[float, Strategy, tuple[Segment, ...], Plan]] = []
    failures = []
    if cfg.strategy in (Strategy.AUTO, Strategy.DIRECT):
        for start in starts:
            try:
                plan = plan_from_state(p, t_r_s, start, goal_xyz, post)
            except InfeasibleError as exc:
                failures.append(f"direct: {exc}")
                continue
            options.append(
                (plan.trajectory.t_end_s, Strategy.DIRECT, (Segment(t_r_s, plan.trajectory),), plan)
            )
            break
    if cfg.strategy in (Strategy.AUTO, Strategy.PAPER):
        now = starts[-1]
        stop = StoppingReference(t_r_s, now[0].copy(), now[1].copy(), cfg.stop_omega_radps)
        t_r2 = t_r_s + stop.settle_s() + cfg.hold_s
        try:
            plan = plan_rest_to_rest(p, stop.rest_xyz, goal_xyz, post, t_r2)
            options.append(
                (
                    plan.trajectory.t_end_s,
                    Strategy.PAPER,
                    (Segment(t_r_s, stop), Segment(t_r2, plan.trajectory)),
                    plan,
                )
            )
        except InfeasibleError as exc:
            failures.append(f"paper: {exc}")
    if not options:
        raise InfeasibleError(f"{why}; no re-plan is feasible ({'; '.join(failures)})")
    arrival, strategy, segments, plan = min(options, key=lambda o: o[0])
    return Decision(True, why, segments, plan.certificate, arrival, strategy)
