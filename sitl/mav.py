"""The plant's only pymavlink import: MAVLink 2, common dialect, chosen explicitly."""

from __future__ import annotations

import hashlib
import os
import struct
import time
import types
from collections.abc import Callable
from pathlib import Path

os.environ["MAVLINK20"] = "1"  # must precede the pymavlink import (SPEC 4)

from pymavlink.dialects.v20 import common as mavlink
from pymavlink.dialects.v20.common import MAVLink as Codec
from pymavlink.dialects.v20.common import MAVLink_message as Message
from pymavlink.dialects.v20.common import MAVLinkSigning

from sitl.errors import ConfigError

PLANT_SYSTEM = 1
PLANT_COMPONENT = mavlink.MAV_COMP_ID_AUTOPILOT1  # 1
COMPANION_COMPONENT = mavlink.MAV_COMP_ID_ONBOARD_COMPUTER  # 191


def new_codec(system: int = PLANT_SYSTEM, component: int = PLANT_COMPONENT) -> Codec:
    """A MAVLink 2 encoder/decoder that never raises on bad input (returns BAD_DATA)."""
    codec = Codec(None, srcSystem=system, srcComponent=component)
    codec.robust_parsing = True
    return codec


def parse_datagram(codec: Codec, data: bytes) -> tuple[list[Message], int]:
    """Decode every frame of one UDP datagram; returns (messages, bytes of a truncated tail).

    A datagram is self-contained: a partial frame at its end is dropped (and reported)
    rather than glued to the next datagram, which would corrupt that one too. The command
    of every lockstep period takes :func:`_servo_command`; pymavlink parses the rest.
    """
    command = _servo_command(codec, data)
    if command is not None:
        return [command], 0
    messages = codec.parse_buffer(data) or []
    leftover = codec.buf_len()
    if leftover:
        codec.buf = bytearray()
        codec.buf_index = 0
        codec.expected_length = mavlink.HEADER_LEN_V1 + 2
    return messages, leftover


_SERVO = mavlink.MAVLink_servo_output_raw_message
_SERVO_CRC_EXTRA = bytes([_SERVO.crc_extra])
_FRAME_OVERHEAD = 12  # a MAVLink 2 header (10 bytes) and the CRC (2), unsigned
_CRC = struct.Struct("<H")


def _servo_command(codec: Codec, data: bytes) -> Message | None:
    """``data`` as pymavlink's ``decode`` makes it (the same message object: fields,
    header, ``_msgbuf``, ``_payload``, ``_crc``) if it is one whole unsigned
    SERVO_OUTPUT_RAW frame whose CRC checks and ``codec`` checks no signatures; else None.
    pymavlink's ``parse_buffer`` walks a frame through its buffer bookkeeping: 7.4 -> 3.2 us
    a command in a loop, 12.5 -> 5.0 us inside a plant's period (tests/sitl/test_mav.py
    holds this to pymavlink)."""
    n = len(data)
    if (
        codec.signing.secret_key is not None
        or n < _FRAME_OVERHEAD
        or data[0] != mavlink.PROTOCOL_MARKER_V2
        or data[1] != n - _FRAME_OVERHEAD
        or data[2] != 0  # incompatibility flags: a signed frame
        or data[7] | data[8] << 8 | data[9] << 16 != _SERVO.id
    ):
        return None
    crc = _CRC.unpack_from(data, n - 2)[0]
    if frame_crc(data[1 : n - 2], _SERVO_CRC_EXTRA) != crc:
        return None  # pymavlink reports it (BAD_DATA with its reason)
    size = _SERVO.unpacker.size
    payload = data[10 : n - 2]  # MAVLink 2 trims trailing zeros; decode pads them back
    fields = _SERVO.unpacker.unpack(payload[:size] + bytes(max(size - len(payload), 0)))
    m = _SERVO(*[fields[i] for i in _SERVO.orders])
    frame = bytearray(data)
    m._signed = False
    m._msgbuf = frame
    m._payload = frame[6:-2]
    m._crc = crc
    m._header = mavlink.MAVLink_header(_SERVO.id, 0, data[3], data[1], data[4], data[5], data[6])
    return m


def frame_crc(covered: bytes, crc_extra: bytes) -> int:
    """pymavlink's CRC of a frame: x25 over header and payload, then the extra byte."""
    if mavlink.mcrf4xx is None:  # pragma: no cover - pymavlink without its C helper
        return int(mavlink.x25crc(covered + crc_extra).crc)
    return int(mavlink.mcrf4xx(crc_extra, mavlink.mcrf4xx(covered, 0xFFFF)))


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


def resign(codec: Codec, frame: bytes) -> bytes:
    """A signed frame signed again with a fresh time stamp: a lockstep answer sent twice
    must not look like a replay to the receiver."""
    head = frame[:-13] + bytes([codec.signing.link_id])
    head += codec.signing.timestamp.to_bytes(6, "little")
    codec.signing.timestamp += 1  # as pymavlink does: use the stamp, then move past it
    return head + hashlib.sha256(codec.signing.secret_key + head).digest()[:6]


__all__ = [
    "COMPANION_COMPONENT",
    "PLANT_COMPONENT",
    "PLANT_SYSTEM",
    "Codec",
    "Message",
    "enable_signing",
    "load_signing_key",
    "mavlink",
    "new_codec",
    "parse_datagram",
    "resign",
]
