"""What the companion believes about the vehicle: the ``[model]`` table (SPEC 2.1, 7.2).

The plant keeps its own copy of these defaults: the two processes share only the
MAVLink wire, and a scenario may give them different values on purpose (model
mismatch), which is why they are two tables.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from companion.errors import ConfigError


@dataclass(frozen=True)
class ModelParams:
    """Qball-X4 parameters as the companion's model uses them, SI units."""

    mass_kg: float = 1.4
    arm_length_m: float = 0.2
    thrust_gain_n: float = 120.0  # K
    inertia_pitch_kgm2: float = 0.03  # J1
    inertia_roll_kgm2: float = 0.03  # J2
    inertia_yaw_kgm2: float = 0.04  # J3
    yaw_gain_m: float = 0.0333  # K_psi
    motor_bandwidth_radps: float = 15.0
    pwm_max_norm: float = 0.05
    gravity_mps2: float = 9.81
    control_period_s: float = 0.005

    @property
    def hover_pwm_norm(self) -> float:
        """``mg/(4K)``: per-motor PWM that holds hover with healthy motors."""
        return self.mass_kg * self.gravity_mps2 / (4.0 * self.thrust_gain_n)

    @classmethod
    def from_table(cls, table: dict[str, Any], where: str = "model") -> ModelParams:
        """Defaults overridden by a scenario table; errors name the field."""
        known = {f.name for f in dataclasses.fields(cls)}
        values: dict[str, float] = {}
        for key, value in table.items():
            if key not in known:
                raise ConfigError(
                    f"[{where}] unknown field '{key}' (known: {', '.join(sorted(known))})"
                )
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ConfigError(f"[{where}] {key} must be a number, got {value!r}")
            if not (math.isfinite(value) and value > 0.0):
                raise ConfigError(
                    f"[{where}] {key} must be a positive finite number, got {value!r}"
                )
            values[key] = float(value)
        period_ms = values.get("control_period_s", cls.control_period_s) * 1000
        if abs(period_ms - round(period_ms)) > 1e-9:
            # Plant messages carry time_boot_ms: a period must be whole milliseconds.
            raise ConfigError(
                f"[{where}] control_period_s must be a whole number of milliseconds, "
                f"got {values['control_period_s']!r}"
            )
        return cls(**values)
