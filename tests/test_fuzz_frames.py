"""Fuzzing the frame decoders of both processes, in-process, against an oracle of SPEC 2.2 and 4.

Three targets, each fed whole datagrams exactly as its process's socket loop feeds them:

- the plant: ``sitl.endpoint.PlantEndpoint.on_datagram`` (lockstep);
- the companion's plant side: ``companion.session.Session.run(0.0)``, whose handshake is
  the receive path (``parse_datagram`` -> ``_handle`` -> ``StateAssembler.offer``), over an
  in-memory plant link that hands out the fuzzed datagrams and then one valid state pair;
- the companion's ground-station port: ``companion.link.ground_station.GroundStation.goals``.

Three kinds of input: random bytes; valid frames, concatenated and then mutated (flipped,
inserted, deleted, truncated bytes); valid frames with hostile field values (NaN, Inf,
edges, wrong ids) re-encoded with a correct CRC, some in MAVLink 1 or with the signed flag.

The oracle re-decodes each datagram with a fresh codec and applies the rules of the spec
as each target implements them, so every decoded frame (and every truncated tail) lands in
exactly one outcome of its target's ``OUTCOMES``: a counter, acted on, or benign (the
companion's "recorded only": kept in the raw log and otherwise unused; the ground
station's "not a command"). There is no "dropped uncounted" outcome: such a frame is a
counter mismatch. A frame the plant stepped on is also checked by a validator that shares
no code with pymavlink (its own CRC). ``bench/fuzz_frames.py`` runs the same harness for
longer.

The rules, as the code has them:

- plant: BAD_DATA by its reason (CRC, signature, else garbage), UNKNOWN_* ``unknown_id``;
  HEARTBEAT answered; SERVO_OUTPUT_RAW from (1, 191) stepped (``duplicate_cmd`` for a
  resend), else ``foreign``; the parameter and command messages ``foreign`` unless
  addressed to (0|1, 0|1), then answered, applied, ``bad_value``, or (a COMMAND_LONG
  other than a valid MAV_CMD_INJECT_FAILURE) answered COMMAND_ACK UNSUPPORTED; any other
  kind ``foreign`` from another system and ``ignored`` from system 1. ``total()`` leaves
  out ``duplicate_cmd`` and ``ignored`` and adds ``pwm_clamped`` (channels).
- companion, plant side: every frame recorded raw; BAD_DATA with "signature"
  ``bad_signature``, other BAD_DATA/UNKNOWN ``bad_frames``; not from (1, 1) ``foreign``;
  NAMED_VALUE_FLOAT ``W_TRUE<digits>`` with a finite value is the truth (metrics and a
  ``truth_fault`` record), any other one recorded only; ATTITUDE/LOCAL_POSITION_NED a
  state half, or ``rejected`` (non-finite); HEARTBEAT/STATUSTEXT forwarded to the ground
  station (and the accepted state halves at ``time_boot_ms % 20 == 0``); anything else
  recorded only.
- ground station: BAD_DATA with "signature" ``bad_signature``, other BAD_DATA/UNKNOWN
  ``bad_frames``; SET_POSITION_TARGET_LOCAL_NED a goal (tuple or refusal) if addressed to
  (0|1, 0|1|191), else ``not_for_us``; any other kind not a command.
"""

from __future__ import annotations

import contextlib
import functools
import math
import random
import struct
from collections import Counter
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from companion.core import CompanionCore
from companion.link import codec as companion_codec
from companion.link.ground_station import GroundStation, Pending, Refusal
from companion.link.telemetry import StateAssembler
from companion.requests import GoTo
from companion.scenario import CompanionScenario
from companion.session import Session
from sitl import mav
from sitl.endpoint import InputCounters, PlantEndpoint, TimeMode
from sitl.param_table import SPECS
from sitl.plant import Plant
from sitl.scenario import PlantScenario

ADDR = ("127.0.0.1", 50000)
CASE_KINDS = ("random", "mutated", "hostile")
MAX_RANDOM_BYTES = 300
PLANT_SYS, PLANT_COMP, COMPANION_COMP, GCS_SYS, GCS_COMP = 1, 1, 191, 255, 190

# ---- an independent frame validator (no pymavlink) ------------------------------------

SERVO_OUTPUT_RAW_ID = 36
SERVO_OUTPUT_RAW_CRC_EXTRA = 222  # MAVLink common.xml, the message's CRC_EXTRA
SIGNATURE_LEN = 13


def x25_crc(data: bytes) -> int:
    """CRC-16/MCRF4XX as the MAVLink spec defines it (the frame checksum)."""
    crc = 0xFFFF
    for b in data:
        tmp = (b ^ crc) & 0xFF
        tmp = (tmp ^ (tmp << 4)) & 0xFF
        crc = ((crc >> 8) ^ (tmp << 8) ^ (tmp << 3) ^ (tmp >> 4)) & 0xFFFF
    return crc


def is_valid_companion_servo_frame(buf: bytes) -> bool:
    """True if ``buf`` is exactly one SERVO_OUTPUT_RAW frame from (1, 191) with a good CRC."""
    if len(buf) < 8:
        return False
    if buf[0] == 0xFD:
        header, n, flags = 10, buf[1], buf[2]
        src, msg_id = (buf[5], buf[6]), buf[7] | buf[8] << 8 | buf[9] << 16
        if flags & ~1:
            return False
        sig = SIGNATURE_LEN if flags & 1 else 0
    elif buf[0] == 0xFE:
        header, n, sig = 6, buf[1], 0
        src, msg_id = (buf[3], buf[4]), buf[5]
    else:
        return False
    if len(buf) != header + n + 2 + sig or src != (PLANT_SYS, COMPANION_COMP):
        return False
    crc = buf[header + n] | buf[header + n + 1] << 8
    body = bytes(buf[1 : header + n]) + bytes([SERVO_OUTPUT_RAW_CRC_EXTRA])
    return msg_id == SERVO_OUTPUT_RAW_ID and crc == x25_crc(body)


# ---- frames: valid ones, hostile ones, mutations ------------------------------------------

PARAM_NAMES = tuple(s.name for s in SPECS)
FLT_MAX = 3.4028234663852886e38
HOSTILE_FLOATS = (
    *(math.nan, math.inf, -math.inf, FLT_MAX, -FLT_MAX, 1.4e-45, -0.0, 0.0),
    *(1e30, -1e30, 65535.0, -1.0, 0.5, -0.5, 1.5, 4.5, 5.0, 15.5, 16.0, 100.5, 101.0),
)
HOSTILE_IDS = (0, 1, 2, 42, 190, 191, 254, 255)
HOSTILE_PWM_US = (0, 1, 999, 1000, 1500, 2000, 2001, 32767, 65534, 65535)
SPT_POSITION_ONLY = 0b0000_1101_1111_1000  # velocity, acceleration, yaw ignored


def _f32(rng: random.Random) -> float:
    """A hostile float32: a named edge, any bit pattern (NaN payloads too), or a plain one."""
    r = rng.random()
    if r < 0.55:
        return rng.choice(HOSTILE_FLOATS)
    if r < 0.8:
        return float(struct.unpack("<f", rng.getrandbits(32).to_bytes(4, "little"))[0])
    return rng.uniform(-10.0, 10.0)


def _uint(rng: random.Random, bits: int) -> int:
    top = (1 << bits) - 1
    return rng.choice((0, 1, top - 1, top, rng.randint(0, top)))


def _int16(rng: random.Random) -> int:
    return rng.choice((-32768, -2, -1, 0, 1, 6, 7, 8, 32767, rng.randint(-32768, 32767)))


def _name(rng: random.Random, names: tuple[str, ...], size: int) -> bytes:
    r = rng.random()
    if r < 0.5:
        return rng.choice(names).encode()
    if r < 0.7:
        return rng.choice(names).encode()[: rng.randint(0, size)]
    return rng.randbytes(rng.randint(0, size))


def _target(rng: random.Random, right: int) -> int:
    return rng.choice((right, 0)) if rng.random() < 0.6 else rng.choice(HOSTILE_IDS)


def _t_ms(rng: random.Random) -> int:
    return 5 * rng.randint(0, 8)  # a few shared stamps, so ATTITUDE and position pair up


def _valid_values(rng: random.Random, kind: str) -> tuple[Any, ...]:
    u = rng.uniform
    if kind == "servo_output_raw":
        pwm = [rng.randint(1000, 2000) for _ in range(4)]
        return (rng.getrandbits(32), 0, *pwm, *[0] * 12)
    if kind == "param_set":
        return (1, 1, rng.choice(PARAM_NAMES).encode(), u(-0.5, 16.0), 9)
    if kind == "param_request_read":
        return (1, 1, rng.choice(PARAM_NAMES).encode(), rng.randint(-1, 8))
    if kind == "param_request_list":
        return (1, 1)
    if kind == "command_long":
        cmd = rng.choice((420, 420, 420, 400, 511))
        return (1, 1, cmd, 0, 101.0, float(rng.randint(0, 1)), float(rng.randint(0, 5)), 0, 0, 0, 0)
    if kind == "heartbeat":
        return (rng.choice((2, 6, 18)), rng.choice((0, 3, 8)), 0, 0, 4, 3)
    if kind == "set_position_target_local_ned":
        xyz = (u(-5, 5), u(-5, 5), u(-3, 0))
        return (_t_ms(rng), 1, rng.choice((0, 191)), 1, SPT_POSITION_ONLY, *xyz, *[0.0] * 8)
    if kind == "attitude":
        return (_t_ms(rng), *(u(-1, 1) for _ in range(6)))
    if kind == "local_position_ned":
        return (_t_ms(rng), *(u(-5, 5) for _ in range(6)))
    if kind == "named_value_float":
        return (_t_ms(rng), f"W_TRUE{rng.randint(1, 4)}".encode(), u(0, 1))
    if kind == "statustext":
        return (rng.randint(0, 7), b"motor 2 fault", 0, 0)
    if kind == "param_value":
        return (rng.choice(PARAM_NAMES).encode(), u(0, 16), 9, len(PARAM_NAMES), rng.randint(0, 8))
    if kind == "command_ack":
        return (rng.choice((400, 420, 511)), rng.choice((0, 2, 3)))
    if kind == "hil_state_quaternion":
        q = (1.0, 0.0, 0.0, 0.0)
        return (_t_ms(rng) * 1000, q, 0.0, 0.0, 0.0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, -981)
    if kind == "command_int":  # QGroundControl's "go to location", and others
        lat, lon = 454953000 + rng.randint(-50, 50), -735779000 + rng.randint(-50, 50)
        cmd = rng.choice((192, 192, 21, 300, 512, 511))
        return (1, 1, 0, cmd, 0, 0, -1.0, 1.0, 0.0, math.nan, lat, lon, u(40.2, 41.0))
    if kind == "set_position_target_global_int":
        lat, lon = 454953000 + rng.randint(-50, 50), -735779000 + rng.randint(-50, 50)
        return (0, 1, 1, 6, SPT_POSITION_ONLY, lat, lon, u(0.2, 1.0), *[0.0] * 8)
    if kind == "mission_count":
        return (1, 1, rng.randint(0, 3), 0)
    if kind == "mission_item_int":
        lat, lon = 454953000 + rng.randint(-50, 50), -735779000 + rng.randint(-50, 50)
        return (1, 1, rng.randint(0, 2), 6, 16, 0, 1, 0.0, 0.1, 0.0, 0.0, lat, lon, u(0.2, 1.0), 0)
    if kind in ("mission_request_int", "mission_request"):
        return (1, 1, rng.randint(0, 3), 0)
    if kind in ("mission_request_list", "mission_clear_all"):
        return (1, 1, 0)
    if kind == "request_data_stream":
        return (1, 1, rng.choice((0, 1, 2, 6, 10, 11, 12)), rng.randint(0, 50), rng.randint(0, 1))
    raise ValueError(kind)


def _hostile_values(rng: random.Random, kind: str) -> tuple[Any, ...]:
    f = _f32
    if kind == "servo_output_raw":
        pwm = [rng.choice(HOSTILE_PWM_US) for _ in range(4)]
        rest = [_uint(rng, 16) for _ in range(12)]
        return (_uint(rng, 32), _uint(rng, 8), *pwm, *rest)
    if kind == "param_set":
        name = _name(rng, PARAM_NAMES, 16)
        return (_target(rng, 1), _target(rng, 1), name, f(rng), _uint(rng, 8))
    if kind == "param_request_read":
        return (_target(rng, 1), _target(rng, 1), _name(rng, PARAM_NAMES, 16), _int16(rng))
    if kind == "param_request_list":
        return (_target(rng, 1), _target(rng, 1))
    if kind == "command_long":
        cmd = rng.choice((420, 420, 420, 0, 400, 65535, _uint(rng, 16)))
        params = [f(rng) for _ in range(7)]
        if rng.random() < 0.5:  # near-valid: the unit right, so type and instance get checked
            params[0] = rng.choice((101.0, 101.4, 100.5, 101.5))
        return (_target(rng, 1), _target(rng, 1), cmd, _uint(rng, 8), *params)
    if kind == "heartbeat":
        return (_uint(rng, 8), _uint(rng, 8), _uint(rng, 8), _uint(rng, 32), _uint(rng, 8), 3)
    if kind == "set_position_target_local_ned":
        frame = rng.choice((1, 1, 0, 7, 8, 9, 255))
        mask = rng.choice((SPT_POSITION_ONLY, 0, 1, 4, 0xFFFF, _uint(rng, 16)))
        head = (_uint(rng, 32), _target(rng, 1), _target(rng, 191), frame, mask)
        return (*head, *(f(rng) for _ in range(11)))
    if kind in ("attitude", "local_position_ned"):
        t = _t_ms(rng) if rng.random() < 0.5 else _uint(rng, 32)
        return (t, *(f(rng) for _ in range(6)))
    if kind == "named_value_float":
        name = _name(rng, ("W_TRUE1", "W_TRUE4", "W_TRUE99", "W_TRUEX", "W_HAT1"), 10)
        return (_uint(rng, 32), name, f(rng))
    if kind == "statustext":
        return (_uint(rng, 8), rng.randbytes(rng.randint(0, 50)), _uint(rng, 16), _uint(rng, 8))
    if kind == "param_value":
        name = _name(rng, PARAM_NAMES, 16)
        return (name, f(rng), _uint(rng, 8), _uint(rng, 16), _uint(rng, 16))
    if kind == "command_ack":
        head = (_uint(rng, 16), _uint(rng, 8), _uint(rng, 8))
        return (*head, rng.randint(-(2**31), 2**31 - 1), _target(rng, 1), _target(rng, 191))
    if kind == "hil_state_quaternion":
        q = [f(rng) for _ in range(4)]
        ints = [rng.randint(-(2**31), 2**31 - 1) for _ in range(3)]
        shorts = [_int16(rng) for _ in range(3)]
        airspeeds = [_uint(rng, 16) for _ in range(2)]
        acc = [_int16(rng) for _ in range(3)]
        rates = [f(rng) for _ in range(3)]
        return (_uint(rng, 64), q, *rates, *ints, *shorts, *airspeeds, *acc)
    i32 = lambda: rng.randint(-(2**31), 2**31 - 1)  # noqa: E731
    if kind == "command_int":
        cmd = rng.choice((192, 192, 21, 185, 300, 511, 512, 410, _uint(rng, 16)))
        head = (_target(rng, 1), _target(rng, 1), _uint(rng, 8), cmd, _uint(rng, 8), _uint(rng, 8))
        return (*head, *(f(rng) for _ in range(4)), i32(), i32(), f(rng))
    if kind == "set_position_target_global_int":
        frame = rng.choice((0, 3, 5, 6, 11, 1, _uint(rng, 8)))
        mask = rng.choice((SPT_POSITION_ONLY, 0, 7, _uint(rng, 16)))
        return (_uint(rng, 32), _target(rng, 1), _target(rng, 1), frame, mask, i32(), i32(),
                *(f(rng) for _ in range(9)))  # fmt: skip
    if kind == "mission_count":
        return (_target(rng, 1), _target(rng, 1), _uint(rng, 16), _uint(rng, 8))
    if kind == "mission_item_int":
        head = (_target(rng, 1), _target(rng, 1), _uint(rng, 16), _uint(rng, 8), _uint(rng, 16))
        return (*head, _uint(rng, 8), _uint(rng, 8), *(f(rng) for _ in range(4)), i32(), i32(),
                f(rng), _uint(rng, 8))  # fmt: skip
    if kind in ("mission_request_int", "mission_request"):
        return (_target(rng, 1), _target(rng, 1), _uint(rng, 16), _uint(rng, 8))
    if kind in ("mission_request_list", "mission_clear_all"):
        return (_target(rng, 1), _target(rng, 1), _uint(rng, 8))
    if kind == "request_data_stream":
        return (_target(rng, 1), _target(rng, 1), _uint(rng, 8), _uint(rng, 16), _uint(rng, 8))
    raise ValueError(kind)


NATURAL_SOURCE = {
    "servo_output_raw": ((PLANT_SYS, COMPANION_COMP),),
    "param_set": ((GCS_SYS, GCS_COMP), (PLANT_SYS, COMPANION_COMP)),
    "param_request_read": ((GCS_SYS, GCS_COMP),),
    "param_request_list": ((GCS_SYS, GCS_COMP),),
    "command_long": ((GCS_SYS, GCS_COMP), (PLANT_SYS, COMPANION_COMP)),
    "heartbeat": ((PLANT_SYS, COMPANION_COMP), (PLANT_SYS, PLANT_COMP), (GCS_SYS, GCS_COMP)),
    "set_position_target_local_ned": ((GCS_SYS, GCS_COMP),),
    "attitude": ((PLANT_SYS, PLANT_COMP),),
    "local_position_ned": ((PLANT_SYS, PLANT_COMP),),
    "named_value_float": ((PLANT_SYS, PLANT_COMP),),
    "statustext": ((PLANT_SYS, PLANT_COMP),),
    # The plant's other frames: the companion records them and does nothing else.
    "param_value": ((PLANT_SYS, PLANT_COMP),),
    "command_ack": ((PLANT_SYS, PLANT_COMP),),
    "hil_state_quaternion": ((PLANT_SYS, PLANT_COMP),),
    # What ground stations send the companion's port (the plant takes none of it).
    "command_int": ((GCS_SYS, GCS_COMP),),
    "set_position_target_global_int": ((GCS_SYS, GCS_COMP),),
    "mission_count": ((GCS_SYS, GCS_COMP),),
    "mission_item_int": ((GCS_SYS, GCS_COMP),),
    "mission_request_int": ((GCS_SYS, GCS_COMP),),
    "mission_request": ((GCS_SYS, GCS_COMP),),
    "mission_request_list": ((GCS_SYS, GCS_COMP),),
    "mission_clear_all": ((GCS_SYS, GCS_COMP),),
    "request_data_stream": ((GCS_SYS, GCS_COMP),),
}
FRAME_KINDS = tuple(NATURAL_SOURCE)


def encode(
    kind: str, src: tuple[int, int], values: tuple[Any, ...], seq: int, framing: str = "v2"
) -> bytes:
    """One frame with a correct CRC; ``framing`` is ``v2``, ``v1`` or ``signed`` (v2 with
    the signed flag and a signature block that no key made)."""
    codec = mav.new_codec(*src)
    codec.seq = seq
    msg = getattr(codec, f"{kind}_encode")(*values)
    frame = msg.pack(codec, force_mavlink1=framing == "v1")
    if framing != "signed":
        return bytes(frame)
    n = frame[1]
    body = bytes([frame[1], frame[2] | 1]) + frame[3 : 10 + n]
    crc = x25_crc(body + bytes([msg.crc_extra]))
    return b"\xfd" + body + crc.to_bytes(2, "little") + bytes(range(SIGNATURE_LEN))


def valid_frame(rng: random.Random) -> bytes:
    kind = rng.choice(FRAME_KINDS)
    src = rng.choice(NATURAL_SOURCE[kind])
    return encode(kind, src, _valid_values(rng, kind), rng.randrange(256))


def hostile_frame(rng: random.Random) -> bytes:
    kind = rng.choice(FRAME_KINDS)
    if rng.random() < 0.7:
        src = rng.choice(NATURAL_SOURCE[kind])
    else:
        src = (rng.choice(HOSTILE_IDS), rng.choice(HOSTILE_IDS))
    framing = rng.choices(("v2", "v1", "signed"), (8, 1, 1))[0]
    return encode(kind, src, _hostile_values(rng, kind), rng.randrange(256), framing)


def mutate(rng: random.Random, data: bytes) -> bytes:
    """Flip, insert, delete or splice bytes, or cut the datagram short."""
    buf = bytearray(data)
    for _ in range(rng.randint(1, 4)):
        op = rng.choice(("flip", "insert", "delete", "splice", "truncate"))
        i = rng.randint(0, len(buf))
        if op == "flip" and i < len(buf):
            buf[i] ^= rng.randint(1, 255)
        elif op == "insert":
            buf[i:i] = bytes([rng.choice((0xFD, 0xFE, 0x00, rng.randint(0, 255)))])
        elif op == "delete":
            del buf[i : i + rng.randint(1, 3)]
        elif op == "splice":
            buf[i:i] = rng.randbytes(rng.randint(1, 12))
        elif op == "truncate":
            del buf[i:]
    return bytes(buf)


def make_datagram(rng: random.Random, kind: str) -> bytes:
    if kind == "random":
        return rng.randbytes(rng.randint(0, MAX_RANDOM_BYTES))
    if kind == "mutated":
        return mutate(rng, b"".join(valid_frame(rng) for _ in range(rng.randint(1, 3))))
    if kind == "hostile":
        return b"".join(hostile_frame(rng) for _ in range(rng.randint(1, 3)))
    raise ValueError(kind)


def make_case(rng: random.Random, kind: str) -> list[bytes]:
    """A few datagrams for one fresh target (so state across datagrams is exercised)."""
    return [make_datagram(rng, kind) for _ in range(rng.randint(1, 4))]


def decode(data: bytes) -> tuple[list[Any], bool]:
    """The oracle's view of a datagram: a fresh codec's messages, and a truncated tail."""
    messages, leftover = mav.parse_datagram(mav.new_codec(GCS_SYS, 0), data)
    return messages, leftover > 0


def _bad(kind: str) -> bool:
    return kind == "BAD_DATA" or kind.startswith("UNKNOWN_")


def _src(m: Any) -> tuple[int, int]:
    return m.get_srcSystem(), m.get_srcComponent()


# ---- target 1: the plant ------------------------------------------------------------------

# Every per-frame counter the endpoint has (a new one must then be predicted, or stay 0).
PLANT_COUNTERS = tuple(f.name for f in fields(InputCounters) if f.name != "pwm_clamped")
# Counters that ``InputCounters.total()`` (the "bad input" report) leaves out: not bad input.
PLANT_NOT_IN_TOTAL = ("duplicate_cmd", "ignored")
# Acted on: stepped the physics, answered (heartbeat, parameter read or list), a parameter
# set or failure injected, or a COMMAND_LONG answered COMMAND_ACK UNSUPPORTED.
PLANT_ACTED = ("stepped", "answered", "applied", "unsupported_ack")


def plant_outcome(m: Any, last_time_usec: int | None) -> str:
    """Where one decoded frame must end up (SPEC 2.2, 2.4, 4; lockstep)."""
    kind = m.get_type()
    if kind == "BAD_DATA":
        if "CRC" in m.reason:
            return "bad_crc"
        return "bad_signature" if "signature" in m.reason else "garbage"
    if kind.startswith("UNKNOWN_"):
        return "unknown_id"
    if kind == "HEARTBEAT":
        return "answered"
    if kind == "SERVO_OUTPUT_RAW":
        if _src(m) != (PLANT_SYS, COMPANION_COMP):
            return "foreign"
        return "duplicate_cmd" if m.time_usec == last_time_usec else "stepped"
    if kind in ("PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET", "COMMAND_LONG"):
        if m.target_system not in (0, PLANT_SYS) or m.target_component not in (0, PLANT_COMP):
            return "foreign"
        if kind == "PARAM_REQUEST_LIST":
            return "answered"
        if kind == "PARAM_REQUEST_READ":
            if m.param_index >= 0:
                known = m.param_index < len(PARAM_NAMES)
            else:
                known = m.param_id in PARAM_NAMES
            return "answered" if known else "bad_value"
        if kind == "PARAM_SET":
            spec = {s.name: s for s in SPECS}.get(m.param_id)
            ok = spec is not None and spec.minimum <= m.param_value <= spec.maximum
            return "applied" if ok else "bad_value"  # NaN fails the range test too
        if m.command != 420:
            return "unsupported_ack"
        p = (m.param1, m.param2, m.param3)
        if not all(math.isfinite(v) for v in p):
            return "bad_value"
        if round(p[0]) != 101 or round(p[1]) not in (0, 1):  # motor; OK or OFF
            return "unsupported_ack"
        return "applied" if 0 <= round(p[2]) <= 4 else "bad_value"
    return "foreign" if m.get_srcSystem() != PLANT_SYS else "ignored"


def clamped_channels(m: Any) -> int:
    return sum(
        not 1000 <= us <= 2000 for us in (m.servo1_raw, m.servo2_raw, m.servo3_raw, m.servo4_raw)
    )


def expected_command(m: Any, pwm_max_norm: float) -> tuple[float, ...]:
    """SPEC 2.2: u = u_max (us - 1000) / 1000 on channels 1-4, clamped to [1000, 2000]."""
    us = (m.servo1_raw, m.servo2_raw, m.servo3_raw, m.servo4_raw)
    return tuple(pwm_max_norm * (min(max(v, 1000), 2000) - 1000) / 1000 for v in us)


def new_plant() -> PlantEndpoint:
    sc = PlantScenario()
    return PlantEndpoint(Plant(sc, np.random.default_rng(1)), TimeMode.LOCKSTEP, sc.options)


def _plant_counts(ep: PlantEndpoint) -> dict[str, int]:
    return {name: getattr(ep.counters, name) for name in (*PLANT_COUNTERS, "pwm_clamped")}


@dataclass
class PlantHarness:
    """One fresh endpoint; :meth:`feed` checks each datagram against the oracle."""

    ep: PlantEndpoint = field(default_factory=new_plant)
    last_time_usec: int | None = None
    tally: Counter[str] = field(default_factory=Counter)

    def feed(self, data: bytes, now_s: float = 0.0) -> None:
        messages, truncated = decode(data)
        outcomes = Counter({"garbage": int(truncated)})
        clamped, stepped = 0, []
        for m in messages:
            outcome = plant_outcome(m, self.last_time_usec)
            outcomes[outcome] += 1
            if m.get_type() == "SERVO_OUTPUT_RAW" and outcome in ("stepped", "duplicate_cmd"):
                clamped += clamped_channels(m)
            if outcome == "stepped":
                stepped.append(m)
                self.last_time_usec = m.time_usec
            if outcome == "ignored":
                self.tally[f"ignored: {m.get_type()}"] += 1
        before, steps0, total0 = _plant_counts(self.ep), self.ep.steps, self.ep.counters.total()

        self.ep.on_datagram(data, ADDR, now_s)

        after = _plant_counts(self.ep)
        delta = {k: after[k] - before[k] for k in after}
        got = {k: delta[k] for k in PLANT_COUNTERS}
        assert got == {k: outcomes[k] for k in PLANT_COUNTERS}, (got, outcomes)
        assert delta["pwm_clamped"] == clamped, (delta, clamped)
        assert self.ep.steps - steps0 == len(stepped), (self.ep.steps - steps0, outcomes)
        for m in stepped:  # the plant stepped on exactly these: each one a real, whole frame
            buf = bytes(m.get_msgbuf())
            assert buf in data and is_valid_companion_servo_frame(buf), buf.hex()
        cmd = self.ep.command
        u_max = self.ep.plant.params.pwm_max_norm
        assert all(math.isfinite(u) and 0.0 <= u <= u_max for u in cmd), cmd
        if stepped:
            want = expected_command(stepped[-1], u_max)
            assert all(math.isclose(a, b, abs_tol=1e-15) for a, b in zip(cmd, want, strict=True)), (
                cmd,
                want,
            )
        # Every frame, and every truncated tail, is in exactly one place: a counter or acted on.
        assert set(outcomes) <= {*PLANT_COUNTERS, *PLANT_ACTED}, outcomes
        counted = sum(delta[k] for k in PLANT_COUNTERS)
        acted = sum(outcomes[k] for k in PLANT_ACTED)
        assert len(messages) + truncated == counted + acted, outcomes
        # ... and ``total()`` is those counters, less the resends and the ignored kinds,
        # plus the clamped channels:
        total = self.ep.counters.total() - total0
        not_in_total = sum(delta[k] for k in PLANT_NOT_IN_TOTAL)
        assert total == counted - not_in_total + delta["pwm_clamped"], (total, delta)
        self.tally.update(outcomes)
        self.tally["frames"] += len(messages)
        self.tally["truncated tails"] += truncated
        self.tally["pwm_clamped channels"] += clamped


# ---- target 2: the companion's plant side ----------------------------------------------


class MemoryLink:
    """A :class:`companion.link.udp.Link` in memory: ``recv`` hands out what was queued."""

    def __init__(self) -> None:
        self.inbox: list[bytes] = []
        self.sent: list[bytes] = []

    def send(self, data: bytes) -> None:
        self.sent.append(bytes(data))

    def recv(self, timeout_s: float) -> list[bytes]:
        out, self.inbox = self.inbox, []
        return out

    def recv_from(self, timeout_s: float) -> list[tuple[bytes, tuple[str, int]]]:
        return [(data, ADDR) for data in self.recv(timeout_s)]

    def admit(self, addr: tuple[str, int]) -> None:
        pass

    has_peer = True

    def close(self) -> None:
        pass


class MemoryRecorder:
    """What the session hands a :class:`companion.log.writer.Recorder`, kept in memory."""

    def __init__(self) -> None:
        self.raw_frames: list[bytes] = []
        self.json_records: list[dict[str, Any]] = []
        self.dropped = 0

    def raw(self, key: str, frame: bytes, log_ns: int, publish_ns: int) -> None:
        if key == "plant_rx":
            self.raw_frames.append(bytes(frame))

    def json(self, key: str, obj: dict[str, Any], log_ns: int, publish_ns: int) -> None:
        self.json_records.append({"key": key, **obj})

    def step(self, log_ns: int, publish_ns: int, values: list[float]) -> None:
        pass

    def mark(self) -> int:
        return 0

    def insert_at(self, mark: int) -> contextlib.AbstractContextManager[None]:
        return contextlib.nullcontext()

    def end_step(self, force: bool = False) -> None:
        pass


@dataclass
class WatchedAssembler(StateAssembler):
    """The session's own assembler, also keeping every state it hands to the core."""

    states: list[tuple[int, np.ndarray]] = field(default_factory=list)

    def offer(self, msg: Any) -> tuple[int, np.ndarray] | None:
        got = super().offer(msg)
        if got is not None:
            self.states.append(got)
        return got


SENTINEL_MS = 4_000_000_001  # not a multiple of the ground station's 20 ms: never forwarded


def _state_fields(m: Any) -> tuple[float, ...]:
    if m.get_type() == "ATTITUDE":
        return (m.roll, m.pitch, m.yaw, m.rollspeed, m.pitchspeed, m.yawspeed)
    return (m.x, m.y, m.z, m.vx, m.vy, m.vz)


# Counted (``counters.*``, and the assembler's ``rejected``), acted on, or benign: recorded
# only (in the raw log, which every frame is, and otherwise unused).
COMPANION_COUNTED = ("bad_signature", "bad_frames", "foreign", "rejected")
COMPANION_ACTED = ("state half", "truth", "forwarded")
COMPANION_BENIGN = ("recorded only",)


def _truth_motor(m: Any) -> int | None:
    """The motor of a ``W_TRUE<digits>`` with a finite value (a ``truth_fault`` record)."""
    ok = m.name.startswith("W_TRUE") and m.name[6:].isdigit() and math.isfinite(m.value)
    return int(m.name[6:]) if ok else None


def companion_outcome(m: Any) -> str:
    """Where one decoded frame from the plant link must end up (SPEC 2.2, 4)."""
    kind = m.get_type()
    if kind == "BAD_DATA" and "signature" in m.reason:
        return "bad_signature"
    if _bad(kind):
        return "bad_frames"
    if _src(m) != (PLANT_SYS, PLANT_COMP):
        return "foreign"
    if kind == "NAMED_VALUE_FLOAT":
        return "truth" if _truth_motor(m) is not None else "recorded only"
    if kind in ("ATTITUDE", "LOCAL_POSITION_NED"):
        return "state half" if all(map(math.isfinite, _state_fields(m))) else "rejected"
    if kind == "STATUSTEXT":
        return "forwarded"
    return "recorded only"


def forwarded_to_gcs(m: Any, outcome: str) -> bool:
    """The plant's own frames the ground station gets as the vehicle's: its messages (the
    state goes out at the port's stream rates, from the state assembled, not as received)."""
    return outcome == "forwarded"


def as_forwarded(m: Any) -> tuple[int, bytes]:
    """What of a STATUSTEXT the port passes on: severity and text (ASCII)."""
    return (m.severity, m.text.encode("ascii", "replace")[:50])


@functools.cache
def shared_core() -> CompanionCore:
    """One core for every session: ``run(0.0)`` only handshakes, it never steps the core."""
    return CompanionCore(CompanionScenario())


class CompanionHarness:
    """A fresh session over memory links; :meth:`feed` runs its receive path on datagrams."""

    def __init__(self) -> None:
        self.plant, self.gcs_link = MemoryLink(), MemoryLink()
        self.recorder = MemoryRecorder()
        gcs = GroundStation(self.gcs_link)
        self.session = Session(shared_core(), self.plant, gcs, recorder=self.recorder)
        self.session.assembler = WatchedAssembler()
        self.codec = companion_codec.new_codec(PLANT_SYS, PLANT_COMP)
        self.valid_halves: dict[str, set[int]] = {"ATTITUDE": set(), "LOCAL_POSITION_NED": set()}
        self.tally: Counter[str] = Counter()

    def feed(self, datagrams: list[bytes]) -> None:
        s, assembler = self.session, self.session.assembler
        assert isinstance(assembler, WatchedAssembler)
        outcomes: Counter[str] = Counter()
        forwarded: list[tuple[int, bytes]] = []
        recorded: list[bytes] = []
        truth: list[tuple[int | None, float, float]] = []
        n_messages, n_truncated = 0, 0
        for data in datagrams:
            messages, truncated = decode(data)
            n_messages, n_truncated = n_messages + len(messages), n_truncated + truncated
            outcomes["bad_frames"] += truncated
            for m in messages:
                outcome = companion_outcome(m)
                outcomes[outcome] += 1
                recorded.append(bytes(m.get_msgbuf()))
                if forwarded_to_gcs(m, outcome):
                    forwarded.append(as_forwarded(m))
                if outcome == "state half":
                    self.valid_halves[m.get_type()].add(m.time_boot_ms)
                if outcome == "truth":
                    truth.append((_truth_motor(m), m.value, m.time_boot_ms / 1000.0))
                if outcome in ("foreign", "recorded only"):
                    what = m.get_type()
                    if what == "NAMED_VALUE_FLOAT" and m.name.startswith("W_TRUE"):
                        digits = m.name[6:].isdigit()
                        what += " W_TRUE" + ("n, non-finite" if digits else "<non-digits>")
                    self.tally[f"{outcome}: {what}"] += 1
        sentinel = [
            self.codec.attitude_encode(SENTINEL_MS, *[0.0] * 6).pack(self.codec),
            self.codec.local_position_ned_encode(SENTINEL_MS, 0, 0, -0.5, 0, 0, 0).pack(self.codec),
        ]
        for half in self.valid_halves.values():
            half.add(SENTINEL_MS)
        rx0, rej0 = s.frames["plant_rx"], assembler.rejected
        c0 = {k: getattr(s.counters, k) for k in ("bad_signature", "bad_frames", "foreign")}
        gcs0, rec0 = len(self.gcs_link.sent), len(self.recorder.raw_frames)
        json0, states0 = len(self.recorder.json_records), len(assembler.states)
        self.plant.inbox = [*datagrams, *sentinel]

        summary = s.run(0.0)  # the handshake: receive until a state (the sentinel's at the latest)

        assert s.frames["plant_rx"] - rx0 == n_messages + len(sentinel), "plant_rx"
        for k, v0 in c0.items():
            assert getattr(s.counters, k) - v0 == outcomes[k], (k, outcomes)
        assert assembler.rejected - rej0 == outcomes["rejected"], ("rejected", outcomes)
        assert summary["bad_frames"] == s.counters.bad_frames + assembler.rejected, summary
        assert summary["foreign_frames"] == s.counters.foreign, summary
        sent = [m for data in self.gcs_link.sent[gcs0:] for m in decode(data)[0]]
        assert [as_forwarded(m) for m in sent] == forwarded, "forwarded to the ground station"
        assert self.recorder.raw_frames[rec0:] == [*recorded, *sentinel], "recorded raw"
        records = [
            (r["motor"], r["w"], r["t_s"])
            for r in self.recorder.json_records[json0:]
            if r["key"] == "truth_fault"
        ]
        assert len(self.recorder.json_records) - json0 == len(records), "only truth_fault"
        assert records == truth, ("truth_fault records", records, truth)
        for t_ms, x in assembler.states[states0:]:
            assert x.shape == (12,) and np.all(np.isfinite(x)), (t_ms, x)
            assert all(t_ms in half for half in self.valid_halves.values()), t_ms
        # Every frame, and every truncated tail, is in exactly one place:
        allowed = {*COMPANION_COUNTED, *COMPANION_ACTED, *COMPANION_BENIGN}
        assert set(outcomes) <= allowed, outcomes
        assert n_messages + n_truncated == sum(outcomes.values()), outcomes
        self.tally.update(outcomes)
        self.tally["frames"] += n_messages
        self.tally["truncated tails"] += n_truncated


# ---- target 3: the ground-station port ----------------------------------------------------

POSITION_IGNORE_BITS = 0b111


GCS_COUNTED = ("bad_signature", "bad_frames", "not_for_us")
GCS_ACTED = ("goal",)  # a goal tuple or a refusal reason
GCS_BENIGN = ("not a command",)


ANY = "any finite goal, or a reason"


def gcs_outcome(m: Any) -> str:
    kind = m.get_type()
    if kind == "BAD_DATA" and "signature" in m.reason:
        return "bad_signature"
    if _bad(kind):
        return "bad_frames"
    if hasattr(m, "target_system") and not (
        m.target_system in (0, PLANT_SYS)
        and getattr(m, "target_component", 0) in (0, PLANT_COMP, COMPANION_COMP)
    ):
        return "not_for_us"  # any request addressed elsewhere
    if kind in ("SET_POSITION_TARGET_LOCAL_NED", "SET_POSITION_TARGET_GLOBAL_INT"):
        return "goal"
    if kind in ("COMMAND_LONG", "COMMAND_INT") and m.command == 192:  # go to location
        return "goal"
    return "not a command"


def expected_goal(m: Any) -> tuple[float, float, float] | str | None:
    """The goal a SET_POSITION_TARGET_LOCAL_NED must give, or None for a refusal. The port
    has seen no state yet, so the vehicle is at the origin with heading 0 and the offset
    frames (7, 9) give the same goal as the absolute ones (1, 8). Through the tangent
    plane (global targets, go to location): ANY, a finite goal or a reason."""
    if m.get_type() != "SET_POSITION_TARGET_LOCAL_NED":
        return ANY
    xyz = (m.x, m.y, m.z)
    if m.type_mask & POSITION_IGNORE_BITS or m.coordinate_frame not in (1, 7, 8, 9):
        return None
    return xyz if all(map(math.isfinite, xyz)) else None


def goal_of(p: Pending | Refusal) -> tuple[float, float, float] | str:
    if isinstance(p, Refusal):
        return p.text
    assert isinstance(p.request, GoTo)
    return p.request.goal_ned_m


class GcsHarness:
    def __init__(self) -> None:
        self.link = MemoryLink()
        self.gcs = GroundStation(self.link)
        self.tally: Counter[str] = Counter()

    def feed(self, datagrams: list[bytes]) -> None:
        outcomes: Counter[str] = Counter()
        want: list[tuple[float, float, float] | str | None] = []
        n_frames = 0
        for data in datagrams:
            messages, truncated = decode(data)
            n_frames += len(messages) + truncated
            outcomes["bad_frames"] += truncated
            self.tally["truncated tails"] += truncated
            self.tally["frames"] += len(messages)
            for m in messages:
                outcome = gcs_outcome(m)
                outcomes[outcome] += 1
                if outcome == "goal":
                    want.append(expected_goal(m))
                elif outcome == "not a command":
                    self.tally[f"not a command: {m.get_type()}"] += 1
        c0 = {k: getattr(self.gcs, k) for k in GCS_COUNTED}
        self.link.inbox = list(datagrams)

        goals = [
            goal_of(p)
            for p in self.gcs.poll()
            if (isinstance(p, Refusal) and p.what in ("goal", "go to location"))
            or (isinstance(p, Pending) and isinstance(p.request, GoTo))
        ]

        for k, v0 in c0.items():
            assert getattr(self.gcs, k) - v0 == outcomes[k], (k, outcomes)
        for data in self.link.sent:  # answers (acknowledgements, parameters): well formed
            replies, tail = decode(data)
            assert tail == 0 and all(not _bad(r.get_type()) for r in replies), replies
        assert len(goals) == len(want) == outcomes["goal"], (goals, want)
        for got, expect in zip(goals, want, strict=True):
            if expect is ANY:
                ok = isinstance(got, str) or all(math.isfinite(v) for v in got)
                assert ok, got
                self.tally["goal through the plane"] += 1
            elif expect is None:
                assert isinstance(got, str), got
                self.tally["goal refused"] += 1
            else:
                assert isinstance(got, tuple) and got == expect, (got, expect)
                assert all(isinstance(v, float) and math.isfinite(v) for v in got), got
                self.tally["goal accepted"] += 1
        # Every frame, and every truncated tail, is in exactly one place:
        assert set(outcomes) <= {*GCS_COUNTED, *GCS_ACTED, *GCS_BENIGN}, outcomes
        assert n_frames == sum(outcomes.values()), outcomes
        self.tally.update(outcomes)


# Each target's outcomes, by class: every decoded frame and truncated tail is in one.
OUTCOMES: dict[str, dict[str, tuple[str, ...]]] = {
    "plant": {"counted": PLANT_COUNTERS, "acted": PLANT_ACTED, "benign": ()},
    "companion": {
        "counted": COMPANION_COUNTED,
        "acted": COMPANION_ACTED,
        "benign": COMPANION_BENIGN,
    },
    "ground station": {"counted": GCS_COUNTED, "acted": GCS_ACTED, "benign": GCS_BENIGN},
}


# ---- the short run --------------------------------------------------------------------------


def case_strategy(kind: str) -> st.SearchStrategy[list[bytes]]:
    """Hypothesis drives the bench's generator; random bytes also come from its own."""
    generated = st.randoms(use_true_random=False).map(lambda rng: make_case(rng, kind))
    if kind != "random":
        return generated
    return st.lists(st.binary(max_size=MAX_RANDOM_BYTES), min_size=1, max_size=4) | generated


def short_run(n: int) -> Any:
    return settings(max_examples=n, deadline=None, derandomize=True, database=None)


@pytest.mark.parametrize("kind", CASE_KINDS)
def test_the_plant_never_steps_on_a_bad_frame_and_counts_every_other(kind: str) -> None:
    @short_run(150)
    @given(case_strategy(kind))
    def check(datagrams: list[bytes]) -> None:
        h = PlantHarness()
        for k, data in enumerate(datagrams):
            h.feed(data, now_s=0.01 * k)

    check()


@pytest.mark.parametrize("kind", CASE_KINDS)
def test_the_companion_assembles_only_finite_plant_state_and_counts_bad_frames(kind: str) -> None:
    @short_run(100)
    @given(case_strategy(kind))
    def check(datagrams: list[bytes]) -> None:
        CompanionHarness().feed(datagrams)

    check()


@pytest.mark.parametrize("kind", CASE_KINDS)
def test_the_ground_station_returns_finite_goals_or_reasons(kind: str) -> None:
    @short_run(150)
    @given(case_strategy(kind))
    def check(datagrams: list[bytes]) -> None:
        GcsHarness().feed(datagrams)

    check()


def test_the_validator_accepts_the_codecs_own_servo_frame_and_nothing_near_it() -> None:
    frame = encode("servo_output_raw", (1, 191), (7, 0, 1500, 1500, 1500, 1500, *[0] * 12), 0)
    assert is_valid_companion_servo_frame(frame)
    assert is_valid_companion_servo_frame(
        encode("servo_output_raw", (1, 191), (7, 0, 1, 2, 3, 4, *[0] * 12), 9, "signed")
    )
    assert not is_valid_companion_servo_frame(frame[:-1])
    assert not is_valid_companion_servo_frame(frame[:-1] + bytes([frame[-1] ^ 1]))
    other = encode("servo_output_raw", (1, 42), (7, 0, 1500, 1500, 1500, 1500, *[0] * 12), 0)
    assert not is_valid_companion_servo_frame(other)


def test_each_generator_makes_what_it_says() -> None:
    """The mutated and hostile kinds reach the payload parsers, not only the framing."""
    rng = random.Random(3)
    kinds: Counter[str] = Counter()
    for case_kind in CASE_KINDS:
        for _ in range(200):
            messages, _ = decode(make_datagram(rng, case_kind))
            kinds.update(f"{case_kind} {m.get_type()}" for m in messages)
    assert kinds["random BAD_DATA"] > 0
    assert kinds["mutated SERVO_OUTPUT_RAW"] > 0 and kinds["mutated BAD_DATA"] > 0
    assert all(kinds[f"hostile {k.upper()}"] > 0 for k in FRAME_KINDS)
    assert kinds["hostile BAD_DATA"] == 0  # a correct CRC on every hostile frame
