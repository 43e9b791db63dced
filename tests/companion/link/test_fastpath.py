"""The fast path gives what pymavlink gives: the same messages from the same datagrams
(random fields, ids, sequence numbers, junk, corruption and truncation around them)."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest

from companion.link import fastpath
from companion.link.codec import enable_signing, new_codec, parse_datagram

RNG_SEEDS = range(40)


INTS = {"int8_t": (-128, 128), "uint8_t": (0, 256), "int16_t": (-(1 << 15), 1 << 15),
        "uint16_t": (0, 1 << 16), "int32_t": (-(1 << 31), 1 << 31), "uint32_t": (0, 1 << 32),
        "uint64_t": (0, 1 << 63)}  # fmt: skip


def _random_fields(rng: np.random.Generator, msgtype: type) -> list[object]:
    """Constructor arguments for ``msgtype``: each field over its whole range."""
    t: object = msgtype
    out: list[object] = []
    for name, kind in zip(t.fieldnames, t.fieldtypes, strict=True):  # type: ignore[attr-defined]
        n = t.array_lengths[t.ordered_fieldnames.index(name)]  # type: ignore[attr-defined]
        if kind == "char":  # printable text, or any bytes (NULs, high bytes, UTF-8)
            low, high = (32, 127) if rng.random() < 0.5 else (0, 256)
            out.append(bytes(rng.integers(low, high, int(rng.integers(0, n + 1))).tolist()))
            continue
        values = [_one(rng, kind) for _ in range(max(n, 1))]
        out.append(values if n else values[0])
    return out


def _one(rng: np.random.Generator, kind: str) -> object:
    if kind in ("float", "double"):
        if rng.random() < 0.2:
            return [0.0, -0.0, math.inf, -math.inf, math.nan][int(rng.integers(0, 5))]
        value = float(rng.standard_normal() * 10.0 ** int(rng.integers(-6, 7)))
        return struct.unpack("<f", struct.pack("<f", value))[0] if kind == "float" else value
    low, high = INTS[kind]
    return int(rng.integers(low, high, dtype=np.int64))


def _frame(rng: np.random.Generator, msgtype: type) -> bytes:
    codec = new_codec(int(rng.integers(0, 256)), int(rng.integers(0, 256)))
    codec.seq = int(rng.integers(0, 256))
    fields = _random_fields(rng, msgtype)
    if rng.random() < 0.3:  # zeros: MAVLink 2 trims the payload's trailing zeros
        fields = [0 if isinstance(f, int | float) else f for f in fields]
    return bytes(msgtype(*fields).pack(codec))  # type: ignore[call-arg]


def _same(a: object, b: object) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        return struct.pack("<d", a) == struct.pack("<d", b)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    return type(a) is type(b) and a == b


def _assert_same_message(fast: object, slow: object) -> None:
    assert type(fast) is type(slow)
    for name in slow._fieldnames:  # type: ignore[attr-defined]
        assert _same(getattr(fast, name), getattr(slow, name)), name
    for attr in ("_msgbuf", "_payload", "_crc", "_signed"):
        assert getattr(fast, attr) == getattr(slow, attr), attr
        assert type(getattr(fast, attr)) is type(getattr(slow, attr)), attr
    assert vars(fast._header) == vars(slow._header)  # type: ignore[attr-defined]
    assert fast.get_type() == slow.get_type()  # type: ignore[attr-defined]


def _slow(data: bytes) -> tuple[list[object], int]:
    codec = new_codec()
    messages = codec.parse_buffer(data) or []
    return messages, codec.buf_len()


@pytest.mark.parametrize("seed", RNG_SEEDS)
def test_datagrams_decode_as_pymavlink_decodes_them(seed: int) -> None:
    rng = np.random.default_rng(seed)
    frames = [_frame(rng, fastpath.FAST_MESSAGES[int(rng.integers(0, 6))]) for _ in range(4)]
    if seed % 4 == 1:  # a message the fast path leaves to pymavlink, then fast ones again
        other = new_codec().statustext_encode(4, b"hello").pack(new_codec())
        frames.insert(int(rng.integers(0, 5)), bytes(other))
    data = b"".join(frames)
    if seed % 4 == 2:  # a corrupted byte: a bad CRC somewhere (or a broken header)
        k = int(rng.integers(0, len(data)))
        data = data[:k] + bytes([data[k] ^ 0x5A]) + data[k + 1 :]
    if seed % 4 == 3:  # a truncated tail, and junk in front
        data = bytes(rng.integers(0, 256, 3).tolist()) + data[: int(rng.integers(1, len(data)))]
    fast, leftover = parse_datagram(new_codec(), data)
    slow, slow_leftover = _slow(data)
    assert leftover == slow_leftover
    assert len(fast) == len(slow)
    for f, s in zip(fast, slow, strict=True):
        if s.get_type() in ("BAD_DATA",) or s.get_type().startswith("UNKNOWN"):  # type: ignore[attr-defined]
            assert f.get_type() == s.get_type() and f.get_msgbuf() == s.get_msgbuf()  # type: ignore[attr-defined]
        else:
            _assert_same_message(f, s)


def _assert_same_view(view: object, slow: object) -> None:
    """A :class:`fastpath.FrameView` gives what the companion's loop reads of a message."""
    assert isinstance(view, fastpath.FrameView)
    for name in slow._fieldnames:  # type: ignore[attr-defined]
        assert _same(getattr(view, name), getattr(slow, name)), name
    for method in ("get_type", "get_srcSystem", "get_srcComponent"):
        assert getattr(view, method)() == getattr(slow, method)(), method
    assert view.get_msgbuf() == bytes(slow.get_msgbuf())  # type: ignore[attr-defined]
    assert isinstance(view.get_msgbuf(), bytes)
    for stamp in ("time_usec", "time_boot_ms"):  # what the session takes a frame's time from
        assert hasattr(view, stamp) == hasattr(slow, stamp), stamp


@pytest.mark.parametrize("seed", RNG_SEEDS)
def test_datagrams_decode_as_views_of_what_pymavlink_decodes(seed: int) -> None:
    """The same random datagrams as above, decoded with ``views``: each fast frame a view
    with pymavlink's fields, source and bytes; the rest pymavlink's own messages."""
    rng = np.random.default_rng(500 + seed)
    frames = [_frame(rng, fastpath.FAST_MESSAGES[int(rng.integers(0, 6))]) for _ in range(4)]
    if seed % 4 == 1:
        other = new_codec().statustext_encode(4, b"hello").pack(new_codec())
        frames.insert(int(rng.integers(0, 5)), bytes(other))
    data = b"".join(frames)
    if seed % 4 == 2:
        k = int(rng.integers(0, len(data)))
        data = data[:k] + bytes([data[k] ^ 0x5A]) + data[k + 1 :]
    if seed % 4 == 3:
        data = bytes(rng.integers(0, 256, 3).tolist()) + data[: int(rng.integers(1, len(data)))]
    got, leftover = parse_datagram(new_codec(), data, views=True)
    slow, slow_leftover = _slow(data)
    assert leftover == slow_leftover
    assert len(got) == len(slow)
    for g, s in zip(got, slow, strict=True):
        if isinstance(g, fastpath.FrameView):
            _assert_same_view(g, s)
        elif s.get_type() in ("BAD_DATA",) or s.get_type().startswith("UNKNOWN"):  # type: ignore[attr-defined]
            assert g.get_type() == s.get_type() and g.get_msgbuf() == s.get_msgbuf()  # type: ignore[attr-defined]
        else:
            _assert_same_message(g, s)


def test_every_fast_message_comes_as_a_view() -> None:
    rng = np.random.default_rng(8)
    data = b"".join(_frame(rng, t) for t in fastpath.FAST_MESSAGES)
    views, start = fastpath.parse_frames(new_codec(), data, views=True)
    assert start == len(data)
    assert [v.get_type() for v in views] == [t.msgname for t in fastpath.FAST_MESSAGES]
    assert all(isinstance(v, fastpath.FrameView) for v in views)


def test_the_fast_path_takes_the_periods_frames() -> None:
    rng = np.random.default_rng(7)
    data = b"".join(_frame(rng, t) for t in fastpath.FAST_MESSAGES)
    messages, start = fastpath.parse_frames(new_codec(), data)
    assert start == len(data) and len(messages) == len(fastpath.FAST_MESSAGES)


def test_a_signing_codec_is_left_to_pymavlink() -> None:
    rng = np.random.default_rng(3)
    codec = new_codec()
    enable_signing(codec, bytes(32), 0, lambda msg_id: True)
    messages, start = fastpath.parse_frames(codec, _frame(rng, fastpath.FAST_MESSAGES[0]))
    assert messages == [] and start == 0


@pytest.mark.parametrize("seed", RNG_SEEDS)
def test_the_command_packs_as_pymavlink_packs_it(seed: int) -> None:
    """Random times, 4, 8 or 16 servo values (zeros often: MAVLink 2 trims them), any
    system, component and sequence number."""
    rng = np.random.default_rng(1000 + seed)
    for _ in range(50):
        codec = new_codec(int(rng.integers(0, 256)), int(rng.integers(0, 256)))
        codec.seq = int(rng.integers(0, 256))
        n = int(rng.choice([4, 8, 16]))
        servos = [int(v) if rng.random() > 0.3 else 0 for v in rng.integers(0, 1 << 16, n)]
        time_usec = int(rng.integers(0, 1 << 32)) if rng.random() > 0.1 else 0
        padded = servos + [0] * (16 - n)
        slow = codec.servo_output_raw_encode(time_usec, 0, *padded).pack(codec)
        assert fastpath.servo_frame(codec, time_usec, servos) == bytes(slow)


def test_a_signing_codec_signs_the_command_with_pymavlink() -> None:
    key = bytes(range(32))
    codec, peer = new_codec(), new_codec(1, 1)
    for c in (codec, peer):
        enable_signing(c, key, 0, lambda msg_id: False)
    frame = fastpath.servo_frame(codec, 123_000, [1100, 1200, 1300, 1400])
    assert frame[2] == 1 and len(frame) == 12 + frame[1] + 13  # flagged, with a signature
    (m,) = peer.parse_buffer(frame) or []
    assert m.get_type() == "SERVO_OUTPUT_RAW" and m._signed  # type: ignore[attr-defined]
    assert (m.servo1_raw, m.servo4_raw, m.servo5_raw, m.time_usec) == (1100, 1400, 0, 123_000)
