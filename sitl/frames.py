"""The plant's one conversion between the paper's frame and MAVLink's (SPEC 2.2).

Paper: world x forward, y left, z up; body likewise; (theta, phi, psi) pitch, roll,
yaw as in (36). MAVLink: world NED, body FRD. The mapping is fixed::

    north = x, east = -y, down = -z;  roll = phi, pitch = -theta, yaw = -psi

with the same signs for velocities and angular rates.
"""

from __future__ import annotations

from math import cos, sin

Vec3 = tuple[float, float, float]


def xyz_to_ned(x: float, y: float, z: float) -> Vec3:
    """Paper-frame position or velocity (x, y, z) to NED (north, east, down)."""
    return (x, -y, -z)


def ned_to_xyz(north: float, east: float, down: float) -> Vec3:
    """NED position or velocity to the paper frame (x, y, z)."""
    return (north, -east, -down)


def paper_to_mav_euler(theta: float, phi: float, psi: float) -> Vec3:
    """Paper (theta, phi, psi) to MAVLink (roll, pitch, yaw); also for rates."""
    return (phi, -theta, -psi)


def mav_to_paper_euler(roll: float, pitch: float, yaw: float) -> Vec3:
    """MAVLink (roll, pitch, yaw) to paper (theta, phi, psi); also for rates."""
    return (-pitch, roll, -yaw)


def quaternion_ned_frd(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """Hamilton quaternion (w, x, y, z) of the FRD body in NED, ZYX Euler angles."""
    cr, sr = cos(0.5 * roll), sin(0.5 * roll)
    cp, sp = cos(0.5 * pitch), sin(0.5 * pitch)
    cy, sy = cos(0.5 * yaw), sin(0.5 * yaw)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )
