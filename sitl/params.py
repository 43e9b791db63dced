"""Vehicle parameters of the Qball-X4 (SPEC 2.1), in one place.

The paper does not print them; these are the values used across the research
group's Qball-X4 papers. A scenario's ``[vehicle]`` table overrides any of them.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from sitl.errors import ConfigError


@dataclass(frozen=True)
class VehicleParams:
    """Physical parameters of the plant, SI units (names carry them)."""

    mass_kg: float = 1.4
    arm_length_m: float = 0.2
    thrust_gain_n: float = 120.0  # K: newtons per unit normalised PWM
    inertia_pitch_kgm2: float = 0.03  # J1
    inertia_roll_kgm2: float = 0.03  # J2
    inertia_yaw_kgm2: float = 0.04  # J3
    yaw_gain_m: float = 0.0333  # K_psi: yaw torque per newton of thrust difference
    motor_bandwidth_radps: float = 15.0  # omega of the first-order motor lag
    pwm_max_norm: float = 0.05  # PWM range is [0, pwm_max_norm]
    gravity_mps2: float = 9.81
    control_period_s: float = 0.005  # Ts, 200 Hz

    @property
    def hover_pwm_norm(self) -> float:
        """Per-motor PWM that holds hover with healthy motors, ``mg/(4K)``."""
        return self.mass_kg * self.gravity_mps2 / (4.0 * self.thrust_gain_n)

    @classmethod
    def from_table(cls, table: dict[str, Any], where: str = "vehicle") -> VehicleParams:
        """Build from a scenario table, overriding the defaults; errors name the field."""
        known = {f.name for f in dataclasses.fields(cls)}
        values: dict[str, float] = {}
        for key, value in table.items():
            if key not in known:
                raise ConfigError(
                    f"[{where}] unknown field '{key}' (known: {', '.join(sorted(known))})"
                )
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ConfigError(f"[{where}] {key} must be a number, got {value!r}")
            if not float(value) > 0.0 or float(value) == float("inf"):
                raise ConfigError(
                    f"[{where}] {key} must be a positive finite number, got {value!r}"
                )
            values[key] = float(value)
        return cls(**values)
