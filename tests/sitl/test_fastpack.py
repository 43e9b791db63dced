"""The plant's fast frames (sitl/fastpack.py) against pymavlink's encode and pack, byte for byte."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sitl import fastpack
from sitl.mav import enable_signing, mavlink, new_codec, parse_datagram

FAST = (fastpack.ATTITUDE, fastpack.LOCAL_POSITION_NED, fastpack.HIL_STATE_QUATERNION)
SPECIAL = (0.0, -0.0, math.inf, -math.inf, math.nan, 1e-45, 3.4e38, -1e-300)


def _value(rng: np.random.Generator, kind: str) -> object:
    """A random value of a field's type; a zero often (MAVLink 2 trims trailing zeros)."""
    if rng.random() < 0.3:
        return 0 if kind not in ("float", "double") else 0.0
    if kind in ("float", "double"):
        if rng.random() < 0.1:
            return float(rng.choice(SPECIAL))
        return float(rng.standard_normal() * 10.0 ** rng.integers(-6, 7))
    bits = int("".join(c for c in kind if c.isdigit()) or 8)
    if kind.startswith("int"):
        return int(rng.integers(-(2 ** (bits - 1)), 2 ** (bits - 1), endpoint=False))
    return int(rng.integers(0, min(2**bits, 2**63), endpoint=False))


def _fields(rng: np.random.Generator, msgtype: type) -> list[object]:
    out: list[object] = []
    for kind, n in zip(msgtype.fieldtypes, msgtype.array_lengths, strict=True):  # type: ignore[attr-defined]
        out.append([_value(rng, kind) for _ in range(n)] if n else _value(rng, kind))
    return out


@pytest.mark.parametrize("fast", FAST, ids=lambda f: f.msgtype.msgname)
def test_frames_are_pymavlinks_byte_for_byte(fast: fastpack.FastFrame) -> None:
    rng = np.random.default_rng(fast.msgid)
    for k in range(3000):
        codec = new_codec(int(rng.integers(0, 256)), int(rng.integers(0, 256)))
        codec.seq = int(rng.integers(0, 256))
        fields = _fields(rng, fast.msgtype)
        if k % 50 == 0:  # every field zero: the payload trims to one byte
            fields = [[0.0] * len(f) if isinstance(f, list) else type(f)(0) for f in fields]
        want = bytes(fast.msgtype(*fields).pack(codec))
        assert fast.frame(codec, *fields) == want, fields
        if k % 50 == 0:
            assert len(want) == 10 + 1 + 2  # header, one payload byte, CRC


def test_a_signing_codec_gets_pymavlinks_signed_frames() -> None:
    codec, reader = new_codec(), new_codec()
    key = bytes(range(32))
    for c in (codec, reader):
        enable_signing(c, key, 0, lambda msg_id: False)
    frame = fastpack.ATTITUDE.frame(codec, 1000, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6)
    assert frame[2] & mavlink.MAVLINK_IFLAG_SIGNED
    (m,), leftover = parse_datagram(reader, frame)
    assert leftover == 0 and m.get_type() == "ATTITUDE" and m.time_boot_ms == 1000
