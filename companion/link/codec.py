"""The companion's MAVLink 2 codec: pymavlink's common dialect, chosen explicitly."""

from __future__ import annotations

import hashlib
import os
import time
import types
from collections.abc import Callable
from pathlib import Path
from typing import Any, Literal, overload

os.environ["MAVLINK20"] = "1"  # must precede the pymavlink import (SPEC 4)

from pymavlink.dialects.v20 import common as mavlink
from pymavlink.dialects.v20.common import MAVLink as Codec
from pymavlink.dialects.v20.common import MAVLink_message as Message
from pymavlink.dialects.v20.common import MAVLinkSigning

from companion.errors import ConfigError
from companion.link import fastpath

SYSTEM = 1
COMPONENT = mavlink.MAV_COMP_ID_ONBOARD_COMPUTER  # 191
PLANT_COMPONENT = mavlink.MAV_COMP_ID_AUTOPILOT1
U32_MODULUS = 1 << 32  # time_boot_ms and SERVO_OUTPUT_RAW.time_usec are 32-bit (SPEC 2.2)


def u32(value: int) -> int:
    """A time stamp as a 32-bit field carries it (``time_usec`` in us wraps after ~71.6 min)."""
    return value % U32_MODULUS


def new_codec(system: int = SYSTEM, component: int = COMPONENT) -> Codec:
    """A MAVLink 2 encoder/decoder that never raises on bad input (returns BAD_DATA)."""
    codec = Codec(None, srcSystem=system, srcComponent=component)
    codec.robust_parsing = True
    return codec


@overload
def parse_datagram(
    codec: Codec, data: bytes, views: Literal[False] = False
) -> tuple[list[Message], int]: ...


@overload
def parse_datagram(codec: Codec, data: bytes, views: Literal[True]) -> tuple[list[Any], int]: ...


def parse_datagram(codec: Codec, data: bytes, views: bool = False) -> tuple[list[Any], int]:
    """Decode every frame of one UDP datagram; returns (messages, bytes of a truncated tail).

    A partial frame at the end of a datagram is dropped rather than glued to the next.
    The frames every period carries take :mod:`companion.link.fastpath` (with ``views``,
    as its :class:`~companion.link.fastpath.FrameView` records); pymavlink parses the rest
    from the first byte the fast path leaves.
    """
    messages, start = fastpath.parse_frames(codec, data, views)
    if start == len(data):
        return messages, 0
    messages += codec.parse_buffer(data[start:] if start else data) or []
    leftover = codec.buf_len()
    if leftover:
        codec.buf = bytearray()
        codec.buf_index = 0
        codec.expected_length = mavlink.HEADER_LEN_V1 + 2
    return messages, leftover


# ---- MAVLink 2 signing (SPEC 4) ------------------------------------------------------

KEY_BYTES = 32
SIGNING_EPOCH_S = 1_420_070_400  # 2015-01-01: signing time stamps count 10 us from here
NEW_STREAM_SLACK = 6_000_000  # 60 s in 10 us units: how old a new stream's first frame may be


def load_signing_key(path: str) -> bytes:
    """The 32-byte secret: a file of exactly 32 bytes is the key itself; anything else is a
    passphrase, hashed with SHA-256 as MAVProxy's ``signing setup PASSPHRASE`` does."""
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise ConfigError(f"--signing-key {path}: cannot read ({exc.strerror})") from None
    if len(data) == KEY_BYTES:
        return data
    passphrase = data.strip()
    if not passphrase:
        raise ConfigError(f"--signing-key {path}: empty (a 32-byte key or a passphrase)")
    return hashlib.sha256(passphrase).digest()


class WallClockSigning(MAVLinkSigning):
    """pymavlink's signing state with a time stamp that never falls behind the wall clock.
    pymavlink counts it up by one per frame from where it was set, so a link that sends
    fewer than 100,000 frames a second drifts behind, and a peer that joins a minute later
    takes the stream for an old one (``NEW_STREAM_SLACK``) and refuses all of it."""

    @property
    def timestamp(self) -> int:
        wall = round((time.time() - SIGNING_EPOCH_S) * 100_000)
        return max(self._timestamp, wall)

    @timestamp.setter
    def timestamp(self, value: int) -> None:
        self._timestamp = value


def enable_signing(
    codec: Codec, key: bytes, link_id: int, unsigned_ok: Callable[[int], bool]
) -> None:
    """Sign every frame ``codec`` packs and accept, of the frames it decodes, only those
    with a valid signature and a fresh time stamp, or unsigned ones ``unsigned_ok`` allows
    by message id. Rejected frames decode as BAD_DATA ("Invalid signature")."""
    codec.signing = WallClockSigning()
    codec.signing.secret_key = key
    codec.signing.sign_outgoing = True
    codec.signing.link_id = link_id
    codec.signing.allow_unsigned_callback = lambda mav, msg_id: unsigned_ok(msg_id)
    codec.check_signature = types.MethodType(_check_signature, codec)


def _check_signature(self: Codec, msgbuf: bytearray, src_system: int, src_component: int) -> bool:
    """pymavlink's check in the safe order: the signature first, then the time stamp.
    (pymavlink records a frame's time stamp before it verifies the signature, so a single
    forged frame with a future time stamp would lock the genuine stream out.)"""
    digest = hashlib.sha256(self.signing.secret_key + bytes(msgbuf[:-6])).digest()[:6]
    if digest != bytes(msgbuf[-6:]):
        return False
    timestamp = int.from_bytes(msgbuf[-12:-6], "little")
    stream = (msgbuf[-13], src_system, src_component)
    last = self.signing.stream_timestamps.get(stream)
    if last is not None and timestamp <= last:
        return False  # a replayed (or reordered) frame
    if last is None and timestamp + NEW_STREAM_SLACK < self.signing.timestamp:
        return False  # a new stream that starts with an old frame
    self.signing.stream_timestamps[stream] = timestamp
    self.signing.timestamp = max(self.signing.timestamp, timestamp)
    return True


__all__ = [
    "COMPONENT",
    "PLANT_COMPONENT",
    "SYSTEM",
    "U32_MODULUS",
    "Codec",
    "Message",
    "enable_signing",
    "load_signing_key",
    "mavlink",
    "new_codec",
    "parse_datagram",
    "u32",
]
