"""Level first (SPEC 3.5, beyond the paper): when no plan can start from the measured state.

A fault in the middle of an aggressive move may be diagnosed only once the vehicle is
tilted past what its damaged motor can hold: at t_r the measured state alone asks more of
that motor than its post-fault bounds give, so no re-plan can start from it
(:class:`~companion.errors.UnflyableStartError`), and continuing makes the LQR chase a
reference the vehicle cannot fly, with a tilt it cannot hold, until it falls (two of the
re-planning sweep's 40 % flights on the 1.4 kg vehicle, 0.5 m up, did).

Instead the companion first levels the vehicle and stops its fall. The reference follows
the vehicle horizontally (its measured position and velocity) at the height the reference
had at t_r, tilted as the vehicle is but never more than :data:`LEVEL_STEP_RAD` from it
towards level, so the LQR's only work is the attitude, a step at a time, and the height,
and the yaw-last allocation gives up yaw torque as freely as it must (a weak motor leaves
little else). Once the vehicle is level (pitch and roll within :data:`LEVEL_RAD`, their
rates within :data:`LEVEL_RATE_RADPS`) and no longer sinking, the decision runs again from
where it is. If no re-plan fits then, or the vehicle spins faster than the yaw limit (the
LQR's heading frame neglects the yaw rate, so a fast plan flown while spinning fails), the
paper's slow critically damped stop follows from the measured state at the held height,
then the hold and the rest-to-rest plan under (30).
"""

from __future__ import annotations

from dataclasses import dataclass
from math import radians

import numpy as np

from companion.planning.profile import N_BC
from companion.state import IDPH, IDTH, IPH, IPS, ITH, IVZ, IX, IY, VELOCITY

LEVEL_STEP_RAD = radians(20.0)  # the most pitch or roll error the levelling asks at once
LEVEL_RAD = radians(5.0)  # pitch and roll within this count as level
LEVEL_RATE_RADPS = radians(10.0)  # and their rates within this
SINK_MPS = 0.1  # sinking slower than this counts as no longer falling
MIN_S = 0.1  # levelled for at least this long before deciding again


@dataclass(frozen=True)
class Recovery:
    """Levelling the vehicle from ``t0_s`` on, at the height ``height_m`` (paper frame)."""

    t0_s: float
    height_m: float
    stop_why: str | None = None  # the decision after it found nothing: take the stop, and why

    def reference(self, x: np.ndarray, gravity_mps2: float, turned: bool = True) -> np.ndarray:
        """Flat-output derivatives (5, 3): the vehicle's horizontal position and velocity
        as measured, and the held height at rest. Its tilt is the vehicle's brought to
        within :data:`LEVEL_STEP_RAD` of it, towards level (none once the vehicle is within
        that): the acceleration of (41), ``g (theta, -phi)`` in the heading frame, turned
        by the yaw when the LQR works in that frame (``turned``, the yaw-last allocation;
        without it the LQR takes psi = 0). The LQR, linear about hover, is never asked to
        undo a large tilt at once, whose torque it would then have to brake with the
        damaged motor."""
        d = np.zeros((N_BC, 3))
        d[0, 0], d[0, 1], d[0, 2] = x[IX], x[IY], self.height_m
        d[1, :2] = x[VELOCITY][:2]
        theta = x[ITH] - np.clip(x[ITH], -LEVEL_STEP_RAD, LEVEL_STEP_RAD)
        phi = x[IPH] - np.clip(x[IPH], -LEVEL_STEP_RAD, LEVEL_STEP_RAD)
        psi = x[IPS] if turned else 0.0
        c, s = np.cos(psi), np.sin(psi)
        ax, ay = gravity_mps2 * theta, -gravity_mps2 * phi  # heading frame
        d[2, 0], d[2, 1] = c * ax - s * ay, s * ax + c * ay
        return d

    def level(self, t_s: float, x: np.ndarray) -> bool:
        """Level, not sinking, and at least :data:`MIN_S` into the recovery."""
        return bool(
            t_s - self.t0_s >= MIN_S
            and abs(x[ITH]) < LEVEL_RAD
            and abs(x[IPH]) < LEVEL_RAD
            and abs(x[IDTH]) < LEVEL_RATE_RADPS
            and abs(x[IDPH]) < LEVEL_RATE_RADPS
            and x[IVZ] > -SINK_MPS
        )

    def stop_from(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Where the paper's stop starts: the vehicle's horizontal position and velocity at
        the held height, not climbing or sinking."""
        p0 = np.array([x[IX], x[IY], self.height_m])
        v0 = np.array([*x[VELOCITY][:2], 0.0])
        return p0, v0
