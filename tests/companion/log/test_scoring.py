"""The score's distances (companion/log/scoring.py): numpy's norm, bit for bit."""

import struct

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from companion.log.scoring import _norm


@settings(max_examples=2000)
@given(arrays(np.float64, 3, elements=st.floats(-1e150, 1e150, allow_nan=False)))
def test_the_distance_is_numpys_norm_bit_for_bit(v: np.ndarray) -> None:
    assert struct.pack("<d", _norm(v)) == struct.pack("<d", float(np.linalg.norm(v)))
