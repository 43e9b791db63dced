"""The state vector's order is one definition, and it is the order of (38)."""

from __future__ import annotations

import numpy as np

from companion.model import ModelParams
from companion.planning.quadrotor import linear_model
from companion.state import (
    ANGLES,
    IDPH,
    IDPS,
    IDTH,
    IPH,
    IPS,
    ITH,
    IVX,
    IVY,
    IVZ,
    IX,
    IY,
    IZ,
    N_STATES,
    POSITION,
    RATES,
    VELOCITY,
    state_vector,
)


def test_the_order_is_the_papers() -> None:
    # SPEC 3.1 / (38): x, x', y, y', z, z', theta, theta', phi, phi', psi, psi'.
    assert tuple(range(12)) == (IX, IVX, IY, IVY, IZ, IVZ, ITH, IDTH, IPH, IDPH, IPS, IDPS)
    assert N_STATES == 12


def test_the_linear_model_reads_the_indices_as_named() -> None:
    """(38): each position's derivative is its velocity, x'' = g theta, y'' = -g phi."""
    p = ModelParams()
    m = linear_model(p)
    for pos, vel in zip([*POSITION, *ANGLES], [*VELOCITY, *RATES], strict=True):
        assert m.A[pos, vel] == 1.0
    assert m.A[IVX, ITH] == p.gravity_mps2
    assert m.A[IVY, IPH] == -p.gravity_mps2
    assert m.B[IVZ, 0] == 1.0 / p.mass_kg
    assert m.B[IDPS, 3] == 1.0 / p.inertia_yaw_kgm2
    assert np.count_nonzero(m.A) == 8


def test_state_vector_puts_each_quantity_where_the_names_say() -> None:
    x = state_vector((1.0, 2.0, 3.0), (4.0, 5.0, 6.0), (7.0, 8.0, 9.0), (10.0, 11.0, 12.0))
    assert x.shape == (N_STATES,)
    assert (x[IX], x[IY], x[IZ]) == (1.0, 2.0, 3.0)
    assert (x[IVX], x[IVY], x[IVZ]) == (4.0, 5.0, 6.0)
    assert (x[ITH], x[IPH], x[IPS]) == (7.0, 8.0, 9.0)
    assert (x[IDTH], x[IDPH], x[IDPS]) == (10.0, 11.0, 12.0)
    assert sorted([*POSITION, *VELOCITY, *ANGLES, *RATES]) == list(range(N_STATES))
