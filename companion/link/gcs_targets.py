"""Position targets as the autopilots read them (SPEC 4): MAVLink fields -> a NED goal.

``SET_POSITION_TARGET_LOCAL_NED`` with the frame's meaning as ArduPilot's "Copter
Commands in Guided Mode" documents it: ``LOCAL_NED`` (1) and ``BODY_NED`` (8) give
positions from the local origin (8 turns only velocities into the heading frame, and
velocities are not taken); ``LOCAL_OFFSET_NED`` (7) an offset from where the vehicle is;
``BODY_OFFSET_NED`` (9) an offset in the heading frame (x forward, y right, z down). A
review of ArduPilot's code reports that it treats 8 like 9 (offset, heading frame); this
port follows the documentation, which MAVProxy's ``position`` (frame 8) is written
against: docs/GROUND_STATION.md. ``SET_POSITION_TARGET_GLOBAL_INT``
and ``MAV_CMD_DO_REPOSITION`` go through the plant's local tangent plane. Each function
returns the goal, or why the target cannot be flown.
"""

from __future__ import annotations

import math
from typing import Any

from companion.geodesy import TangentPlane
from companion.link.codec import mavlink

Ned = tuple[float, float, float]
POSITION_IGNORED = (
    mavlink.POSITION_TARGET_TYPEMASK_X_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_Y_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_Z_IGNORE
)
FROM_ORIGIN = (mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_BODY_NED)
OFFSET = mavlink.MAV_FRAME_LOCAL_OFFSET_NED
BODY_OFFSET = mavlink.MAV_FRAME_BODY_OFFSET_NED
AMSL = (mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_INT)
ABOVE_HOME = (mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)
UNSET_INT = 2**31 - 1  # COMMAND_INT's "no value" for x, y (DO_REPOSITION: stay)


def local_target(m: Any, here_ned: Ned, yaw_rad: float) -> Ned | str:
    """A ``SET_POSITION_TARGET_LOCAL_NED``'s goal; ``yaw_rad`` is the vehicle's NED heading."""
    if m.type_mask & POSITION_IGNORED:
        return "the target has no position (velocity and acceleration targets are not flown)"
    x, y, z = float(m.x), float(m.y), float(m.z)
    if not all(math.isfinite(v) for v in (x, y, z)):
        return "non-finite position"
    frame = m.coordinate_frame
    if frame in FROM_ORIGIN:
        return (x, y, z)
    if frame == OFFSET:
        return (here_ned[0] + x, here_ned[1] + y, here_ned[2] + z)
    if frame == BODY_OFFSET:  # forward/right in the heading frame
        c, s = math.cos(yaw_rad), math.sin(yaw_rad)
        return (here_ned[0] + c * x - s * y, here_ned[1] + s * x + c * y, here_ned[2] + z)
    return (
        f"frame {frame} not supported for a local target; use LOCAL_NED (1), "
        "LOCAL_OFFSET_NED (7), BODY_NED (8) or BODY_OFFSET_NED (9)"
    )


def global_goal(
    plane: TangentPlane, frame: int, lat_deg: float, lon_deg: float, alt_m: float, here_ned: Ned
) -> Ned | str:
    """A global position (altitude AMSL or above home) as a local NED goal; a NaN altitude
    keeps the vehicle's height (QGroundControl's "go to location" sends the current one)."""
    if not (math.isfinite(lat_deg) and math.isfinite(lon_deg)):
        return "non-finite latitude or longitude"
    if frame not in AMSL + ABOVE_HOME:
        return (
            f"frame {frame} not supported for a global target; use GLOBAL (0, 5) or "
            "GLOBAL_RELATIVE_ALT (3, 6)"
        )
    n, e, d = plane.to_local(lat_deg, lon_deg, plane.alt_m)
    if not math.isfinite(alt_m):
        d = here_ned[2]
    elif frame in AMSL:
        d = plane.alt_m - alt_m
    else:  # above home, which is on the ground at the origin's altitude
        d = -alt_m
    return (n, e, d)


def global_int_target(m: Any, plane: TangentPlane, here_ned: Ned) -> Ned | str:
    """A ``SET_POSITION_TARGET_GLOBAL_INT``'s goal."""
    if m.type_mask & POSITION_IGNORED:
        return "the target has no position (velocity and acceleration targets are not flown)"
    return global_goal(
        plane, m.coordinate_frame, m.lat_int * 1e-7, m.lon_int * 1e-7, float(m.alt), here_ned
    )


def reposition_goal(m: Any, plane: TangentPlane, here_ned: Ned) -> Ned | str:
    """``MAV_CMD_DO_REPOSITION`` (COMMAND_INT: x, y in 1e-7 deg; COMMAND_LONG: param5,
    param6 in deg, frame GLOBAL as MAVLink takes it, altitude AMSL; ArduPilot reads a
    COMMAND_LONG's altitude above home instead): latitude, longitude, altitude; unset
    ones stay."""
    here = plane.to_global(*here_ned)
    if m.get_type() == "COMMAND_INT":
        frame = m.frame
        lat = here[0] if m.x == UNSET_INT else m.x * 1e-7
        lon = here[1] if m.y == UNSET_INT else m.y * 1e-7
    else:
        frame = mavlink.MAV_FRAME_GLOBAL
        lat = here[0] if math.isnan(m.param5) else float(m.param5)
        lon = here[1] if math.isnan(m.param6) else float(m.param6)
    return global_goal(
        plane, frame, lat, lon, float(m.param7 if m.get_type() == "COMMAND_LONG" else m.z), here_ned
    )
