"""Per-motor loss of effectiveness (SPEC 2.4): scheduled profiles and live injections.

Three sources set a motor's loss ``w_i``: the scenario schedule, the ``SIM_*``
parameters and ``MAV_CMD_INJECT_FAILURE``. They compose multiplicatively on the
remaining effectiveness, ``gamma_i = (1 - w_sched)(1 - w_param)(1 - w_inject)``,
so each one alone acts exactly as documented and clearing one restores the others.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Any

from sitl.errors import ConfigError

N_MOTORS = 4


class FaultProfile(enum.Enum):
    STEP = "step"
    RAMP = "ramp"
    INTERMITTENT = "intermittent"


@dataclass(frozen=True)
class ScheduledFault:
    """One scheduled loss of effectiveness on one motor (motors are 1-based)."""

    motor: int
    loss: float
    at_s: float
    profile: FaultProfile = FaultProfile.STEP
    ramp_s: float = 0.0  # RAMP: time from 0 to full loss
    period_s: float = 1.0  # INTERMITTENT: on for duty*period, off for the rest
    duty: float = 0.5

    def loss_at(self, t_s: float) -> float:
        """The loss this fault imposes at simulation time ``t_s``."""
        if t_s < self.at_s:
            return 0.0
        dt = t_s - self.at_s
        if self.profile is FaultProfile.RAMP:
            return self.loss if dt >= self.ramp_s else self.loss * dt / self.ramp_s
        if self.profile is FaultProfile.INTERMITTENT:
            return self.loss if (dt % self.period_s) < self.duty * self.period_s else 0.0
        return self.loss

    @classmethod
    def from_table(cls, table: dict[str, Any], where: str) -> ScheduledFault:
        """Validate one ``[[faults]]`` entry; errors name the field."""
        allowed = {"motor", "loss", "at_s", "profile", "ramp_s", "period_s", "duty"}
        for key in table:
            if key not in allowed:
                raise ConfigError(
                    f"{where}: unknown field '{key}' (known: {', '.join(sorted(allowed))})"
                )
        for key in ("motor", "loss", "at_s"):
            if key not in table:
                raise ConfigError(f"{where}: missing field '{key}'")
        motor = table["motor"]
        if isinstance(motor, bool) or not isinstance(motor, int) or not 1 <= motor <= N_MOTORS:
            raise ConfigError(f"{where}.motor must be an integer 1..4, got {motor!r}")
        loss = _number(table, "loss", where)
        if not 0.0 <= loss <= 1.0:
            raise ConfigError(f"{where}.loss must be in [0, 1], got {loss!r}")
        at_s = _number(table, "at_s", where)
        if at_s < 0.0:
            raise ConfigError(f"{where}.at_s must be >= 0, got {at_s!r}")
        try:
            profile = FaultProfile(table.get("profile", "step"))
        except ValueError:
            names = ", ".join(p.value for p in FaultProfile)
            raise ConfigError(
                f"{where}.profile must be one of {names}, got {table['profile']!r}"
            ) from None
        ramp_s = _number(table, "ramp_s", where, 0.0)
        if profile is FaultProfile.RAMP and ramp_s <= 0.0:
            raise ConfigError(f"{where}.ramp_s must be > 0 for a ramp profile")
        period_s = _number(table, "period_s", where, 1.0)
        duty = _number(table, "duty", where, 0.5)
        if period_s <= 0.0 or not 0.0 < duty <= 1.0:
            raise ConfigError(f"{where}: intermittent needs period_s > 0 and duty in (0, 1]")
        return cls(motor, loss, at_s, profile, ramp_s, period_s, duty)


def _number(table: dict[str, Any], key: str, where: str, default: float | None = None) -> float:
    value = table.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(f"{where}.{key} must be a number, got {value!r}")
    return float(value)


def scheduled_losses(faults: tuple[ScheduledFault, ...], t_s: float) -> list[float]:
    """Per-motor loss from the schedule at ``t_s``; several faults on a motor compose."""
    remaining = [1.0] * N_MOTORS
    for f in faults:
        remaining[f.motor - 1] *= 1.0 - f.loss_at(t_s)
    return [1.0 - r for r in remaining]


def param_losses(
    engine_fail_mask: int, engine_mul: float, per_motor_loss: list[float]
) -> list[float]:
    """Loss from ArduPilot-style ``SIM_ENGINE_FAIL``/``SIM_ENGINE_MUL`` plus per-motor params.

    Motors whose bit is set in the mask (bit 0 = motor 1) keep ``engine_mul`` of their
    thrust; ``per_motor_loss[i]`` is an independent loss on motor i+1.
    """
    out = []
    for i in range(N_MOTORS):
        remaining = 1.0 - per_motor_loss[i]
        if engine_fail_mask & (1 << i):
            remaining *= engine_mul
        out.append(1.0 - remaining)
    return out


def combine_gamma(*losses: list[float]) -> tuple[float, float, float, float]:
    """Remaining effectiveness per motor from several independent losses, each in [0, 1]."""
    g = [1.0] * N_MOTORS
    for source in losses:
        for i in range(N_MOTORS):
            g[i] *= 1.0 - source[i]
    return (g[0], g[1], g[2], g[3])
