"""The companion's one conversion between MAVLink's NED/FRD and the paper's frame (SPEC 2.2).

``north = x``, ``east = -y``, ``down = -z``; ``roll = phi``, ``pitch = -theta``,
``yaw = -psi``; the same signs for velocities and rates.
"""

from __future__ import annotations

Vec3 = tuple[float, float, float]


def ned_to_xyz(north: float, east: float, down: float) -> Vec3:
    """NED position or velocity to the paper frame (x forward, y left, z up)."""
    return (north, -east, -down)


def xyz_to_ned(x: float, y: float, z: float) -> Vec3:
    """Paper-frame position or velocity to NED."""
    return (x, -y, -z)


def mav_to_paper_euler(roll: float, pitch: float, yaw: float) -> Vec3:
    """MAVLink (roll, pitch, yaw) to the paper's (theta, phi, psi); also for rates."""
    return (-pitch, roll, -yaw)


def paper_to_mav_euler(theta: float, phi: float, psi: float) -> Vec3:
    """The paper's (theta, phi, psi) to MAVLink (roll, pitch, yaw); also for rates."""
    return (phi, -theta, -psi)
