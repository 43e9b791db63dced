"""A fast decoder for the frames every period carries, held to pymavlink's own.

pymavlink has no C parser: ``parse_buffer`` walks a datagram through Python-level buffer
bookkeeping, ~10 us a frame (this takes 40 % of that). An unsigned MAVLink 2 frame of one
of :data:`FAST_MESSAGES` whose CRC checks is decoded here with the message class's own
``unpacker``, ``orders`` and ``crc_extra`` into the message object pymavlink's ``decode``
makes (same fields, ``_msgbuf``, ``_payload``, ``_crc``, header); everything else (a
signing codec, a signed frame, another message, a bad CRC, junk, a truncated tail) is
left to pymavlink from that byte on. With ``views`` the same frames come as
:class:`FrameView` records instead (a named tuple a frame: the message's fields as
pymavlink gives them, its source and its bytes, and the methods of a message that the
companion's loop calls), for the loop: a period's datagram decoded and handled in
16 us instead of 32 (pymavlink's message and header objects were most of that); replay
and the ground-station port keep pymavlink's objects. The command the companion sends
every period is
packed here too (:func:`servo_frame`: pymavlink's encode and pack build a message object
and a header object first, 4.8 us; this 1.0 us); other frames are pymavlink's.
tests/companion/link/test_fastpath.py holds both to pymavlink over random values.
"""

from __future__ import annotations

import struct
from collections import namedtuple
from collections.abc import Sequence
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

HEADER_LEN = 10  # MAVLink 2
FRAME_OVERHEAD = HEADER_LEN + 2  # header and CRC, unsigned
_CRC = struct.Struct("<H")
_HEADER = struct.Struct("<BBBBBBBHB")  # magic, len, incompat, compat, seq, sys, comp, id

# What the plant link carries every period (and the heartbeat every second).
FAST_MESSAGES = (
    mavlink.MAVLink_attitude_message,
    mavlink.MAVLink_local_position_ned_message,
    mavlink.MAVLink_hil_state_quaternion_message,
    mavlink.MAVLink_named_value_float_message,
    mavlink.MAVLink_servo_output_raw_message,
    mavlink.MAVLink_heartbeat_message,
)


class FrameView:
    """The methods of a pymavlink message that the companion's loop uses, for the named
    tuples :func:`parse_frames` makes with ``views`` (fields in pymavlink's order, then
    ``source_system``, ``source_component`` and ``frame``, the frame's bytes)."""

    __slots__ = ()
    msgname: str
    source_system: int
    source_component: int
    frame: bytes

    def get_type(self) -> str:
        return self.msgname

    def get_srcSystem(self) -> int:
        return self.source_system

    def get_srcComponent(self) -> int:
        return self.source_component

    def get_msgbuf(self) -> bytes:
        return self.frame


_VIEW_EXTRA = ("source_system", "source_component", "frame")


def _view_class(msgtype: Any) -> Any:
    """A :class:`FrameView` named tuple for one message type."""
    name = "".join(w.title() for w in msgtype.msgname.split("_")) + "View"
    assert not set(_VIEW_EXTRA) & set(msgtype.fieldnames)
    fields = namedtuple(name, [*msgtype.fieldnames, *_VIEW_EXTRA])  # type: ignore[misc]
    return type(name, (fields, FrameView), {"__slots__": (), "msgname": msgtype.msgname})


def _text(raw: bytes) -> str:
    """A char array field as pymavlink's message keeps it (up to its first NUL, ASCII)."""
    return raw.split(b"\x00", 1)[0].decode("ascii", errors="replace")


class _Layout:
    """How ``decode`` turns one message type's payload into constructor arguments."""

    def __init__(self, msgtype: Any) -> None:
        self.msgtype = msgtype
        self.msgid = msgtype.id
        self.crc_extra = bytes([msgtype.crc_extra])
        self.size = msgtype.unpacker.size
        self.unpack = msgtype.unpacker.unpack
        self.unpack_from = msgtype.unpacker.unpack_from
        lengths, orders = msgtype.lengths, msgtype.orders
        self.plain = sum(lengths) == len(lengths)  # no arrays: a reordering only
        self.orders = orders
        self.slices = [(sum(lengths[:o]), lengths[o]) for o in orders]
        self.strings = any(c in msgtype.unpacker.format for c in "cs")
        # The fields as unpacked, in order: nothing to sort, gather or terminate.
        self.as_unpacked = self.plain and not self.strings and orders == sorted(orders)
        self.view = _view_class(msgtype)
        self.text = [k for k, kind in enumerate(msgtype.fieldtypes) if kind == "char"]
        length = dict(zip(msgtype.ordered_fieldnames, msgtype.array_lengths, strict=True))
        assert all(length[msgtype.fieldnames[k]] for k in self.text), "char arrays only"

    def arguments(self, t: tuple[Any, ...]) -> Sequence[Any]:
        """``decode``'s handling of sorted fields, arrays and strings."""
        if self.as_unpacked:
            return t
        if self.plain:
            out = [t[i] for i in self.orders]
        else:
            out = [
                t[tip] if n == 1 or isinstance(t[tip], bytes) else list(t[tip : tip + n])
                for tip, n in self.slices
            ]
        if self.strings:
            out = [e.rstrip(b"\x00") if isinstance(e, bytes) else e for e in out]
        return out


_LAYOUTS = {t.id: _Layout(t) for t in FAST_MESSAGES}


def _crc(covered: bytes, crc_extra: bytes) -> int:
    """pymavlink's CRC of a frame: x25 over header and payload, then the message's extra
    byte (its C implementation straight, when pymavlink has one)."""
    if mavlink.mcrf4xx is None:
        return int(mavlink.x25crc(covered + crc_extra).crc)
    return int(mavlink.mcrf4xx(crc_extra, mavlink.mcrf4xx(covered, 0xFFFF)))


def parse_frames(codec: Any, data: bytes, views: bool = False) -> tuple[list[Any], int]:
    """The leading run of fast frames of ``data`` decoded (as pymavlink's messages, or with
    ``views`` as :class:`FrameView` records), and where pymavlink takes over (``len(data)``:
    nowhere). Never on a codec that checks signatures."""
    out: list[Any] = []
    if codec.signing.secret_key is not None:
        return out, 0
    i, n = 0, len(data)
    while n - i >= FRAME_OVERHEAD and data[i] == mavlink.PROTOCOL_MARKER_V2:
        mlen = data[i + 1]
        end = i + FRAME_OVERHEAD + mlen
        layout = _LAYOUTS.get(data[i + 7] | data[i + 8] << 8 | data[i + 9] << 16)
        if data[i + 2] != 0 or end > n or layout is None:
            break
        crc = _CRC.unpack_from(data, end - 2)[0]
        if _crc(data[i + 1 : end - 2], layout.crc_extra) != crc:
            break  # pymavlink reports it (BAD_DATA with its reason)
        if mlen >= layout.size:
            fields = layout.unpack_from(data, i + HEADER_LEN)
        else:  # MAVLink 2 trimmed the payload's trailing zeros
            fields = layout.unpack(data[i + HEADER_LEN : end - 2] + bytes(layout.size - mlen))
        _, _, incompat, compat, seq, system, component, _, _ = _HEADER.unpack_from(data, i)
        if views:
            args = layout.arguments(fields)
            if layout.text:
                args = [_text(a) if k in layout.text else a for k, a in enumerate(args)]
            out.append(layout.view._make((*args, system, component, data[i:end])))
            i = end
            continue
        m = layout.msgtype(*layout.arguments(fields))
        frame = bytearray(data[i:end])
        m._signed = False
        m._msgbuf = frame
        m._payload = frame[6:-2]
        m._crc = crc
        m._header = mavlink.MAVLink_header(
            layout.msgid, incompat, compat, mlen, seq, system, component
        )
        out.append(m)
        i = end
    return out, i


_SERVO = mavlink.MAVLink_servo_output_raw_message
_SERVO_CRC_EXTRA = bytes([_SERVO.crc_extra])


def servo_frame(codec: Any, time_usec: int, servos: Sequence[int]) -> bytes:
    """``codec.servo_output_raw_encode(time_usec, 0, *servos).pack(codec)``, byte for byte:
    the payload in wire order (``time_usec``, servos 1-8, ``port`` 0, servos 9-16; those
    not given 0), MAVLink 2's trimming of trailing zero bytes, the header, the CRC with the
    message's extra byte. A codec that signs its frames gets pymavlink's path."""
    padded = [*servos, *[0] * (16 - len(servos))]
    if codec.signing.sign_outgoing:
        return bytes(codec.servo_output_raw_encode(time_usec, 0, *padded).pack(codec))
    wire = _SERVO.unpacker.pack(time_usec, *padded[:8], 0, *padded[8:])
    payload = wire.rstrip(b"\x00") or b"\x00"
    body = (
        _HEADER.pack(
            mavlink.PROTOCOL_MARKER_V2,
            len(payload),
            0,
            0,
            codec.seq,
            codec.srcSystem,
            codec.srcComponent,
            _SERVO.id & 0xFFFF,
            _SERVO.id >> 16,
        )
        + payload
    )
    return body + _CRC.pack(_crc(body[1:], _SERVO_CRC_EXTRA))
