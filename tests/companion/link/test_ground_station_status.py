"""What the port says of the vehicle's state (HEARTBEAT, SYS_STATUS) and how it answers
requests, on a memory link: one state at a time."""

from __future__ import annotations

from typing import Any

import numpy as np

from companion.core import CompanionCore
from companion.events import Event, EventKind
from companion.fdd.diagnosis import Diagnosis
from companion.link.codec import mavlink, new_codec, parse_datagram
from companion.link.ground_station import GroundStation, Pending, Refusal
from companion.requests import SetParam
from companion.scenario import CompanionScenario
from companion.state import state_vector

M = mavlink


class Memory:
    def __init__(self) -> None:
        self.sent: list[bytes] = []
        self.inbox: list[bytes] = []

    def send(self, data: bytes) -> None:
        self.sent.append(data)

    def recv_from(self, timeout_s: float) -> list[tuple[bytes, tuple[str, int]]]:
        out, self.inbox = [(d, ("127.0.0.1", 1)) for d in self.inbox], []
        return out

    def admit(self, addr: tuple[str, int]) -> None:
        self.has_peer = True

    has_peer = True


def port() -> tuple[GroundStation, Memory, CompanionCore]:
    link = Memory()
    gcs = GroundStation(link)  # type: ignore[arg-type]
    core = CompanionCore(CompanionScenario())
    x = state_vector((0.0, 0.0, 0.5), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    gcs.update(0, core, x, core.step(0.0, x))
    link.sent.clear()
    return gcs, link, core


def received(link: Memory, kind: str) -> list[Any]:
    peer = new_codec(255, 190)
    got = [m for data in link.sent for m in parse_datagram(peer, data)[0]]
    return [m for m in got if m.get_type() == kind]


def heartbeat(gcs: GroundStation, link: Memory) -> Any:
    gcs.heartbeat()
    return received(link, "HEARTBEAT")[-1]


def test_the_heartbeat_follows_the_vehicle_active_critical_emergency() -> None:
    gcs, link, core = port()
    hb = heartbeat(gcs, link)
    assert (hb.get_srcSystem(), hb.get_srcComponent()) == (1, 1)
    assert hb.system_status == M.MAV_STATE_ACTIVE and hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    core.diagnoser.history.append(Diagnosis(1.0, 1.2, (3,), (0.25,)))  # a diagnosed loss
    assert heartbeat(gcs, link).system_status == M.MAV_STATE_CRITICAL
    gcs._stream(M.MAVLINK_MSG_ID_SYS_STATUS)
    status = received(link, "SYS_STATUS")[-1]
    assert status.errors_count3 == 250 and status.onboard_control_sensors_health == 0
    core.crash.reason = "tilt"
    hb = heartbeat(gcs, link)
    assert hb.system_status == M.MAV_STATE_EMERGENCY
    assert not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED


def test_frames_carry_successive_sequence_numbers() -> None:
    gcs, link, _ = port()
    for _ in range(300):
        gcs.heartbeat()
    seqs = [m.get_seq() for m in received(link, "HEARTBEAT")]
    assert seqs == [(seqs[0] + k) % 256 for k in range(300)]


def test_a_param_set_is_answered_with_the_value_in_force() -> None:
    gcs, link, core = port()
    c = new_codec(255, 190)
    link.inbox = [c.param_set_encode(1, 1, b"RPL_RESERVE", 0.08, 9).pack(c)]
    (pending,) = gcs.poll()
    assert isinstance(pending, Pending) and pending.request == SetParam("RPL_RESERVE", 0.08)
    refused = Event(0.0, EventKind.REQUEST_REFUSED, "param refused: moving")
    pending.reply(refused)  # refused: the old value
    assert received(link, "PARAM_VALUE")[-1].param_value == np.float32(0.06)
    pending.reply(core.request(0.0, pending.request))
    value = received(link, "PARAM_VALUE")[-1]
    assert value.param_id == "RPL_RESERVE" and value.param_value == np.float32(0.08)
    link.inbox = [c.param_set_encode(1, 1, b"NO_SUCH", 1.0, 9).pack(c)]
    assert gcs.poll() == []  # no PARAM_VALUE for a name that is not there, but a reason
    assert "no such parameter" in received(link, "STATUSTEXT")[-1].text


def test_unusable_targets_are_refused_with_what_and_why() -> None:
    gcs, link, _ = port()
    c = new_codec(255, 190)
    link.inbox = [
        c.set_position_target_local_ned_encode(
            0, 1, 1, 8, 4039, 0, 0, 0, 1.0, 0, 0, 0, 0, 0, 0, 0
        ).pack(c)
    ]
    (r,) = gcs.poll()
    assert isinstance(r, Refusal) and r.text.startswith("goal refused: the target has no position")


def test_with_nobody_listening_nothing_is_encoded_sent_or_recorded() -> None:
    gcs, link, core = port()
    link.has_peer = False  # type: ignore[misc]
    x = state_vector((0.0, 0.0, 0.5), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    for k in range(1, 400):
        gcs.update(5 * k, core, x, core.step(0.005 * k, x))
    gcs.heartbeat()
    gcs.text("nobody hears this")
    assert link.sent == []
    link.has_peer = True  # type: ignore[misc]
    gcs.update(2000, core, x, core.step(2.0, x))
    assert {m.get_type() for m in received(link, "ATTITUDE")} == {"ATTITUDE"}


def test_the_first_datagram_from_a_new_ground_station_is_answered() -> None:
    gcs, link, _ = port()
    link.has_peer = False  # type: ignore[misc]  # nobody has spoken yet
    c = new_codec(255, 190)
    link.inbox = [
        c.command_long_encode(1, 1, M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 0, 1, 0, 0, 0, 0,
                              0, 0).pack(c)
    ]  # fmt: skip
    assert gcs.poll() == []
    ack = received(link, "COMMAND_ACK")
    assert [a.result for a in ack] == [M.MAV_RESULT_ACCEPTED]
    assert received(link, "AUTOPILOT_VERSION")


def test_a_state_far_off_any_map_still_packs_and_no_mission_is_65535() -> None:
    gcs, link, core = port()
    x = state_vector((3e38, -3e38, 3e38), (1e30, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    gcs.update(1000, core, x, core.step(1.0, x))
    pos = received(link, "GLOBAL_POSITION_INT")[-1]
    assert pos.lat == 2**31 - 1 and pos.vx == 32767
    assert received(link, "MISSION_CURRENT")[-1].total == 65535
