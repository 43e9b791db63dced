"""The plant's fast decode of the per-period command gives what pymavlink gives: the same
message from the same datagram (random fields, ids, sequence numbers; corrupted,
truncated, lengthened, signed, doubled), and leaves every other datagram to pymavlink."""

from __future__ import annotations

import struct

import numpy as np
import pytest

from sitl import mav
from sitl.mav import enable_signing, mavlink, new_codec, parse_datagram

SERVO = mavlink.MAVLink_servo_output_raw_message
U16 = 1 << 16


def _command(rng: np.random.Generator, codec: mavlink.MAVLink | None = None) -> bytes:
    """A SERVO_OUTPUT_RAW frame of random fields (often zeros, which MAVLink 2 trims),
    from a random system, component and sequence number."""
    codec = codec or new_codec(int(rng.integers(0, 256)), int(rng.integers(0, 256)))
    codec.seq = int(rng.integers(0, 256))
    servos = [int(v) if rng.random() > 0.3 else 0 for v in rng.integers(0, U16, 16)]
    time_usec = int(rng.integers(0, 1 << 32)) if rng.random() > 0.1 else 0
    port = int(rng.integers(0, 256)) if rng.random() > 0.5 else 0
    msg = SERVO(time_usec, port, *servos[:8], *servos[8:])
    return bytes(msg.pack(codec))


def _slow(codec: mavlink.MAVLink, data: bytes) -> tuple[list[object], int]:
    """pymavlink alone, as ``parse_datagram`` was before the fast decode."""
    messages = codec.parse_buffer(data) or []
    leftover = codec.buf_len()
    codec.buf = bytearray()
    codec.buf_index = 0
    codec.expected_length = mavlink.HEADER_LEN_V1 + 2
    return messages, leftover


def _assert_same(fast: list[object], slow: list[object]) -> None:
    assert [type(m) for m in fast] == [type(m) for m in slow]
    for a, b in zip(fast, slow, strict=True):
        assert a.get_type() == b.get_type()  # type: ignore[attr-defined]
        if a.get_type() == "BAD_DATA":  # type: ignore[attr-defined]
            assert a.reason == b.reason  # type: ignore[attr-defined]
            continue
        for name in b._fieldnames:  # type: ignore[attr-defined]
            x, y = getattr(a, name), getattr(b, name)
            assert type(x) is type(y) and x == y, name
        for attr in ("_msgbuf", "_payload", "_crc", "_signed"):
            assert getattr(a, attr) == getattr(b, attr), attr
            assert type(getattr(a, attr)) is type(getattr(b, attr)), attr
        assert vars(a._header) == vars(b._header)  # type: ignore[attr-defined]


@pytest.mark.parametrize("seed", range(20))
def test_a_command_decodes_as_pymavlink_decodes_it(seed: int) -> None:
    rng = np.random.default_rng(seed)
    for _ in range(100):
        frame = _command(rng)
        assert mav._servo_command(new_codec(), frame) is not None  # the fast decode took it
        _assert_same(parse_datagram(new_codec(), frame)[0], _slow(new_codec(), frame)[0])


def _variants(rng: np.random.Generator, frame: bytes) -> list[bytes]:
    """The frame broken or extended in the ways a wire or a peer breaks it."""
    flip = bytearray(frame)
    k = int(rng.integers(0, len(frame)))
    flip[k] ^= 1 << int(rng.integers(0, 8))
    heartbeat = new_codec().heartbeat_encode(18, 8, 0, 0, 4).pack(new_codec())
    other_id = bytearray(frame)
    other_id[7] = 0
    flagged = bytearray(frame)  # marked signed, with no signature, its CRC made good
    flagged[2] = mavlink.MAVLINK_IFLAG_SIGNED
    extra = bytes([SERVO.crc_extra])
    flagged[-2:] = struct.pack("<H", mav.frame_crc(bytes(flagged[1:-2]), extra))
    compat = bytearray(frame)  # a compatibility flag set, its CRC made good
    compat[3] = 1
    compat[-2:] = struct.pack("<H", mav.frame_crc(bytes(compat[1:-2]), extra))
    longer = bytearray(frame[:-2]) + bytes([7]) * (40 - frame[1])  # a payload past the message's
    longer[1] = 40
    longer += struct.pack("<H", mav.frame_crc(bytes(longer[1:]), extra))
    return [
        bytes(compat),
        bytes(longer),
        bytes(flip),
        frame[: int(rng.integers(0, len(frame)))],  # truncated
        frame + bytes([int(rng.integers(0, 256))]),  # a byte too many
        frame + frame,  # two commands in one datagram
        bytes(heartbeat) + frame,
        frame + bytes(heartbeat),
        bytes(other_id),
        bytes(flagged),
    ]


@pytest.mark.parametrize("seed", range(20))
def test_anything_else_is_pymavlinks(seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    for _ in range(50):
        for data in _variants(rng, _command(rng)):
            fast, slow = parse_datagram(new_codec(), data), _slow(new_codec(), data)
            _assert_same(fast[0], slow[0])
            assert fast[1] == slow[1]


def test_a_signing_plant_checks_every_command_with_pymavlink() -> None:
    rng = np.random.default_rng(7)
    key = bytes(range(32))
    sender = new_codec(1, mavlink.MAV_COMP_ID_ONBOARD_COMPUTER)
    enable_signing(sender, key, 0, lambda i: False)
    signed = _command(rng, sender)
    unsigned = _command(rng)
    for data in (signed, unsigned):
        plant = new_codec()
        enable_signing(plant, key, 0, lambda i: False)
        assert mav._servo_command(plant, data) is None
        got, slow_codec = parse_datagram(plant, data)[0], new_codec()
        enable_signing(slow_codec, key, 0, lambda i: False)
        _assert_same(got, _slow(slow_codec, data)[0])
    assert parse_datagram(new_codec(), signed)[0][0].get_type() == "SERVO_OUTPUT_RAW"
    assert struct.unpack_from("<B", signed, 2)[0] == mavlink.MAVLINK_IFLAG_SIGNED
