"""The horizontal control in the vehicle's heading frame, for a vehicle that is let yaw.

The linear model (38) takes psi = 0: ``x'' = g theta``, ``y'' = -g phi``. Of (36), at small
pitch and roll but any yaw, ``(x'', y'') = g R(psi) (theta, -phi)`` with ``R`` the rotation
by psi about z. In the frame turned with the heading the model (38) holds again, so when
the yaw-last allocation lets the vehicle yaw (``companion/allocation.py``) the LQR works on
the position, velocity and reference of x and y turned by ``-psi``; at psi = 0 nothing
changes. The reference's own yaw stays zero, its rate is neglected in the turn.
"""

from __future__ import annotations

import numpy as np

from companion.state import IPS, IVX, IVY, IX, IY

_HORIZONTAL = np.array((IX, IY))
_HORIZONTAL_RATE = np.array((IVX, IVY))


def to_heading_frame(x: np.ndarray, derivs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``x`` (12) and the reference's flat derivatives ``derivs`` (5, 3) with their x and y
    parts turned by the measured yaw's ``-psi`` (angles and z untouched)."""
    psi = x[IPS]
    c, s = np.cos(psi), np.sin(psi)
    turn = np.array(((c, s), (-s, c)))  # R(psi) transposed
    xh = x.copy()
    xh[_HORIZONTAL] = turn @ x[_HORIZONTAL]
    xh[_HORIZONTAL_RATE] = turn @ x[_HORIZONTAL_RATE]
    dh = derivs.copy()
    dh[:, :2] = derivs[:, :2] @ turn.T
    return xh, dh
