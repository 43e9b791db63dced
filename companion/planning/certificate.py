"""What a plan promises: t_f, the binding constraint, predicted peaks and margins."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from math import degrees
from typing import Any

import numpy as np

from companion.model import ModelParams
from companion.planning.extrema import Extrema, extrema
from companion.planning.quadrotor import (
    YAW_PAIRS,
    Limits,
    pair_bounds,
    pair_name,
    row_graces,
    signal_rows,
)
from companion.planning.trajectory import Trajectory

MARGIN_ROUNDOFF = 1e-9  # a binding bound's margin is zero up to the search tolerance


@dataclass(frozen=True)
class FeedbackCheck:
    """The feedback a decision counted on top of the feed-forward (SPEC 3.5).

    The tracking error at t_r (position, velocity and attitude parts, paper frame) and the
    integrators after the hand-over give, through the closed loop of the design model,
    the feedback the controller will still add; ``peak_pwm`` is the largest commanded
    feed-forward plus that feedback per motor (effective PWM, i.e. gamma_i times what is
    sent), ``min_pwm`` the smallest.
    """

    position_error_m: float
    velocity_error_mps: float
    attitude_error_deg: float
    peak_feedback_pwm: tuple[float, ...]
    peak_pwm: tuple[float, ...]
    min_pwm: tuple[float, ...]
    horizon_s: float


@dataclass(frozen=True)
class Certificate:
    """The plan's guarantees under the model, computed from the exact extrema.

    Times are seconds from the start of the plan; PWM is normalised; angles are the
    magnitudes of the paper's theta (pitch) and phi (roll).
    """

    t_f_s: float
    binding: str
    method: str
    peak_pwm: tuple[float, ...]
    peak_pwm_t_s: tuple[float, ...]
    min_pwm: tuple[float, ...]
    min_pwm_t_s: tuple[float, ...]
    pwm_upper_bound: tuple[float, ...]
    pwm_lower_bound: tuple[float, ...]
    peak_pitch_deg: float
    peak_pitch_t_s: float
    peak_roll_deg: float
    peak_roll_t_s: float
    theta_max_deg: float
    phi_max_deg: float
    margins: dict[str, float]
    gamma: tuple[float, ...]
    rho: float
    pwm_reserve: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)  # kept for the feedback (SPEC 3.5)
    grace_s: float = 0.0  # the angle bounds (and their peaks, margins) hold from here on
    pwm_grace_s: float = 0.0  # the PWM bounds (and their peaks, margins) hold from here on
    yaw_shift_max: float = 0.0  # the yaw-last allocation's shift the plan counts on
    rho_pwm: tuple[float, ...] | None = None  # rho per motor's PWM bound, if not all rho
    # The tracking error and feedback the decision counted at t_r: for a re-plan, those of
    # the reference it gave up (the new one starts at the measured state).
    feedback: FeedbackCheck | None = None

    def to_json(self) -> dict[str, Any]:
        return asdict(self)

    def table(self) -> str:
        """A readable multi-line summary for a terminal."""
        lines = [
            f"t_f        {self.t_f_s:.3f} s   (binding: {self.binding}; method: {self.method})",
            f"gamma      {', '.join(f'{g:.3f}' for g in self.gamma)}   rho {self.rho:g}"
            + (f" (PWM: {', '.join(f'{r:g}' for r in self.rho_pwm)})" if self.rho_pwm else ""),
            "",
            "motor   peak PWM   at [s]   min PWM   at [s]   upper bound   margin",
        ]
        for i in range(4):
            lines.append(
                f"  {i + 1}     {self.peak_pwm[i]:.5f}   {self.peak_pwm_t_s[i]:6.3f}   "
                f"{self.min_pwm[i]:.5f}  {self.min_pwm_t_s[i]:6.3f}     "
                f"{self.pwm_upper_bound[i]:.5f}"
                f"     {self.margins[f'motor {i + 1} upper']:+.5f}"
            )
        pairs = [k for k in self.margins if k.startswith("motors ")]
        if pairs:  # yaw free: peaks at zero yaw torque, margins with the shift
            shift = self.yaw_shift_max
            lines.append(
                f"yaw shift up to {shift:.5f} (motor margins include it); pairs:"
                if shift > 0.0
                else "yaw pairs (the feedback, with the shift the allocation makes):"
            )
            lines += [f"  {k:<18} {self.margins[k]:+.5f}" for k in pairs]
        lines += [
            "",
            f"pitch  peak {self.peak_pitch_deg:6.2f} deg at {self.peak_pitch_t_s:.3f} s   "
            f"bound {self.theta_max_deg:.2f} deg   margin {self.margins['pitch']:+.2f} deg",
            f"roll   peak {self.peak_roll_deg:6.2f} deg at {self.peak_roll_t_s:.3f} s   "
            f"bound {self.phi_max_deg:.2f} deg   margin {self.margins['roll']:+.2f} deg",
        ]
        return "\n".join(lines)


def margins_and_peaks(
    p: ModelParams, limits: Limits, traj: Trajectory, ext: Extrema | None = None
) -> dict[str, Any]:
    """Exact extrema of the expected PWM and angles along ``traj``, with the margins left.

    ``ext`` may pass the extrema of the six signal rows (PWM 1-4, theta, phi) if the
    caller already has them for this trajectory.
    """
    T = traj.duration_s
    hover = p.hover_pwm_norm
    hi, lo = limits.pwm_hi(p), limits.pwm_lo(p)
    if T <= 0.0:
        rest = np.r_[np.full(4, hover), 0, 0]
        if limits.yaw_free:
            rest = np.r_[rest, [hover * (1.0 + s) for _, _, s in YAW_PAIRS]]
        ext = Extrema(rest, np.zeros(rest.size), rest, np.zeros(rest.size))
    elif ext is None:
        ext = extrema(signal_rows(p, traj.coeffs, T, limits))
    pwm_max, pwm_min = ext.max_value[:4], ext.min_value[:4]
    if T > 0.0:  # extrema are over the part after each row's grace, in its own tau
        tau0 = row_graces(limits, T, ext.max_tau.size)
        ext = ext._replace(
            max_tau=tau0 + (1.0 - tau0) * ext.max_tau, min_tau=tau0 + (1.0 - tau0) * ext.min_tau
        )
    th, th_t = _abs_peak(ext, 4, T)
    ph, ph_t = _abs_peak(ext, 5, T)
    margins = {}
    c = limits.yaw_shift_max  # 0 unless yaw free: then the yaw pairs bind too
    for i in range(4):
        margins[f"motor {i + 1} upper"] = float(hi[i] + c - pwm_max[i])
        margins[f"motor {i + 1} lower"] = float(pwm_min[i] - lo[i] + c)
    if limits.yaw_free:
        pair_hi, pair_lo = pair_bounds(hi, lo)
        for k in range(len(YAW_PAIRS)):
            margins[f"{pair_name(k)} upper"] = float(pair_hi[k] - ext.max_value[6 + k])
            margins[f"{pair_name(k)} lower"] = float(ext.min_value[6 + k] - pair_lo[k])
    margins["pitch"] = degrees(limits.rho * limits.theta_max_rad - th)
    margins["roll"] = degrees(limits.rho * limits.phi_max_rad - ph)
    margins = {k: 0.0 if abs(v) < MARGIN_ROUNDOFF else v for k, v in margins.items()}
    return {
        "peak_pwm": tuple(float(v) for v in pwm_max),
        "peak_pwm_t_s": tuple(float(v) for v in ext.max_tau[:4] * T),
        "min_pwm": tuple(float(v) for v in pwm_min),
        "min_pwm_t_s": tuple(float(v) for v in ext.min_tau[:4] * T),
        "pwm_upper_bound": tuple(float(v) for v in hi),
        "pwm_lower_bound": tuple(float(v) for v in lo),
        "peak_pitch_deg": degrees(th),
        "peak_pitch_t_s": th_t,
        "peak_roll_deg": degrees(ph),
        "peak_roll_t_s": ph_t,
        "margins": margins,
    }


def tightest(margins: dict[str, float], p: ModelParams, limits: Limits) -> str:
    """The constraint with the least relative margin: the one that binds."""
    scale = {
        "pitch": degrees(limits.rho * limits.theta_max_rad),
        "roll": degrees(limits.rho * limits.phi_max_rad),
    }
    return min(margins, key=lambda k: margins[k] / scale.get(k, p.pwm_max_norm))


def certify(
    p: ModelParams,
    limits: Limits,
    traj: Trajectory,
    method: str,
    binding: str | None = None,
    ext: Extrema | None = None,
) -> Certificate:
    """The certificate of ``traj``; ``binding`` defaults to the tightest bound."""
    info = margins_and_peaks(p, limits, traj, ext)
    return Certificate(
        t_f_s=traj.duration_s,
        binding=binding if binding is not None else tightest(info["margins"], p, limits),
        method=method,
        theta_max_deg=degrees(limits.rho * limits.theta_max_rad),
        phi_max_deg=degrees(limits.rho * limits.phi_max_rad),
        gamma=tuple(limits.gamma),
        rho=limits.rho,
        pwm_reserve=tuple(limits.pwm_reserve),
        grace_s=limits.grace_s,
        pwm_grace_s=limits.pwm_grace_s,
        yaw_shift_max=limits.yaw_shift_max,
        rho_pwm=limits.rho_pwm,
        **info,
    )


def _abs_peak(ext: Extrema, row: int, T: float) -> tuple[float, float]:
    if abs(ext.max_value[row]) >= abs(ext.min_value[row]):
        return abs(float(ext.max_value[row])), float(ext.max_tau[row] * T)
    return abs(float(ext.min_value[row])), float(ext.min_tau[row] * T)
