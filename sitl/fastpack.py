"""A fast encoder for the frames the plant sends every period, held to pymavlink's own.

``codec.attitude_encode(...).pack(codec)`` builds a message object, then a header object,
then the frame: 3.3 us for ATTITUDE, 4.1 for HIL_STATE_QUATERNION, three frames a period.
:class:`FastFrame` packs the same bytes directly (the message's own payload ``struct``,
MAVLink 2's trimming of trailing zero bytes, the header, the CRC with the message's extra
byte): 0.7 and 1.9 us. A codec that
signs its frames gets pymavlink's path. tests/sitl/test_fastpack.py holds the bytes to
pymavlink's over random values.
"""

from __future__ import annotations

import struct
from typing import Any

from sitl.mav import Codec, frame_crc, mavlink

_HEADER = struct.Struct("<BBBBBBBHB")  # magic, len, incompat, compat, seq, sys, comp, id
_CRC = struct.Struct("<H")


class FastFrame:
    """Frames of one message type whose fields go on the wire in their declared order."""

    def __init__(self, msgtype: Any) -> None:
        if msgtype.ordered_fieldnames != msgtype.fieldnames:
            raise ValueError(f"{msgtype.msgname}: fields reordered on the wire")
        self.msgtype = msgtype
        self.payload = msgtype.unpacker.pack
        self.msgid = msgtype.id
        self.crc_extra = bytes([msgtype.crc_extra])
        self.array_lengths = msgtype.array_lengths if any(msgtype.array_lengths) else None

    def frame(self, codec: Codec, *fields: Any) -> bytes:
        """``msgtype(*fields).pack(codec)``, byte for byte (an array field as a sequence)."""
        if codec.signing.sign_outgoing:
            return bytes(self.msgtype(*fields).pack(codec))
        payload = self.payload(*self._flat(fields)).rstrip(b"\x00") or b"\x00"
        header = _HEADER.pack(
            mavlink.PROTOCOL_MARKER_V2,
            len(payload),
            0,
            0,
            codec.seq,
            codec.srcSystem,
            codec.srcComponent,
            self.msgid & 0xFFFF,
            self.msgid >> 16,
        )
        body = header + payload
        return body + _CRC.pack(frame_crc(body[1:], self.crc_extra))

    def _flat(self, fields: tuple[Any, ...]) -> tuple[Any, ...] | list[Any]:
        """The payload's values: each array field's elements in its place."""
        if self.array_lengths is None:
            return fields
        flat: list[Any] = []
        for f, n in zip(fields, self.array_lengths, strict=True):
            if n:
                flat.extend(f[:n])
            else:
                flat.append(f)
        return flat


ATTITUDE = FastFrame(mavlink.MAVLink_attitude_message)
LOCAL_POSITION_NED = FastFrame(mavlink.MAVLink_local_position_ned_message)
HIL_STATE_QUATERNION = FastFrame(mavlink.MAVLink_hil_state_quaternion_message)
