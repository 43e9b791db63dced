"""The plant's MAVLink endpoint: decodes datagrams, applies them to the plant, answers.

No sockets and no clock: callers pass each datagram with its source address and the
wall time, and send what comes back. The same object runs lockstep and real time.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, fields
from typing import Any

from sitl import telemetry
from sitl.mav import (
    COMPANION_COMPONENT,
    PLANT_COMPONENT,
    PLANT_SYSTEM,
    enable_signing,
    mavlink,
    new_codec,
    parse_datagram,
    resign,
)
from sitl.param_table import ParamTable
from sitl.plant import Plant
from sitl.scenario import Failsafe, SitlOptions
from sitl.wire import pwm_us_to_norm

Address = Any  # a socket address as the transport gives it
Outgoing = list[tuple[bytes, Address]]

HEARTBEAT_PERIOD_S = 1.0
TRUTH_LOSS_PERIOD_US = 100_000  # W_TRUE at 10 Hz, and at once when it changes
PEER_EXPIRY_S = 5.0
PLANT_LINK_ID = 0  # MAVLink 2 signing link id of the plant's frames
# What a signed plant takes from signed frames only (SPEC 4): anything that commands.
COMMANDS = frozenset(
    (
        mavlink.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW,
        mavlink.MAVLINK_MSG_ID_PARAM_SET,
        mavlink.MAVLINK_MSG_ID_COMMAND_LONG,
        mavlink.MAVLINK_MSG_ID_COMMAND_INT,
        mavlink.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED,
    )
)


class TimeMode(enum.Enum):
    LOCKSTEP = "lockstep"
    REALTIME = "realtime"


@dataclass
class InputCounters:
    """Everything the plant received that it did not act on as-is."""

    bad_crc: int = 0
    garbage: int = 0
    unknown_id: int = 0
    foreign: int = 0  # from another system or component, or not addressed to us
    pwm_clamped: int = 0
    bad_value: int = 0  # NaN/Inf or out-of-range fields, refused parameter writes
    duplicate_cmd: int = 0  # lockstep resends: answered, not stepped
    bad_signature: int = 0  # signing on: unsigned, badly signed or replayed commands
    ignored: int = 0  # from our system, of a kind the plant does not take (not bad input)

    def total(self) -> int:
        return sum(
            getattr(self, f.name)
            for f in fields(self)
            if f.name not in ("duplicate_cmd", "ignored")
        )

    def summary(self) -> str:
        return " ".join(f"{f.name}={getattr(self, f.name)}" for f in fields(self))


class PlantEndpoint:
    """MAVLink behaviour of the plant (SPEC 2.2-2.4, 4)."""

    def __init__(
        self,
        plant: Plant,
        mode: TimeMode,
        options: SitlOptions,
        signing_key: bytes | None = None,
    ) -> None:
        self.plant = plant
        self.mode = mode
        self.options = options
        self.codec = new_codec()
        self.signing = signing_key is not None
        if signing_key is not None:  # commands only when signed; telemetry requests either way
            enable_signing(self.codec, signing_key, PLANT_LINK_ID, lambda i: i not in COMMANDS)
        self.params = ParamTable({"SIM_TRUTH": 1.0 if options.publish_truth else 0.0})
        self.counters = InputCounters()
        self.steps = 0
        self.peers: dict[Address, float] = {}
        hover = plant.params.hover_pwm_norm
        self.command: tuple[float, float, float, float] = (hover, hover, hover, hover)
        self._last_cmd_time: int | None = None
        self._last_cmd_wall_s: float | None = None
        self.link_lost = False
        self._last_heartbeat_wall_s = -math.inf
        self._last_step_wall_s = -math.inf
        self._last_report_wall_s: float | None = None
        self._reported_total = 0
        self._last_truth_loss: tuple[float, ...] | None = None
        self._last_truth_loss_us = -TRUTH_LOSS_PERIOD_US
        self._frames = self._state_frames()  # the last answer, for a resent command

    # ---- inbound -------------------------------------------------------------------

    def on_datagram(self, data: bytes, addr: Address, now_s: float) -> Outgoing:
        """Handle one datagram; returns the datagrams to send."""
        out: Outgoing = []
        messages, truncated = parse_datagram(self.codec, data)
        self.counters.garbage += truncated > 0
        for msg in messages:
            kind = msg.get_type()
            if kind == "BAD_DATA":
                reason = getattr(msg, "reason", "")
                if "CRC" in reason:
                    self.counters.bad_crc += 1
                elif "signature" in reason:
                    self.counters.bad_signature += 1
                else:
                    self.counters.garbage += 1
                continue
            if kind.startswith("UNKNOWN_"):
                self.counters.unknown_id += 1
                continue
            self.peers[addr] = now_s
            out.extend(self._dispatch(msg, kind, addr, now_s))
        return out

    def _dispatch(self, msg: Any, kind: str, addr: Address, now_s: float) -> Outgoing:
        src_sys, src_comp = msg.get_srcSystem(), msg.get_srcComponent()
        if kind == "HEARTBEAT":
            return self._on_heartbeat(addr, now_s)
        if kind == "SERVO_OUTPUT_RAW":
            if src_sys != PLANT_SYSTEM or src_comp != COMPANION_COMPONENT:
                self.counters.foreign += 1
                return []
            return self._on_servo(msg, addr, now_s)
        if kind in ("PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET", "COMMAND_LONG"):
            if msg.target_system not in (0, PLANT_SYSTEM) or msg.target_component not in (
                0,
                PLANT_COMPONENT,
            ):
                self.counters.foreign += 1
                return []
            handler = {
                "PARAM_REQUEST_LIST": self._on_param_list,
                "PARAM_REQUEST_READ": self._on_param_read,
                "PARAM_SET": self._on_param_set,
                "COMMAND_LONG": self._on_command,
            }[kind]
            return handler(msg, addr)
        if src_sys != PLANT_SYSTEM:
            self.counters.foreign += 1
        else:
            self.counters.ignored += 1  # our system, a kind the plant does not take
        return []

    def _on_heartbeat(self, addr: Address, now_s: float) -> Outgoing:
        out: Outgoing = []
        if (
            now_s - self._last_heartbeat_wall_s >= HEARTBEAT_PERIOD_S
            or self.mode is TimeMode.LOCKSTEP
        ):
            out.append((telemetry.heartbeat_frame(self.codec), addr))
        if self.mode is TimeMode.LOCKSTEP:
            out.append((self._answer(), addr))  # a new client learns the current state
            # A lockstep client is driving: no wall-clock heartbeat of its own from now on,
            # so the frames of a run do not depend on how fast it went.
            self._last_step_wall_s = self._last_heartbeat_wall_s = now_s
        return out

    def _on_servo(self, msg: Any, addr: Address, now_s: float) -> Outgoing:
        pwm = []
        for raw in (msg.servo1_raw, msg.servo2_raw, msg.servo3_raw, msg.servo4_raw):
            u, clamped = pwm_us_to_norm(raw, self.plant.params.pwm_max_norm)
            self.counters.pwm_clamped += clamped
            pwm.append(u)
        command = (pwm[0], pwm[1], pwm[2], pwm[3])
        if self.mode is TimeMode.REALTIME:
            self.command = command
            self._last_cmd_wall_s = now_s
            if self.link_lost:
                self.link_lost = False
                return self._broadcast(
                    telemetry.statustext_frame(
                        self.codec, mavlink.MAV_SEVERITY_NOTICE, "link regained: commands resumed"
                    )
                )
            return []
        if msg.time_usec == self._last_cmd_time:
            self.counters.duplicate_cmd += 1
            return [(self._answer(), addr)]
        self._last_cmd_time = msg.time_usec
        self._last_step_wall_s = now_s
        self.command = command
        return self._broadcast(self._advance())

    def _on_param_list(self, msg: Any, addr: Address) -> Outgoing:
        return [(self._param_value(name), addr) for name in self.params.names()]

    def _on_param_read(self, msg: Any, addr: Address) -> Outgoing:
        name = self.params.name_at(msg.param_index) if msg.param_index >= 0 else msg.param_id
        if name is None or self.params.get(name) is None:
            self.counters.bad_value += 1
            return [
                (
                    self._text(mavlink.MAV_SEVERITY_WARNING, f"unknown parameter {msg.param_id}"),
                    addr,
                )
            ]
        return [(self._param_value(name), addr)]

    def _on_param_set(self, msg: Any, addr: Address) -> Outgoing:
        refusal = self.params.set(msg.param_id, msg.param_value)
        if refusal is not None:
            self.counters.bad_value += 1
            out = [(self._text(mavlink.MAV_SEVERITY_WARNING, refusal), addr)]
            if self.params.get(msg.param_id) is not None:
                out.append((self._param_value(msg.param_id), addr))
            return out
        p = self.params
        self.plant.set_param_faults(
            int(p.get("SIM_ENGINE_FAIL") or 0),
            float(p.get("SIM_ENGINE_MUL") or 0.0),
            p.motor_losses(),
        )
        return self._broadcast(self._param_value(msg.param_id))

    def _on_command(self, msg: Any, addr: Address) -> Outgoing:
        if msg.command != mavlink.MAV_CMD_INJECT_FAILURE:
            return [(self._ack(msg.command, mavlink.MAV_RESULT_UNSUPPORTED), addr)]
        values = (msg.param1, msg.param2, msg.param3)
        if not all(math.isfinite(v) for v in values):
            self.counters.bad_value += 1
            return [(self._ack(msg.command, mavlink.MAV_RESULT_DENIED), addr)]
        unit, kind, instance = (round(v) for v in values)
        if unit != mavlink.FAILURE_UNIT_SYSTEM_MOTOR or kind not in (
            mavlink.FAILURE_TYPE_OK,
            mavlink.FAILURE_TYPE_OFF,
        ):
            return [(self._ack(msg.command, mavlink.MAV_RESULT_UNSUPPORTED), addr)]
        if not 0 <= instance <= 4:
            self.counters.bad_value += 1
            return [(self._ack(msg.command, mavlink.MAV_RESULT_DENIED), addr)]
        off = kind == mavlink.FAILURE_TYPE_OFF
        self.plant.inject(instance, off)
        which = "all motors" if instance == 0 else f"motor {instance}"
        text = f"inject failure: {which} {'OFF' if off else 'OK'}"
        ack = (self._ack(msg.command, mavlink.MAV_RESULT_ACCEPTED), addr)
        return [ack, *self._broadcast(self._text(mavlink.MAV_SEVERITY_WARNING, text))]

    # ---- time ----------------------------------------------------------------------

    def on_tick(self, now_s: float) -> Outgoing:
        """Wall-clock housekeeping; in real time also the 200 Hz physics step."""
        self.peers = {a: t for a, t in self.peers.items() if now_s - t < PEER_EXPIRY_S}
        out: Outgoing = []
        if self.mode is TimeMode.REALTIME:
            out.extend(self._check_link(now_s))
            out.extend(self._broadcast(self._advance()))
        # In lockstep the answers carry a heartbeat every simulated second; the wall-clock
        # one is only for an idle plant, so a run's frames do not depend on its speed.
        idle = (
            self.mode is TimeMode.REALTIME or now_s - self._last_step_wall_s >= HEARTBEAT_PERIOD_S
        )
        if idle and now_s - self._last_heartbeat_wall_s >= HEARTBEAT_PERIOD_S:
            self._last_heartbeat_wall_s = now_s
            out.extend(self._broadcast(telemetry.heartbeat_frame(self.codec)))
        if self._last_report_wall_s is None:
            self._last_report_wall_s = now_s
        elif now_s - self._last_report_wall_s >= self.options.report_period_s:
            self._last_report_wall_s = now_s
            if self.counters.total() != self._reported_total:
                self._reported_total = self.counters.total()
                out.extend(
                    self._broadcast(
                        self._text(
                            mavlink.MAV_SEVERITY_WARNING, "bad input: " + self.bad_input_text()
                        )
                    )
                )
        return out

    def bad_input_text(self) -> str:
        c = self.counters
        return (
            f"crc={c.bad_crc} junk={c.garbage} id={c.unknown_id} "
            f"foreign={c.foreign} clamp={c.pwm_clamped} val={c.bad_value} sig={c.bad_signature}"
        )

    def _check_link(self, now_s: float) -> Outgoing:
        if self._last_cmd_wall_s is None or self.link_lost:
            return []
        silent_s = now_s - self._last_cmd_wall_s
        if silent_s <= self.options.link_timeout_s:
            return []
        self.link_lost = True
        fs = self.options.failsafe
        if fs is Failsafe.HOVER:
            h = self.plant.params.hover_pwm_norm
            self.command = (h, h, h, h)
        elif fs is Failsafe.CUT:
            self.command = (0.0, 0.0, 0.0, 0.0)
        text = f"link lost: no command for {silent_s:.2f}s, failsafe {fs.value}"
        return self._broadcast(self._text(mavlink.MAV_SEVERITY_CRITICAL, text))

    def _advance(self) -> bytes:
        """Step the physics one period under the held command and encode the answer."""
        self.plant.step(self.command)
        self.steps += 1
        self._frames = self._state_frames()
        return b"".join(self._frames)

    def _answer(self) -> bytes:
        """The last state again (the same frames; signed afresh, or they would be replays)."""
        if self.signing:
            return b"".join(resign(self.codec, f) for f in self._frames)
        return b"".join(self._frames)

    def _state_frames(self) -> list[bytes]:
        p = self.plant
        frames = telemetry.state_frames(self.codec, p.t_us, p.measure())
        if self.params.get("SIM_TRUTH"):
            frames.append(telemetry.truth_state_frame(self.codec, p.t_us, p.state))
            loss = p.true_loss()
            if (
                loss != self._last_truth_loss
                or p.t_us - self._last_truth_loss_us >= TRUTH_LOSS_PERIOD_US
            ):
                self._last_truth_loss, self._last_truth_loss_us = loss, p.t_us
                frames.extend(telemetry.truth_loss_frames(self.codec, p.t_us, loss))
        if self.mode is TimeMode.LOCKSTEP and p.t_us % 1_000_000 == 0:
            frames.append(telemetry.heartbeat_frame(self.codec))
        return frames

    # ---- helpers -------------------------------------------------------------------

    def _broadcast(self, frame: bytes) -> Outgoing:
        return [(frame, addr) for addr in self.peers]

    def _text(self, severity: int, text: str) -> bytes:
        return telemetry.statustext_frame(self.codec, severity, text)

    def _ack(self, command: int, result: int) -> bytes:
        return self.codec.command_ack_encode(command, result).pack(self.codec)

    def _param_value(self, name: str) -> bytes:
        value = self.params.get(name) or 0.0
        ptype = (
            mavlink.MAV_PARAM_TYPE_INT32
            if self.params.is_integer(name)
            else mavlink.MAV_PARAM_TYPE_REAL32
        )
        return self.codec.param_value_encode(
            name.encode(), value, ptype, len(self.params), self.params.index_of(name)
        ).pack(self.codec)
