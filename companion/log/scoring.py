"""Scoring a flight for ``summary.json`` (SPEC 7.3), step by step as it flies.

Scoring may read the plant's ground truth (W_TRUEn for the faults actually injected);
the control algorithms never do.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from companion.core import StepOutput
from companion.events import EventKind
from companion.state import IPS, ITH, POSITION

GOAL_TOLERANCE_M = 0.05
FINAL_WINDOW_S = 0.25
FAULT_ONSET = 1e-6


@dataclass
class Metrics:
    start_at_s: float
    dt_s: float
    pwm_max_norm: float
    steps: int = 0
    peak_pwm: np.ndarray = field(default_factory=lambda: np.zeros(4))
    saturated_s: np.ndarray = field(default_factory=lambda: np.zeros(4))
    sq_err_sum: float = 0.0
    sq_err_n: int = 0
    peak_pitch_rad: float = 0.0
    max_height_err_m: float = 0.0
    last_far_t_s: float | None = None
    final_errors: list[tuple[float, float]] = field(default_factory=list)
    fault_true: list[dict[str, Any]] = field(default_factory=list)
    t_r_s: float | None = None  # the first period with the compensation in force
    saturated_after_tr_s: np.ndarray = field(default_factory=lambda: np.zeros(4))
    crashed: bool = False  # the crash rule fired (SPEC 4)
    yaw_given_up_s: float = 0.0  # the yaw-last allocation shifted the commands (SPEC 3.5)
    thrust_given_up_s: float = 0.0  # ... and lowered all four: thrust given up
    peak_yaw_rad: float = 0.0
    _w_true: dict[int, float] = field(default_factory=dict)

    def add(self, out: StepOutput, x: np.ndarray, goal_xyz: np.ndarray) -> None:
        self.steps += 1
        self.crashed = self.crashed or any(e.kind is EventKind.CRASH for e in out.events)
        self.peak_pwm = np.maximum(self.peak_pwm, out.pwm_norm)
        at_limit = out.saturated | (out.pwm_norm >= self.pwm_max_norm)  # clipped or not
        self.saturated_s += self.dt_s * at_limit
        if out.gamma_hat is not None and self.t_r_s is None:
            self.t_r_s = out.t_s
        if self.t_r_s is not None:
            self.saturated_after_tr_s += self.dt_s * at_limit
        self.yaw_given_up_s += self.dt_s * (out.yaw_shift != 0.0)
        self.thrust_given_up_s += self.dt_s * (out.thrust_shift != 0.0)
        self.peak_yaw_rad = max(self.peak_yaw_rad, abs(float(x[IPS])))
        pos = x[POSITION]
        if out.t_s >= self.start_at_s:
            err = _norm(pos - out.reference[0])
            self.sq_err_sum += err * err
            self.sq_err_n += 1
            self.peak_pitch_rad = max(self.peak_pitch_rad, abs(float(x[ITH])))
            self.max_height_err_m = max(
                self.max_height_err_m, abs(float(pos[2] - out.reference[0, 2]))
            )
        to_goal = _norm(pos - goal_xyz)
        if to_goal > GOAL_TOLERANCE_M:
            self.last_far_t_s = out.t_s
        self.final_errors.append((out.t_s, to_goal))
        if len(self.final_errors) > 4 * int(FINAL_WINDOW_S / self.dt_s):
            del self.final_errors[: len(self.final_errors) // 2]

    def truth(self, t_s: float, name: str, value: float) -> None:
        """A NAMED_VALUE_FLOAT from the plant; W_TRUEn onsets become ``fault_true`` entries."""
        if not name.startswith("W_TRUE") or not name[6:].isdigit() or not math.isfinite(value):
            return
        motor = int(name[6:])
        before = self._w_true.get(motor, 0.0)
        self._w_true[motor] = value
        if before <= FAULT_ONSET < value:
            self.fault_true.append({"motor": motor, "loss": round(value, 6), "at_s": round(t_s, 6)})

    def summary(self, t_end_s: float) -> dict[str, Any]:
        window = [e for t, e in self.final_errors if t >= t_end_s - FINAL_WINDOW_S]
        final = float(np.mean(window)) if window else math.nan
        reached = final <= GOAL_TOLERANCE_M and (
            self.last_far_t_s is None or self.last_far_t_s < t_end_s - 1.0
        )
        return {
            "mission_time_s": (
                round(max((self.last_far_t_s or 0.0) - self.start_at_s, 0.0), 4)
                if reached
                else None
            ),
            "goal_reached": bool(reached),
            "final_error_m": final,
            "rmse_m": math.sqrt(self.sq_err_sum / self.sq_err_n) if self.sq_err_n else math.nan,
            "peak_pwm": [float(v) for v in self.peak_pwm],
            "saturated_time_s": [round(float(v), 6) for v in self.saturated_s],
            "t_r_s": self.t_r_s,
            "saturated_after_tr_s": (
                None
                if self.t_r_s is None
                else [round(float(v), 6) for v in self.saturated_after_tr_s]
            ),
            "fault_true": self.fault_true,
            "peak_pitch_deg": math.degrees(self.peak_pitch_rad),
            "max_height_error_m": self.max_height_err_m,
            "steps": self.steps,
            "crashed": self.crashed,
            "yaw_given_up_s": round(self.yaw_given_up_s, 6),
            "thrust_given_up_s": round(self.thrust_given_up_s, 6),
            "peak_yaw_deg": math.degrees(self.peak_yaw_rad),
        }


def _norm(v: np.ndarray) -> float:
    """``np.linalg.norm`` of a float vector: its ``sqrt(v.dot(v))`` without the wrapper's
    checks (the same dot product; a square root is correctly rounded either way)."""
    return math.sqrt(float(v.dot(v)))
