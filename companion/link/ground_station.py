"""The ground-station port (SPEC 4): what MAVProxy or QGroundControl sees, and goals from it.

Forwards the plant's HEARTBEAT, ATTITUDE and LOCAL_POSITION_NED byte for byte, sends
the reference as POSITION_TARGET_LOCAL_NED and events as STATUSTEXT, and turns a
SET_POSITION_TARGET_LOCAL_NED into a goal request.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from companion.frames import xyz_to_ned
from companion.link.codec import (
    COMPONENT,
    PLANT_COMPONENT,
    SYSTEM,
    enable_signing,
    mavlink,
    new_codec,
    parse_datagram,
    u32,
)
from companion.link.udp import PeerLink
from companion.state import IVX, IVY, IVZ, IX, IY, IZ

FORWARDED = ("HEARTBEAT", "ATTITUDE", "LOCAL_POSITION_NED", "STATUSTEXT")
POSITION_IGNORED = (
    mavlink.POSITION_TARGET_TYPEMASK_X_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_Y_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_Z_IGNORE
)
ACC_IGNORED = (
    mavlink.POSITION_TARGET_TYPEMASK_AX_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_AY_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_AZ_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_YAW_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
)


# Whom a goal may be addressed to: anyone, the vehicle's autopilot (what MAVProxy and
# QGroundControl target: the companion flies the vehicle for it), or the companion itself.
FOR_US = (0, PLANT_COMPONENT, COMPONENT)
# What the port takes from signed frames only when signing is on (SPEC 4): what commands.
COMMANDS = frozenset(
    (
        mavlink.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED,
        mavlink.MAVLINK_MSG_ID_COMMAND_LONG,
        mavlink.MAVLINK_MSG_ID_COMMAND_INT,
        mavlink.MAVLINK_MSG_ID_PARAM_SET,
    )
)


class GroundStation:
    def __init__(self, link: PeerLink, signing_key: bytes | None = None, link_id: int = 2) -> None:
        self.link = link
        self.codec = new_codec()
        self.signing = signing_key is not None
        if signing_key is not None:  # a ground station's heartbeat may come unsigned
            enable_signing(self.codec, signing_key, link_id, lambda msg_id: msg_id not in COMMANDS)
        self.bad_frames = 0  # truncated or undecodable datagrams from the ground station
        self.bad_signature = 0  # signing on: commands unsigned, badly signed or replayed
        self.not_for_us = 0  # goals addressed to another vehicle or component

    def forward(self, msg: Any) -> None:
        if msg.get_type() in FORWARDED:
            self.link.send(msg.get_msgbuf())

    def reference(self, t_ms: int, x_ref: np.ndarray) -> None:
        n, e, d = xyz_to_ned(x_ref[IX], x_ref[IY], x_ref[IZ])
        vn, ve, vd = xyz_to_ned(x_ref[IVX], x_ref[IVY], x_ref[IVZ])
        msg = self.codec.position_target_local_ned_encode(
            u32(t_ms),
            mavlink.MAV_FRAME_LOCAL_NED,
            ACC_IGNORED,
            n,
            e,
            d,
            vn,
            ve,
            vd,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
        )
        self.link.send(msg.pack(self.codec))

    def estimates(self, t_ms: int, w_hat: np.ndarray) -> None:
        """The FDD's estimates as NAMED_VALUE_FLOAT ``W_HAT1..4``."""
        for i, w in enumerate(w_hat):
            msg = self.codec.named_value_float_encode(u32(t_ms), f"W_HAT{i + 1}".encode(), float(w))
            self.link.send(msg.pack(self.codec))

    def text(self, text: str, severity: int = mavlink.MAV_SEVERITY_INFO) -> None:
        frame = self.codec.statustext_encode(severity, text.encode("ascii", "replace")[:50])
        self.link.send(frame.pack(self.codec))

    def heartbeat(self) -> None:
        hb = self.codec.heartbeat_encode(
            mavlink.MAV_TYPE_ONBOARD_CONTROLLER,
            mavlink.MAV_AUTOPILOT_INVALID,
            0,
            0,
            mavlink.MAV_STATE_ACTIVE,
        )
        self.link.send(hb.pack(self.codec))

    def goals(self) -> list[tuple[float, float, float] | str]:
        """Goal requests received since the last call: NED positions, or why one is unusable."""
        out: list[tuple[float, float, float] | str] = []
        for data, source in self.link.recv_from(0.0):
            messages, truncated = parse_datagram(self.codec, data)
            self.bad_frames += truncated > 0
            accepted = False
            for m in messages:
                kind = m.get_type()
                if kind == "BAD_DATA" and "signature" in getattr(m, "reason", ""):
                    self.bad_signature += 1
                    continue
                if kind == "BAD_DATA" or kind.startswith("UNKNOWN_"):
                    self.bad_frames += 1
                    continue
                # A peer is one that sent a frame the port takes (signed, when signing is on).
                accepted = accepted or not self.signing or bool(getattr(m, "_signed", False))
                if kind == "SET_POSITION_TARGET_LOCAL_NED":
                    if m.target_system in (0, SYSTEM) and m.target_component in FOR_US:
                        out.append(_goal(m))
                    else:
                        self.not_for_us += 1  # another vehicle's or component's goal
            if accepted:
                self.link.admit(source)
        return out


def _goal(m: Any) -> tuple[float, float, float] | str:
    if m.coordinate_frame != mavlink.MAV_FRAME_LOCAL_NED:
        return f"frame {m.coordinate_frame} not supported, use LOCAL_NED (1)"
    if m.type_mask & POSITION_IGNORED:
        return "the target has no position"
    if not all(math.isfinite(v) for v in (m.x, m.y, m.z)):
        return "non-finite position"
    return (float(m.x), float(m.y), float(m.z))
