"""The state vector's one definition (SPEC 3.1): the order of the paper's (38)-(39).

``x = (x, x', y, y', z, z', theta, theta', phi, phi', psi, psi')`` in the paper's frame
(z up; theta pitch, phi roll, psi yaw). Every module reads and builds it through these
names; ``tests/companion/test_state.py`` pins them to (38).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

N_STATES = 12
IX, IVX, IY, IVY, IZ, IVZ, ITH, IDTH, IPH, IDPH, IPS, IDPS = range(N_STATES)


def _index(*i: int) -> np.ndarray:
    out = np.array(i)
    out.setflags(write=False)
    return out


POSITION = _index(IX, IY, IZ)  # m
VELOCITY = _index(IVX, IVY, IVZ)  # m/s
ANGLES = _index(ITH, IPH, IPS)  # rad: pitch, roll, yaw
RATES = _index(IDTH, IDPH, IDPS)  # rad/s


def state_vector(
    pos_xyz_m: Sequence[float],
    vel_xyz_mps: Sequence[float],
    euler_rad: Sequence[float],
    rates_radps: Sequence[float],
) -> np.ndarray:
    """The 12-state vector from position, velocity, (pitch, roll, yaw) and their rates
    (placed as plain floats, then one array: a fancy-indexed assignment each cost 1 us)."""
    x = [0.0] * N_STATES
    x[IX], x[IY], x[IZ] = pos_xyz_m
    x[IVX], x[IVY], x[IVZ] = vel_xyz_mps
    x[ITH], x[IPH], x[IPS] = euler_rad
    x[IDTH], x[IDPH], x[IDPS] = rates_radps
    return np.array(x, dtype=float)
