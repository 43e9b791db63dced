"""The companion's only pymavlink import: MAVLink 2, common dialect, chosen explicitly."""

from __future__ import annotations

import os

os.environ["MAVLINK20"] = "1"  # must precede the pymavlink import (SPEC 4)

from pymavlink.dialects.v20 import common as mavlink
from pymavlink.dialects.v20.common import MAVLink as Codec
from pymavlink.dialects.v20.common import MAVLink_message as Message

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


def parse_datagram(codec: Codec, data: bytes) -> tuple[list[Message], int]:
    """Decode every frame of one UDP datagram; returns (messages, bytes of a truncated tail).

    A partial frame at the end of a datagram is dropped rather than glued to the next.
    """
    messages = codec.parse_buffer(data) or []
    leftover = codec.buf_len()
    if leftover:
        codec.buf = bytearray()
        codec.buf_index = 0
        codec.expected_length = mavlink.HEADER_LEN_V1 + 2
    return messages, leftover


__all__ = [
    "COMPONENT",
    "PLANT_COMPONENT",
    "SYSTEM",
    "U32_MODULUS",
    "Codec",
    "Message",
    "mavlink",
    "new_codec",
    "parse_datagram",
    "u32",
]
