"""The plant's only pymavlink import: MAVLink 2, common dialect, chosen explicitly."""

from __future__ import annotations

import os

os.environ["MAVLINK20"] = "1"  # must precede the pymavlink import (SPEC 4)

from pymavlink.dialects.v20 import common as mavlink
from pymavlink.dialects.v20.common import MAVLink as Codec
from pymavlink.dialects.v20.common import MAVLink_message as Message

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
    rather than glued to the next datagram, which would corrupt that one too.
    """
    messages = codec.parse_buffer(data) or []
    leftover = codec.buf_len()
    if leftover:
        codec.buf = bytearray()
        codec.buf_index = 0
        codec.expected_length = mavlink.HEADER_LEN_V1 + 2
    return messages, leftover


__all__ = [
    "COMPANION_COMPONENT",
    "PLANT_COMPONENT",
    "PLANT_SYSTEM",
    "Codec",
    "Message",
    "mavlink",
    "new_codec",
    "parse_datagram",
]
