"""Motion-capture and IMU measurement model with seeded white noise (SPEC 2.5)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from sitl.dynamics import PlantState
from sitl.errors import ConfigError


@dataclass(frozen=True)
class SensorNoise:
    """One-sigma white noise per measured quantity (Qball-X4 lab: OptiTrack + IMU)."""

    position_noise_m: float = 0.001
    velocity_noise_mps: float = 0.005
    attitude_noise_rad: float = 0.002
    rate_noise_radps: float = 0.005

    @classmethod
    def from_table(cls, table: dict[str, Any]) -> SensorNoise:
        """Validate the scenario's ``[sensors]`` table; errors name the field."""
        known = set(cls.__dataclass_fields__)
        values = {}
        for key, value in table.items():
            if key not in known:
                raise ConfigError(
                    f"[sensors] unknown field '{key}' (known: {', '.join(sorted(known))})"
                )
            if (
                isinstance(value, bool)
                or not isinstance(value, int | float)
                or not 0.0 <= value < 1.0
            ):
                raise ConfigError(f"[sensors] {key} must be a number in [0, 1), got {value!r}")
            values[key] = float(value)
        return cls(**values)


@dataclass(frozen=True)
class Measurement:
    """What the sensors report, in the paper's frame (see :mod:`sitl.frames` for the wire)."""

    pos_xyz_m: tuple[float, float, float]
    vel_xyz_mps: tuple[float, float, float]
    euler_rad: tuple[float, float, float]  # theta, phi, psi
    rates_radps: tuple[float, float, float]  # theta_dot, phi_dot, psi_dot


def measure(s: PlantState, noise: SensorNoise, rng: np.random.Generator) -> Measurement:
    """Sample one noisy measurement of the true state; one draw of 12 normals per call."""
    n = rng.standard_normal(12).tolist()
    p, v, a, r = (
        noise.position_noise_m,
        noise.velocity_noise_mps,
        noise.attitude_noise_rad,
        noise.rate_noise_radps,
    )
    return Measurement(
        (s.x_m + p * n[0], s.y_m + p * n[1], s.z_m + p * n[2]),
        (s.vx_mps + v * n[3], s.vy_mps + v * n[4], s.vz_mps + v * n[5]),
        (s.theta_rad + a * n[6], s.phi_rad + a * n[7], s.psi_rad + a * n[8]),
        (s.theta_dot_radps + r * n[9], s.phi_dot_radps + r * n[10], s.psi_dot_radps + r * n[11]),
    )
