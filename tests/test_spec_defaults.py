"""SPEC 2.1's parameters, written out here (not read from the code), pinned on both sides of
the wire: the plant's copy and the companion's copy must each equal the SPEC table."""

import dataclasses

import pytest

from companion.model import ModelParams
from sitl.params import VehicleParams

SPEC_2_1 = {
    "mass_kg": 1.4,
    "arm_length_m": 0.2,
    "thrust_gain_n": 120.0,
    "inertia_pitch_kgm2": 0.03,
    "inertia_roll_kgm2": 0.03,
    "inertia_yaw_kgm2": 0.04,
    "yaw_gain_m": 0.0333,
    "motor_bandwidth_radps": 15.0,
    "pwm_max_norm": 0.05,
    "gravity_mps2": 9.81,
    "control_period_s": 0.005,
}


@pytest.mark.parametrize("params", [VehicleParams(), ModelParams()], ids=["sitl", "companion"])
def test_defaults_are_spec_2_1(params: object) -> None:
    assert dataclasses.asdict(params) == SPEC_2_1  # type: ignore[call-overload]
    assert params.hover_pwm_norm == pytest.approx(0.02861, abs=5e-6)  # type: ignore[attr-defined]
