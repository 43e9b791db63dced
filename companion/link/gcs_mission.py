"""The mission protocol on the ground-station port (SPEC 4).

Upload: ``MISSION_COUNT`` from the ground station, then this port asks for each item
with ``MISSION_REQUEST_INT`` (again after ``RETRY_S`` of silence, ``RETRIES`` times) and,
once all are in, hands the waypoints to the core; its answer becomes the
``MISSION_ACK``. Download: ``MISSION_REQUEST_LIST`` -> ``MISSION_COUNT``, then
``MISSION_ITEM_INT`` (or ``MISSION_ITEM``) per request. Items are ``MAV_CMD_NAV_WAYPOINT``
(param1 hold time s, param2 acceptance radius m) in a global frame through the tangent
plane, or in ``LOCAL_NED`` with x, y in 1e-4 m (``MISSION_ITEM_INT``, as MAVLink defines
it) or metres (``MISSION_ITEM``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from companion.geodesy import TangentPlane
from companion.link.codec import Codec, mavlink
from companion.link.gcs_targets import global_goal
from companion.requests import Waypoint

M = mavlink
RETRY_S = 1.0
RETRIES = 5
LOCAL_SCALE = 1e4  # MISSION_ITEM_INT x, y in a local frame: metres * 1e4
GLOBAL_SCALE = 1e7
MAX_ITEMS = 500


@dataclass(frozen=True)
class Item:
    """A mission item as MISSION_ITEM_INT carries it."""

    seq: int
    frame: int
    command: int
    params: tuple[float, float, float, float]
    x: int
    y: int
    z: float


def item_from(m: Any) -> Item:
    """A MISSION_ITEM_INT or MISSION_ITEM, in MISSION_ITEM_INT's units."""
    x, y, z = m.x, m.y, float(m.z)
    if m.get_type() == "MISSION_ITEM":
        scale = LOCAL_SCALE if m.frame == M.MAV_FRAME_LOCAL_NED else GLOBAL_SCALE
        if math.isfinite(x) and math.isfinite(y) and max(abs(x), abs(y)) * scale < 2**31:
            x, y = round(x * scale), round(y * scale)
        else:  # not representable: the item is refused as non-finite
            x, y, z = 0, 0, math.nan
    return Item(
        m.seq,
        m.frame,
        m.command,
        (m.param1, m.param2, m.param3, m.param4),
        int(x),
        int(y),
        z,
    )


def waypoint(item: Item, plane: TangentPlane) -> Waypoint | tuple[int, str]:
    """The item as a waypoint, or (MAV_MISSION_RESULT, why not)."""
    if item.command != M.MAV_CMD_NAV_WAYPOINT:
        return (
            M.MAV_MISSION_UNSUPPORTED,
            f"item {item.seq}: command {item.command} not supported (NAV_WAYPOINT only)",
        )
    if not math.isfinite(item.z):
        return (M.MAV_MISSION_INVALID, f"item {item.seq}: non-finite altitude")
    if item.frame == M.MAV_FRAME_LOCAL_NED:
        goal: tuple[float, float, float] | str = (
            item.x / LOCAL_SCALE,
            item.y / LOCAL_SCALE,
            item.z,
        )
    else:
        goal = global_goal(
            plane, item.frame, item.x / GLOBAL_SCALE, item.y / GLOBAL_SCALE, item.z, (0.0, 0.0, 0.0)
        )
        if isinstance(goal, str) and "frame" in goal:
            return (M.MAV_MISSION_UNSUPPORTED_FRAME, f"item {item.seq}: {goal}")
    if isinstance(goal, str) or not all(math.isfinite(v) for v in goal):
        return (M.MAV_MISSION_INVALID, f"item {item.seq}: non-finite position")
    hold, radius = item.params[0], item.params[1]
    hold = hold if math.isfinite(hold) and hold > 0 else 0.0
    radius = radius if math.isfinite(radius) and radius > 0 else 0.1
    return Waypoint(item.seq, goal, radius, hold)


class MissionTransfer:
    def __init__(self, codec: Codec, send: Callable[[Any], None], plane: TangentPlane) -> None:
        self.codec = codec
        self.send = send
        self.plane = plane
        self.items: tuple[Item, ...] = ()  # the mission the vehicle holds
        self._expected = 0
        self._got: list[Item] = []
        self._peer = (0, 0)
        self._asked_s = 0.0
        self._retries = 0

    @property
    def uploading(self) -> bool:
        return self._expected > len(self._got)

    def count(self, m: Any, now_s: float) -> tuple[Item, ...] | None:
        """MISSION_COUNT: an upload begins (an empty one is complete at once)."""
        self._peer = (m.get_srcSystem(), m.get_srcComponent())
        if m.mission_type != M.MAV_MISSION_TYPE_MISSION or m.count > MAX_ITEMS:
            self.ack(
                M.MAV_MISSION_UNSUPPORTED if m.count <= MAX_ITEMS else M.MAV_MISSION_NO_SPACE,
                m.mission_type,
            )
            return None
        self._expected, self._got, self._retries = m.count, [], 0
        if m.count == 0:
            return ()
        self._ask(now_s)
        return None

    def item(self, m: Any, now_s: float) -> tuple[Item, ...] | None:
        """MISSION_ITEM(_INT) of an upload: the whole mission once the last one is in."""
        if (
            not self.uploading
            or m.seq != len(self._got)
            or m.mission_type != M.MAV_MISSION_TYPE_MISSION
        ):
            return None  # a duplicate, or not asked for: the port asks again for what it needs
        self._got.append(item_from(m))
        self._retries = 0
        if self.uploading:
            self._ask(now_s)
            return None
        return tuple(self._got)

    def clear(self, m: Any) -> tuple[Item, ...] | None:
        """MISSION_CLEAR_ALL: an empty mission (to the core like any upload)."""
        self._peer = (m.get_srcSystem(), m.get_srcComponent())
        if m.mission_type != M.MAV_MISSION_TYPE_MISSION:
            self.ack(M.MAV_MISSION_UNSUPPORTED, m.mission_type)
            return None
        self._expected, self._got = 0, []
        return ()

    def tick(self, now_s: float) -> None:
        """Ask again for a lost item; give up (and say so) after ``RETRIES``."""
        if not self.uploading or now_s - self._asked_s < RETRY_S:
            return
        if self._retries >= RETRIES:
            self._expected, self._got = 0, []
            self.ack(M.MAV_MISSION_OPERATION_CANCELLED)
            return
        self._retries += 1
        self._ask(now_s)

    def ack(self, result: int, mission_type: int = M.MAV_MISSION_TYPE_MISSION) -> None:
        self.send(self.codec.mission_ack_encode(*self._peer, result, mission_type))

    def request_list(self, m: Any) -> None:
        peer = (m.get_srcSystem(), m.get_srcComponent())
        count = len(self.items) if m.mission_type == M.MAV_MISSION_TYPE_MISSION else 0
        self.send(self.codec.mission_count_encode(*peer, count, m.mission_type))

    def request_item(self, m: Any) -> None:
        if m.mission_type != M.MAV_MISSION_TYPE_MISSION:
            return
        if not 0 <= m.seq < len(self.items):
            self._peer = (m.get_srcSystem(), m.get_srcComponent())
            self.ack(M.MAV_MISSION_INVALID_SEQUENCE)
            return
        it = self.items[m.seq]
        peer = (m.get_srcSystem(), m.get_srcComponent())
        if m.get_type() == "MISSION_REQUEST_INT":
            self.send(
                self.codec.mission_item_int_encode(
                    *peer, it.seq, it.frame, it.command, 0, 1, *it.params, it.x, it.y, it.z
                )
            )
            return
        scale = LOCAL_SCALE if it.frame == M.MAV_FRAME_LOCAL_NED else GLOBAL_SCALE
        self.send(
            self.codec.mission_item_encode(
                *peer,
                it.seq,
                it.frame,
                it.command,
                0,
                1,
                *it.params,
                it.x / scale,
                it.y / scale,
                it.z,
            )
        )

    def _ask(self, now_s: float) -> None:
        self._asked_s = now_s
        self.send(
            self.codec.mission_request_int_encode(
                *self._peer, len(self._got), M.MAV_MISSION_TYPE_MISSION
            )
        )
