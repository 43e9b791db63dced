"""Plant telemetry into state: pairs of one time stamp, the frame conversion, bad input."""

from __future__ import annotations

import math
from typing import Any

from companion.link.codec import new_codec, parse_datagram
from companion.link.telemetry import StateAssembler
from companion.state import IDTH, IPS, ITH, IVY, IX, IY, IZ

PLANT = new_codec(1, 1)
OTHER = new_codec(1, 42)
RX = new_codec(255, 0)


def _att(t_ms: int, pitch: float = 0.1, codec: Any = PLANT) -> Any:
    frame = codec.attitude_encode(t_ms, 0.0, pitch, 0.3, 0.0, 0.2, 0.0).pack(codec)
    return parse_datagram(RX, frame)[0][0]


def _pos(t_ms: int, north: float = 1.0, codec: Any = PLANT) -> Any:
    frame = codec.local_position_ned_encode(t_ms, north, 2.0, -0.5, 0.0, 0.4, 0.0).pack(codec)
    return parse_datagram(RX, frame)[0][0]


def test_a_pair_of_one_time_stamp_is_one_state_in_the_papers_frame() -> None:
    a = StateAssembler()
    assert a.offer(_att(10)) is None
    got = a.offer(_pos(10))
    assert got is not None
    t_ms, x = got
    assert t_ms == 10
    assert (x[IX], x[IY], x[IZ]) == (1.0, -2.0, 0.5)  # north, -east, -down
    # float32 on the wire: equal to 1e-6
    assert math.isclose(x[IVY], -0.4, rel_tol=1e-6)  # -east
    assert math.isclose(x[ITH], -0.1, rel_tol=1e-6)  # theta = -pitch
    assert math.isclose(x[IPS], -0.3, rel_tol=1e-6)  # psi = -yaw
    assert math.isclose(x[IDTH], -0.2, rel_tol=1e-6)


def test_halves_of_different_time_stamps_do_not_pair_and_stale_ones_go() -> None:
    a = StateAssembler()
    assert a.offer(_att(10)) is None
    assert a.offer(_pos(15)) is None
    assert a.offer(_att(15)) is not None
    assert a.offer(_pos(10)) is None  # its ATTITUDE was dropped as stale when 15 paired


def test_frames_from_another_component_or_not_finite_are_counted_not_used() -> None:
    a = StateAssembler()
    assert a.offer(_att(10, codec=OTHER)) is None
    assert a.offer(_pos(10)) is None
    assert a.offer(_att(10, pitch=math.nan)) is None
    assert a.rejected == 2
    assert a.offer(_att(10)) is not None
