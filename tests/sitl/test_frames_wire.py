"""Frame mapping (SPEC 2.2) both ways, PWM mapping and clamping, 32-bit time.

What the signs mean physically (nose down flies north, right wing down flies east, NED yaw
clockwise from above) is checked on the plant in test_endpoint.py; that both sides of the
wire use the same copies is tests/test_wire_contract.py.
"""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from sitl import frames, wire

finite = st.floats(-1e3, 1e3, allow_nan=False)


@given(finite, finite, finite)
def test_position_round_trip(x: float, y: float, z: float) -> None:
    assert frames.ned_to_xyz(*frames.xyz_to_ned(x, y, z)) == (x, y, z)


@given(finite, finite, finite)
def test_euler_round_trip(theta: float, phi: float, psi: float) -> None:
    roll, pitch, yaw = frames.paper_to_mav_euler(theta, phi, psi)
    assert frames.mav_to_paper_euler(roll, pitch, yaw) == (theta, phi, psi)


def test_quaternion_matches_rotation_matrix() -> None:
    roll, pitch, yaw = 0.1, -0.2, 0.3
    w, x, y, z = frames.quaternion_ned_frd(roll, pitch, yaw)
    assert w * w + x * x + y * y + z * z == pytest.approx(1.0)
    # Body x axis (forward) in NED from the quaternion vs. ZYX Euler angles.
    fwd_q = np.array([1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y)])
    fwd_e = np.array(
        [math.cos(pitch) * math.cos(yaw), math.cos(pitch) * math.sin(yaw), -math.sin(pitch)]
    )
    np.testing.assert_allclose(fwd_q, fwd_e, atol=1e-12)


@pytest.mark.parametrize(
    ("us", "norm", "clamped"),
    [
        (1000, 0.0, False),
        (1500, 0.025, False),
        (2000, 0.05, False),
        (900, 0.0, True),
        (2500, 0.05, True),
        (0, 0.0, True),
        (65535, 0.05, True),
        (float("nan"), 0.0, True),
    ],
)
def test_pwm_mapping_and_clamping(us: float, norm: float, clamped: bool) -> None:
    got, was_clamped = wire.pwm_us_to_norm(us, 0.05)
    assert got == pytest.approx(norm)
    assert was_clamped is clamped


def test_time_stamps_wrap_at_32_bits() -> None:
    t_us = (1 << 32) + 12_345  # just after SERVO_OUTPUT_RAW.time_usec's ~71.6 min wrap
    assert wire.u32(t_us) == 12_345
    assert wire.u32((1 << 32) - 1) == (1 << 32) - 1
