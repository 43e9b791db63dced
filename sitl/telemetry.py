"""Encoding the plant's outgoing frames: state, ground truth, heartbeat, text.

Every value goes through :mod:`sitl.frames` on its way to NED/FRD.
"""

from __future__ import annotations

from math import cos, degrees, radians

from sitl import fastpack
from sitl.dynamics import PlantState
from sitl.frames import paper_to_mav_euler, quaternion_ned_frd, xyz_to_ned
from sitl.mav import Codec, mavlink
from sitl.sensors import Measurement
from sitl.wire import u32

# Local tangent plane origin for HIL_STATE_QUATERNION's lat/lon: Concordia University,
# Montreal, where the paper's Qball-X4 flew.
HOME_LAT_DEG = 45.4973
HOME_LON_DEG = -73.5790
HOME_ALT_MM = 36000
EARTH_RADIUS_M = 6378137.0
DEG_PER_RAD = degrees(1.0)


def state_frames(codec: Codec, t_us: int, meas: Measurement) -> list[bytes]:
    """ATTITUDE and LOCAL_POSITION_NED of a measurement, stamped with simulation time."""
    t_ms = u32(t_us // 1000)
    roll, pitch, yaw = paper_to_mav_euler(*meas.euler_rad)
    p_rate, q_rate, r_rate = paper_to_mav_euler(*meas.rates_radps)
    n, e, d = xyz_to_ned(*meas.pos_xyz_m)
    vn, ve, vd = xyz_to_ned(*meas.vel_xyz_mps)
    return [
        fastpack.ATTITUDE.frame(codec, t_ms, roll, pitch, yaw, p_rate, q_rate, r_rate),
        fastpack.LOCAL_POSITION_NED.frame(codec, t_ms, n, e, d, vn, ve, vd),
    ]


def truth_state_frame(codec: Codec, t_us: int, s: PlantState) -> bytes:
    """The true state as HIL_STATE_QUATERNION (position on a local tangent plane at home)."""
    roll, pitch, yaw = paper_to_mav_euler(s.theta_rad, s.phi_rad, s.psi_rad)
    p_rate, q_rate, r_rate = paper_to_mav_euler(s.theta_dot_radps, s.phi_dot_radps, s.psi_dot_radps)
    n, e, d = xyz_to_ned(s.x_m, s.y_m, s.z_m)
    vn, ve, vd = xyz_to_ned(s.vx_mps, s.vy_mps, s.vz_mps)
    lat = HOME_LAT_DEG + n / EARTH_RADIUS_M * DEG_PER_RAD
    lon = HOME_LON_DEG + e / (EARTH_RADIUS_M * cos(radians(HOME_LAT_DEG))) * DEG_PER_RAD
    return fastpack.HIL_STATE_QUATERNION.frame(
        codec,
        t_us,
        quaternion_ned_frd(roll, pitch, yaw),
        p_rate,
        q_rate,
        r_rate,
        round(lat * 1e7),
        round(lon * 1e7),
        HOME_ALT_MM - round(d * 1000.0),
        _cm_s(vn),
        _cm_s(ve),
        _cm_s(vd),
        0,
        0,
        0,
        0,
        0,
    )


def truth_loss_frames(codec: Codec, t_us: int, loss: tuple[float, ...]) -> list[bytes]:
    """The true loss of effectiveness per motor as NAMED_VALUE_FLOAT ``W_TRUE1..4``."""
    t_ms = u32(t_us // 1000)
    return [
        codec.named_value_float_encode(t_ms, f"W_TRUE{i + 1}".encode(), w).pack(codec)
        for i, w in enumerate(loss)
    ]


def heartbeat_frame(codec: Codec) -> bytes:
    return codec.heartbeat_encode(
        mavlink.MAV_TYPE_QUADROTOR,
        mavlink.MAV_AUTOPILOT_GENERIC,
        mavlink.MAV_MODE_FLAG_SAFETY_ARMED | mavlink.MAV_MODE_FLAG_HIL_ENABLED,
        0,
        mavlink.MAV_STATE_ACTIVE,
    ).pack(codec)


def statustext_frame(codec: Codec, severity: int, text: str) -> bytes:
    """STATUSTEXT, truncated to the field's 50 characters."""
    return codec.statustext_encode(severity, text.encode("ascii", "replace")[:50]).pack(codec)


def _cm_s(v_mps: float) -> int:
    return max(-32768, min(32767, round(v_mps * 100.0)))
