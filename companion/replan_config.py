"""The decision module's settings (``[companion]`` replan, stop, ..., SPEC 3.5), apart
from the decision: reading a scenario needs them, not the planner."""

from __future__ import annotations

import enum
from dataclasses import dataclass


class Strategy(enum.Enum):
    AUTO = "auto"
    PAPER = "paper"
    DIRECT = "direct"


class StopKind(enum.Enum):
    LEAST_SNAP = "least-snap"  # from the measured state, planned inside the PWM bounds
    DAMPED = "damped"  # the paper's: fixed natural frequency, damping 1, from the reference


class AllocationKind(enum.Enum):
    YAW_LAST = "yaw-last"  # from t_r, give up yaw torque before a motor reaches its ceiling
    PAPER = "paper"  # (33) as printed: u_nom / gamma_hat, saturated


@dataclass(frozen=True)
class ReplanConfig:
    strategy: Strategy = Strategy.AUTO
    stop_omega_radps: float = 1.0  # the damped stop's natural frequency
    hold_s: float = 2.0  # at rest before the new plan (the paper held 30 s)
    pwm_reserve: float = 0.06  # share of each motor's post-fault range kept for the feedback
    stop: StopKind = StopKind.LEAST_SNAP
    allocation: AllocationKind = AllocationKind.YAW_LAST
    yaw_shift_share: float = 0.02  # of the PWM range: the yaw-last shift a plan may count on
    yaw_limit_deg: float = 90.0  # yaw (deg; deg/s for its rate) beyond which yaw is not given up
