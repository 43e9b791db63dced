"""The ground-station port (SPEC 4): what MAVProxy or QGroundControl sees, and asks.

To the ground station the companion is the vehicle's autopilot (system 1, component 1):
its HEARTBEAT (``system_status`` CRITICAL after a diagnosis, EMERGENCY on a crash or a
termination), the measured state as ATTITUDE, LOCAL_POSITION_NED and, through the
tangent plane, GLOBAL_POSITION_INT, HOME_POSITION and GPS_GLOBAL_ORIGIN; the reference
as POSITION_TARGET_LOCAL_NED, the FDD's estimates as NAMED_VALUE_FLOAT, SYS_STATUS
(motor health), MISSION_CURRENT, and the events as STATUSTEXT; each at its stream rate
(``gcs_streams.py``). It takes position targets (``gcs_targets.py``), commands (each
gets a COMMAND_ACK), the parameter protocol over the companion's tunables
(``companion/tunables.py``) and the mission protocol (``gcs_mission.py``). What needs
the core comes out of :meth:`GroundStation.poll` as a typed request with the reply to
send once the core has answered.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from companion import __version__
from companion.core import CompanionCore, StepOutput
from companion.events import Event, EventKind
from companion.frames import paper_to_mav_euler, xyz_to_ned
from companion.geodesy import TangentPlane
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
from companion.link.gcs_mission import MissionTransfer, waypoint
from companion.link.gcs_streams import Streams
from companion.link.gcs_targets import global_int_target, local_target, reposition_goal
from companion.link.udp import PeerLink
from companion.requests import (
    GoTo,
    Land,
    Request,
    SetParam,
    StartRoute,
    Terminate,
    UploadRoute,
    Waypoint,
)
from companion.state import ANGLES, IPS, IVX, IVY, IVZ, IX, IY, IZ, POSITION, RATES, VELOCITY
from companion.tunables import BY_NAME, TUNABLES

M = mavlink
# Whom a request may be addressed to: anyone, the vehicle's autopilot (what MAVProxy and
# QGroundControl target: the companion flies the vehicle for it), or the companion itself.
FOR_US = (0, PLANT_COMPONENT, COMPONENT)
# What the port takes from signed frames only when signing is on (SPEC 4): what commands.
COMMANDS = frozenset(
    (
        M.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED,
        M.MAVLINK_MSG_ID_SET_POSITION_TARGET_GLOBAL_INT,
        M.MAVLINK_MSG_ID_COMMAND_LONG,
        M.MAVLINK_MSG_ID_COMMAND_INT,
        M.MAVLINK_MSG_ID_PARAM_SET,
        M.MAVLINK_MSG_ID_MISSION_COUNT,
        M.MAVLINK_MSG_ID_MISSION_ITEM,
        M.MAVLINK_MSG_ID_MISSION_ITEM_INT,
        M.MAVLINK_MSG_ID_MISSION_CLEAR_ALL,
        M.MAVLINK_MSG_ID_REQUEST_DATA_STREAM,
    )
)
ACC_IGNORED = (
    M.POSITION_TARGET_TYPEMASK_AX_IGNORE
    | M.POSITION_TARGET_TYPEMASK_AY_IGNORE
    | M.POSITION_TARGET_TYPEMASK_AZ_IGNORE
    | M.POSITION_TARGET_TYPEMASK_YAW_IGNORE
    | M.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
)
MOTORS_SENSOR = M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS | M.MAV_SYS_STATUS_SENSOR_PROPULSION
CAPABILITIES = (
    M.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    | M.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
    | M.MAV_PROTOCOL_CAPABILITY_MAVLINK2
)
REFUSED = (EventKind.GOAL_REFUSED, EventKind.REQUEST_REFUSED)
ONCE = (M.MAVLINK_MSG_ID_AUTOPILOT_VERSION,)  # on request only


@dataclass(frozen=True)
class Pending:
    """A request for the core, and what to send the ground station with its answer."""

    request: Request
    reply: Callable[[Event], None]


@dataclass(frozen=True)
class Refusal:
    """A request the port could not even put to the core (unusable frame, mission item)."""

    what: str  # "goal", "mission", "go to location"
    why: str

    @property
    def text(self) -> str:
        return f"{self.what} refused: {self.why}"


def accepted(e: Event) -> bool:
    return e.kind not in REFUSED


class GroundStation:
    def __init__(
        self,
        link: PeerLink,
        signing_key: bytes | None = None,
        link_id: int = 2,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.link = link
        self.codec = new_codec(component=PLANT_COMPONENT)  # the vehicle's autopilot, to it
        self.signing = signing_key is not None
        if signing_key is not None:  # a ground station's heartbeat may come unsigned
            enable_signing(self.codec, signing_key, link_id, lambda msg_id: msg_id not in COMMANDS)
        self.clock = clock
        self.bad_frames = 0  # truncated or undecodable datagrams from the ground station
        self.bad_signature = 0  # signing on: commands unsigned, badly signed or replayed
        self.not_for_us = 0  # requests addressed to another vehicle or component
        self.streams = Streams(20)
        self.plane = TangentPlane(0.0, 0.0, 0.0)
        self.mission = MissionTransfer(self.codec, self.send, self.plane)
        self._core: CompanionCore | None = None
        self._x = np.zeros(12)
        self._out: StepOutput | None = None
        self._t_ms = 0

    # ---- what it sends -------------------------------------------------------------------

    def send(self, msg: Any) -> None:
        """Pack and send one message; each frame carries the next sequence number. With
        no ground station to send to, nothing is packed, sent or recorded."""
        if not self.link.has_peer:
            return
        frame = msg.pack(self.codec)
        self.codec.seq = (self.codec.seq + 1) % 256
        self.link.send(frame)

    def update(self, t_ms: int, core: CompanionCore, x: np.ndarray, out: StepOutput) -> None:
        """One period: the state in hand, and the streams that are due."""
        if self._core is None:
            period_ms = max(1, round(core.params.control_period_s * 1000))
            self.streams = Streams(period_ms)
            self.plane = TangentPlane(*core.scenario.mission.origin_lla)
            self.mission.plane = self.plane
        self._core, self._x, self._out, self._t_ms = core, x, out, t_ms
        if not self.link.has_peer:  # nobody to stream to: not even the encoding
            return
        for msg_id in self.streams.due(t_ms):
            self._stream(msg_id)

    def text(self, text: str, severity: int = M.MAV_SEVERITY_INFO) -> None:
        self.send(self.codec.statustext_encode(severity, text.encode("ascii", "replace")[:50]))

    def forward(self, m: Any) -> None:
        """The plant's own STATUSTEXT (link loss, injected failures), as the vehicle's."""
        if m.get_type() == "STATUSTEXT":
            self.send(self.codec.statustext_encode(m.severity, m.text.encode("ascii", "replace")))

    def heartbeat(self) -> None:
        core = self._core
        stopped = core is not None and core.motors_stopped
        mode = (
            M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
            | M.MAV_MODE_FLAG_GUIDED_ENABLED
            | M.MAV_MODE_FLAG_STABILIZE_ENABLED
        )
        if core is not None and (core.mission.leg is not None or core.mission.queue):
            mode |= M.MAV_MODE_FLAG_AUTO_ENABLED
        if not stopped:
            mode |= M.MAV_MODE_FLAG_SAFETY_ARMED
        hb = self.codec.heartbeat_encode(
            M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_GENERIC, mode, 0, self.system_status()
        )
        self.send(hb)

    def system_status(self) -> int:
        core = self._core
        if core is None:
            return M.MAV_STATE_BOOT
        if core.crash.reason is not None or core.cut == "terminated":
            return M.MAV_STATE_EMERGENCY
        if core.cut == "landed":
            return M.MAV_STATE_STANDBY
        if _diagnosed_losses(core).any():
            return M.MAV_STATE_CRITICAL
        return M.MAV_STATE_ACTIVE

    def _stream(self, msg_id: int) -> None:
        core, x, t_ms = self._core, self._x, self._t_ms
        assert core is not None and self._out is not None
        c = self.codec
        if msg_id == M.MAVLINK_MSG_ID_ATTITUDE:
            roll, pitch, yaw = paper_to_mav_euler(*x[ANGLES])
            rr, pr, yr = paper_to_mav_euler(*x[RATES])
            self.send(c.attitude_encode(u32(t_ms), roll, pitch, yaw, rr, pr, yr))
        elif msg_id == M.MAVLINK_MSG_ID_LOCAL_POSITION_NED:
            self.send(
                c.local_position_ned_encode(
                    u32(t_ms), *xyz_to_ned(*x[POSITION]), *xyz_to_ned(*x[VELOCITY])
                )
            )
        elif msg_id == M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT:
            self._global_position()
        elif msg_id == M.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED:
            r = self._out.x_ref
            self.send(
                c.position_target_local_ned_encode(
                    u32(t_ms),
                    M.MAV_FRAME_LOCAL_NED,
                    ACC_IGNORED,
                    *xyz_to_ned(r[IX], r[IY], r[IZ]),
                    *xyz_to_ned(r[IVX], r[IVY], r[IVZ]),
                    0.0,
                    0.0,
                    0.0,
                    0.0,
                    0.0,
                )
            )
        elif msg_id == M.MAVLINK_MSG_ID_NAMED_VALUE_FLOAT:
            for i, w in enumerate(self._out.estimate.w_hat):
                self.send(c.named_value_float_encode(u32(t_ms), f"W_HAT{i + 1}".encode(), float(w)))
        elif msg_id == M.MAVLINK_MSG_ID_SYS_STATUS:
            self._sys_status()
        elif msg_id == M.MAVLINK_MSG_ID_MISSION_CURRENT:
            self._mission_current()
        elif msg_id == M.MAVLINK_MSG_ID_HOME_POSITION:
            self._home()
        elif msg_id == M.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN:
            p = self.plane
            self.send(
                c.gps_global_origin_encode(
                    _e7(p.lat_deg), _e7(p.lon_deg), _i32(p.alt_m * 1000), t_ms * 1000
                )
            )

    def _global_position(self) -> None:
        x = self._x
        n, e, d = xyz_to_ned(*x[POSITION])
        vn, ve, vd = xyz_to_ned(*x[VELOCITY])
        lat, lon, alt = self.plane.to_global(n, e, d)
        heading = round(math.degrees(-x[IPS]) * 100) % 36000  # NED yaw = -psi
        self.send(
            self.codec.global_position_int_encode(
                u32(self._t_ms),
                _e7(lat),
                _e7(lon),
                _i32(alt * 1000),
                _i32(-d * 1000),
                _cm(vn),
                _cm(ve),
                _cm(vd),
                heading,
            )
        )

    def _home(self) -> None:
        assert self._core is not None
        n, e, _ = self._core.scenario.mission.start_ned_m
        lat, lon, alt = self.plane.to_global(n, e, 0.0)  # on the ground below the start
        self.send(
            self.codec.home_position_encode(
                _e7(lat),
                _e7(lon),
                _i32(alt * 1000),
                n,
                e,
                0.0,
                [1.0, 0.0, 0.0, 0.0],
                0.0,
                0.0,
                0.0,
                self._t_ms * 1000,
            )
        )

    def _sys_status(self) -> None:
        """Motor health off after a diagnosis (or with the motors stopped); errors_count1..4
        carry each motor's diagnosed loss in 0.1 %."""
        assert self._core is not None
        losses = _diagnosed_losses(self._core)
        healthy = not losses.any() and not self._core.motors_stopped
        errors = [min(65535, round(w * 1000)) for w in losses]
        self.send(
            self.codec.sys_status_encode(
                MOTORS_SENSOR,
                MOTORS_SENSOR,
                MOTORS_SENSOR if healthy else 0,
                0,
                65535,
                -1,
                -1,
                0,
                min(65535, self.bad_frames),
                *errors,
            )
        )

    def _mission_current(self) -> None:
        assert self._core is not None
        m = self._core.mission
        total = len(self.mission.items)
        if not total:
            state, total = M.MISSION_STATE_NO_MISSION, 65535  # UINT16_MAX: no mission
        elif m.leg is not None or m.queue:
            state = M.MISSION_STATE_ACTIVE
        elif m.route_complete:
            state = M.MISSION_STATE_COMPLETE
        else:
            state = M.MISSION_STATE_NOT_STARTED
        self.send(self.codec.mission_current_encode(m.current_seq, total, state))

    def events(self, events: tuple[Event, ...]) -> None:
        """What the mission protocol reports of the period's events."""
        for e in events:
            if e.kind is EventKind.WAYPOINT_REACHED and e.seq is not None:
                self.send(self.codec.mission_item_reached_encode(e.seq))
                self._mission_current()

    # ---- what it takes ---------------------------------------------------------------------

    def poll(self) -> list[Pending | Refusal]:
        """Frames received since the last call: requests for the core, or why one is
        unusable; what the port answers on its own (parameters, streams, downloads) is
        answered here."""
        out: list[Pending | Refusal] = []
        now = self.clock()
        for data, source in self.link.recv_from(0.0):
            messages, truncated = parse_datagram(self.codec, data)
            self.bad_frames += truncated > 0
            good = []
            for m in messages:
                kind = m.get_type()
                if kind == "BAD_DATA" and "signature" in getattr(m, "reason", ""):
                    self.bad_signature += 1
                elif kind == "BAD_DATA" or kind.startswith("UNKNOWN_"):
                    self.bad_frames += 1
                else:
                    good.append(m)
            # A peer is one that sent a frame the port takes (signed, when signing is on);
            # admitted first, so that the answers to this very datagram reach it.
            if any(not self.signing or bool(getattr(m, "_signed", False)) for m in good):
                self.link.admit(source)
            for m in good:
                if hasattr(m, "target_system") and not self._for_us(m):
                    self.not_for_us += 1  # another vehicle's or component's
                    continue
                out.extend(self._take(m.get_type(), m, now))
        self.mission.tick(now)
        return out

    def _for_us(self, m: Any) -> bool:
        component = getattr(m, "target_component", 0)
        return m.target_system in (0, SYSTEM) and component in FOR_US

    def _take(self, kind: str, m: Any, now: float) -> list[Pending | Refusal]:
        here = xyz_to_ned(*self._x[POSITION])
        if kind == "SET_POSITION_TARGET_LOCAL_NED":
            return [self._goal(local_target(m, here, -float(self._x[IPS])))]
        if kind == "SET_POSITION_TARGET_GLOBAL_INT":
            return [self._goal(global_int_target(m, self.plane, here))]
        if kind in ("COMMAND_LONG", "COMMAND_INT"):
            return self._command(m, here)
        if kind == "PARAM_REQUEST_LIST":
            for i in range(len(TUNABLES)):
                self._param_value(i)
        elif kind == "PARAM_REQUEST_READ":
            index = m.param_index if m.param_index >= 0 else _param_index(m.param_id)
            if index is not None and 0 <= index < len(TUNABLES):
                self._param_value(index)
        elif kind == "PARAM_SET":
            index = _param_index(m.param_id)
            if index is None:  # no PARAM_VALUE (as autopilots do), but a reason
                self.text(f"param {m.param_id}: no such parameter", M.MAV_SEVERITY_WARNING)
                return []
            if not math.isfinite(m.param_value):  # refused here: the log keeps finite numbers
                self.text(f"param {m.param_id}: not a finite value", M.MAV_SEVERITY_WARNING)
                self._param_value(index)
                return []
            return [
                Pending(SetParam(TUNABLES[index].name, _decimal(m.param_value)), self._echo(index))
            ]
        elif kind == "REQUEST_DATA_STREAM":
            self.streams.request_stream(m.req_stream_id, m.req_message_rate, bool(m.start_stop))
        elif kind == "MISSION_COUNT":
            return self._uploaded(self.mission.count(m, now))
        elif kind in ("MISSION_ITEM", "MISSION_ITEM_INT"):
            return self._uploaded(self.mission.item(m, now))
        elif kind == "MISSION_REQUEST_LIST":
            self.mission.request_list(m)
        elif kind in ("MISSION_REQUEST", "MISSION_REQUEST_INT"):
            self.mission.request_item(m)
        elif kind == "MISSION_CLEAR_ALL":
            return self._uploaded(self.mission.clear(m))
        return []

    def _goal(self, goal: tuple[float, float, float] | str) -> Pending | Refusal:
        return (
            Refusal("goal", goal) if isinstance(goal, str) else Pending(GoTo(goal), lambda e: None)
        )

    def _uploaded(self, items: tuple[Any, ...] | None) -> list[Pending | Refusal]:
        """A whole mission in: its waypoints to the core, the core's answer as MISSION_ACK."""
        if items is None:
            return []
        waypoints: list[Waypoint] = []
        for item in items:
            w = waypoint(item, self.plane)
            if not isinstance(w, Waypoint):
                self.mission.ack(w[0])
                return [Refusal("mission", w[1])]
            waypoints.append(w)

        def reply(e: Event) -> None:
            if accepted(e):
                self.mission.items = tuple(items)
            self.mission.ack(M.MAV_MISSION_ACCEPTED if accepted(e) else M.MAV_MISSION_DENIED)

        return [Pending(UploadRoute(tuple(waypoints)), reply)]

    def _command(self, m: Any, here: tuple[float, float, float]) -> list[Pending | Refusal]:
        """COMMAND_LONG / COMMAND_INT: every one gets a COMMAND_ACK."""
        cmd = m.command
        ack = lambda result: self._ack(m, result)  # noqa: E731
        ok = lambda e: ack(M.MAV_RESULT_ACCEPTED if accepted(e) else M.MAV_RESULT_DENIED)  # noqa: E731
        if cmd == M.MAV_CMD_NAV_LAND:
            return [Pending(Land(), ok)]
        if cmd == M.MAV_CMD_DO_FLIGHTTERMINATION:
            if m.param1 > 0.5:
                return [Pending(Terminate(), ok)]
            ack(M.MAV_RESULT_DENIED)  # there is no un-terminating
            return []
        if cmd == M.MAV_CMD_DO_REPOSITION:
            goal = reposition_goal(m, self.plane, here)
            if isinstance(goal, str):
                ack(M.MAV_RESULT_DENIED)
                return [Refusal("go to location", goal)]
            return [Pending(GoTo(goal), ok)]
        if cmd == M.MAV_CMD_MISSION_START:
            return [Pending(StartRoute(_whole(m.param1) or 0), ok)]
        result, then = self._command_here(cmd, m)
        ack(result)
        for msg_id in then:  # the acknowledgement first, then what was asked for
            self._send_once(msg_id)
        return []

    def _command_here(self, cmd: int, m: Any) -> tuple[int, tuple[int, ...]]:
        """The commands the port answers without the core: their MAV_RESULT, and the
        messages to send after the COMMAND_ACK."""
        if cmd == M.MAV_CMD_SET_MESSAGE_INTERVAL:
            msg_id, interval_us = _whole(m.param1), m.param2
            ok = (
                msg_id is not None
                and math.isfinite(interval_us)
                and self.streams.set_interval(msg_id, interval_us)
            )
            return (M.MAV_RESULT_ACCEPTED if ok else M.MAV_RESULT_DENIED), ()
        asked = {
            M.MAV_CMD_REQUEST_MESSAGE: _whole(m.param1) or -1,
            M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: M.MAVLINK_MSG_ID_AUTOPILOT_VERSION,
            M.MAV_CMD_GET_HOME_POSITION: M.MAVLINK_MSG_ID_HOME_POSITION,
        }.get(cmd)
        if asked is None:
            return M.MAV_RESULT_UNSUPPORTED, ()
        if asked in ONCE or (asked in self.streams.interval_ms and self._core is not None):
            return M.MAV_RESULT_ACCEPTED, (asked,)
        return M.MAV_RESULT_DENIED, ()  # a message this port does not have

    def _send_once(self, msg_id: int) -> None:
        """MAV_CMD_REQUEST_MESSAGE: the message now (one this port has)."""
        if msg_id == M.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            major, minor, patch = (int(v) for v in __version__.split(".")[:3])
            version = (major << 24) | (minor << 16) | (patch << 8) | M.FIRMWARE_VERSION_TYPE_DEV
            self.send(
                self.codec.autopilot_version_encode(
                    CAPABILITIES, version, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 0
                )
            )
        elif msg_id in self.streams.interval_ms and self._core is not None:
            self._stream(msg_id)

    def _ack(self, m: Any, result: int) -> None:
        self.send(
            self.codec.command_ack_encode(
                m.command, result, 0, 0, m.get_srcSystem(), m.get_srcComponent()
            )
        )

    def _echo(self, index: int) -> Callable[[Event], None]:
        """PARAM_SET's answer: the value in force after the core's decision (the old one
        if it refused)."""
        return lambda e: self._param_value(index)

    def _param_value(self, index: int) -> None:
        t = TUNABLES[index]
        value = t.get(self._core.scenario) if self._core is not None else math.nan
        self.send(
            self.codec.param_value_encode(
                t.name.encode(), float(value), M.MAV_PARAM_TYPE_REAL32, len(TUNABLES), index
            )
        )


def _param_index(param_id: Any) -> int | None:
    name = param_id.decode("ascii", "replace") if isinstance(param_id, bytes) else str(param_id)
    name = name.rstrip("\x00")
    return (
        next((i for i, t in enumerate(TUNABLES) if t.name == name), None)
        if name in BY_NAME
        else None
    )


def _whole(v: float) -> int | None:
    """A command parameter that names a number (an id, an index), or None."""
    return int(v) if math.isfinite(v) and 0 <= v < 2**24 else None


def _decimal(value_f32: float) -> float:
    """A PARAM_SET value as the person typed it: the shortest decimal that is the same
    float32 (0.07, not 0.07000000029802322)."""
    return float(str(np.float32(value_f32)))


def _diagnosed_losses(core: CompanionCore) -> np.ndarray:
    losses = np.zeros(4)
    d = core.diagnoser.diagnosis
    if d is not None:
        for motor, w in zip(d.motors, d.losses, strict=True):
            losses[motor - 1] = w
    return losses


def _e7(deg: float) -> int:
    return _i32(deg * 1e7)


def _i32(v: float) -> int:
    """An int32 field, clamped (a state far outside any map still packs)."""
    return max(-(2**31), min(2**31 - 1, round(v)))


def _cm(v_mps: float) -> int:
    return max(-32768, min(32767, round(v_mps * 100)))
