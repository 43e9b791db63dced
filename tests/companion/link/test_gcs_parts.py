"""The ground-station port's pure parts: targets, the tangent plane, streams, missions."""

from __future__ import annotations

import math
from typing import Any

import pytest
from pymavlink import mavextra

from companion.geodesy import TangentPlane
from companion.link.codec import mavlink, new_codec, parse_datagram
from companion.link.gcs_mission import MissionTransfer, item_from, waypoint
from companion.link.gcs_streams import DEFAULT_INTERVAL_MS, Streams
from companion.link.gcs_targets import global_int_target, local_target, reposition_goal
from companion.requests import Waypoint

M = mavlink
PLANE = TangentPlane(45.4953, -73.5779, 40.0)
POSITION_ONLY = 3576  # what MAVProxy's `position` sends
HERE = (1.0, 2.0, -0.5)


def codec() -> Any:
    return new_codec(255, 190)


def from_gcs(msg: Any) -> Any:
    """``msg`` as it arrives from the ground station (255, 190): packed and parsed."""
    return parse_datagram(new_codec(1, 1), msg.pack(codec()))[0][0]


def local(frame: int, x: float, y: float, z: float, mask: int = POSITION_ONLY) -> Any:
    return codec().set_position_target_local_ned_encode(
        0, 1, 1, frame, mask, x, y, z, 0, 0, 0, 0, 0, 0, 0, 0
    )


@pytest.mark.parametrize(
    ("frame", "yaw_deg", "want"),
    [
        (M.MAV_FRAME_LOCAL_NED, 90.0, (0.6, -0.9, -0.9)),  # from the origin
        (M.MAV_FRAME_BODY_NED, 90.0, (0.6, -0.9, -0.9)),  # ArduPilot: positions as LOCAL_NED
        (M.MAV_FRAME_LOCAL_OFFSET_NED, 90.0, (1.6, 1.1, -1.4)),  # from where it is
        (M.MAV_FRAME_BODY_OFFSET_NED, 0.0, (1.6, 1.1, -1.4)),  # heading north: as 7
        (M.MAV_FRAME_BODY_OFFSET_NED, 90.0, (1.9, 2.6, -1.4)),  # heading east: fwd = east
    ],
)
def test_local_targets_read_as_ardupilot_reads_them(frame: int, yaw_deg: float, want: Any) -> None:
    got = local_target(local(frame, 0.6, -0.9, -0.9), HERE, math.radians(yaw_deg))
    assert got == pytest.approx(want)


def test_a_local_target_without_a_position_or_in_another_frame_is_refused_with_why() -> None:
    velocity_only = 4039  # MAVProxy's `velocity`
    assert "no position" in str(local_target(local(1, 0, 0, 0, velocity_only), HERE, 0.0))
    assert "frame 6 not supported" in str(local_target(local(6, 0, 0, -1), HERE, 0.0))
    assert "non-finite" in str(local_target(local(1, math.nan, 0, -1), HERE, 0.0))


def test_the_tangent_plane_matches_pymavlinks_flat_earth_and_inverts() -> None:
    lat, lon, alt = PLANE.to_global(30.0, -40.0, -2.0)
    ref_lat, ref_lon = mavextra.gps_offset(PLANE.lat_deg, PLANE.lon_deg, -40.0, 30.0)
    assert (lat, lon) == pytest.approx((ref_lat, ref_lon), abs=1e-8)  # 1 mm (great circle)
    assert alt == 42.0
    assert PLANE.to_local(lat, lon, alt) == pytest.approx((30.0, -40.0, -2.0), abs=1e-9)


def test_global_targets_and_go_to_location_go_through_the_plane() -> None:
    lat, lon, _ = PLANE.to_global(0.8, -0.6, -0.7)
    c = codec()
    amsl = c.set_position_target_global_int_encode(
        0, 1, 1, M.MAV_FRAME_GLOBAL_INT, POSITION_ONLY, round(lat * 1e7), round(lon * 1e7),
        40.7, 0, 0, 0, 0, 0, 0, 0, 0,
    )  # fmt: skip
    assert global_int_target(amsl, PLANE, HERE) == pytest.approx((0.8, -0.6, -0.7), abs=0.01)
    rel = c.set_position_target_global_int_encode(
        0, 1, 1, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, POSITION_ONLY, round(lat * 1e7),
        round(lon * 1e7), 1.2, 0, 0, 0, 0, 0, 0, 0, 0,
    )  # fmt: skip
    assert global_int_target(rel, PLANE, HERE)[2] == pytest.approx(-1.2)
    # QGroundControl's "go to location": COMMAND_INT, frame GLOBAL, the current altitude
    qgc = c.command_int_encode(
        1, 1, M.MAV_FRAME_GLOBAL, M.MAV_CMD_DO_REPOSITION, 0, 0, -1, 1, 0, math.nan,
        round(lat * 1e7), round(lon * 1e7), 40.5,
    )  # fmt: skip
    assert reposition_goal(qgc, PLANE, HERE) == pytest.approx((0.8, -0.6, -0.5), abs=0.01)
    keep = c.command_long_encode(
        1, 1, M.MAV_CMD_DO_REPOSITION, 0, -1, 1, 0, math.nan, lat, lon, math.nan
    )
    assert reposition_goal(keep, PLANE, HERE) == pytest.approx((0.8, -0.6, HERE[2]), abs=0.01)
    terrain = c.command_int_encode(
        1, 1, M.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT, M.MAV_CMD_DO_REPOSITION, 0, 0, -1, 1, 0, 0,
        round(lat * 1e7), round(lon * 1e7), 1.0,
    )  # fmt: skip
    assert "frame 11 not supported" in str(reposition_goal(terrain, PLANE, HERE))


def test_streams_default_rates_groups_and_single_intervals() -> None:
    s = Streams(5)
    sent = [m for t in range(0, 1000, 5) for m in s.due(t)]
    assert sent.count(M.MAVLINK_MSG_ID_ATTITUDE) == 50
    assert sent.count(M.MAVLINK_MSG_ID_SYS_STATUS) == 1
    assert s.request_stream(M.MAV_DATA_STREAM_ALL, 4, True)  # what MAVProxy asks on connect
    assert s.interval_ms[M.MAVLINK_MSG_ID_ATTITUDE] == 250
    assert s.interval_ms[M.MAVLINK_MSG_ID_HOME_POSITION] == 1000  # not in a group
    assert s.request_stream(M.MAV_DATA_STREAM_POSITION, 0, True)  # rate 0: off
    assert s.interval_ms[M.MAVLINK_MSG_ID_LOCAL_POSITION_NED] == 0
    assert not s.request_stream(99, 4, True)
    assert s.set_interval(M.MAVLINK_MSG_ID_ATTITUDE, 1000)  # 1 kHz: the telemetry's 200 Hz
    assert s.interval_ms[M.MAVLINK_MSG_ID_ATTITUDE] == 5
    assert s.set_interval(M.MAVLINK_MSG_ID_ATTITUDE, 0)
    assert (
        s.interval_ms[M.MAVLINK_MSG_ID_ATTITUDE] == DEFAULT_INTERVAL_MS[M.MAVLINK_MSG_ID_ATTITUDE]
    )
    assert not s.set_interval(M.MAVLINK_MSG_ID_VFR_HUD, 100000)


class Wire:
    """What the port sent, decoded."""

    def __init__(self) -> None:
        self.codec = new_codec(1, 1)
        self.peer = new_codec(255, 190)
        self.sent: list[Any] = []

    def send(self, msg: Any) -> None:
        self.sent.extend(parse_datagram(self.peer, msg.pack(self.codec))[0])


def item(seq: int, n: float, e: float, d: float, **kw: Any) -> Any:
    lat, lon, _ = PLANE.to_global(n, e, d)
    return codec().mission_item_int_encode(
        1, 1, seq, kw.get("frame", M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT), kw.get("command", 16),
        0, 1, 0.5, 0.05, 0, 0, round(lat * 1e7), round(lon * 1e7), -d,
    )  # fmt: skip


def test_a_mission_upload_asks_for_each_item_again_after_a_loss_and_reads_back() -> None:
    wire = Wire()
    t = MissionTransfer(wire.codec, wire.send, PLANE)
    assert t.count(from_gcs(codec().mission_count_encode(1, 1, 2, 0)), 0.0) is None
    assert [(m.get_type(), m.seq, m.target_system) for m in wire.sent] == [
        ("MISSION_REQUEST_INT", 0, 255)
    ]
    assert t.item(from_gcs(item(0, 0.5, 0.5, -0.8)), 0.1) is None
    t.tick(0.5)  # item 1 was asked for 0.4 s ago: wait
    t.tick(1.2)  # lost: asked again
    assert [m.seq for m in wire.sent if m.get_type() == "MISSION_REQUEST_INT"] == [0, 1, 1]
    got = t.item(from_gcs(item(1, 0.5, -0.5, -0.8)), 1.3)
    assert got is not None and len(got) == 2
    w = waypoint(got[1], PLANE)
    assert isinstance(w, Waypoint) and w.seq == 1 and w.hold_s == 0.5
    assert w.goal_ned_m == pytest.approx((0.5, -0.5, -0.8), abs=0.01)
    assert w.radius_m == pytest.approx(0.05)
    t.items = got
    t.request_list(from_gcs(codec().mission_request_list_encode(1, 1, 0)))
    t.request_item(from_gcs(codec().mission_request_int_encode(1, 1, 1, 0)))
    count, back = wire.sent[-2:]
    assert count.count == 2 and back.get_type() == "MISSION_ITEM_INT" and back.x == got[1].x


def test_a_mission_item_the_vehicle_cannot_fly_is_named() -> None:
    loiter = waypoint(item_from(item(0, 1, 1, -1, command=17)), PLANE)
    assert loiter[0] == M.MAV_MISSION_UNSUPPORTED and "command 17" in loiter[1]  # type: ignore[index]
    terrain = waypoint(
        item_from(item(0, 1, 1, -1, frame=M.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT)), PLANE
    )
    assert terrain[0] == M.MAV_MISSION_UNSUPPORTED_FRAME  # type: ignore[index]
    local = codec().mission_item_int_encode(1, 1, 0, 1, 16, 0, 1, 0, 0, 0, 0, 5000, -7000, -0.9)
    w = waypoint(item_from(local), PLANE)  # LOCAL_NED: x, y in 1e-4 m
    assert isinstance(w, Waypoint) and w.goal_ned_m == pytest.approx((0.5, -0.7, -0.9))


def test_an_upload_that_stops_is_given_up_and_said_so() -> None:
    wire = Wire()
    t = MissionTransfer(wire.codec, wire.send, PLANE)
    t.count(from_gcs(codec().mission_count_encode(1, 1, 1, 0)), 0.0)
    for k in range(1, 8):
        t.tick(float(k) * 1.01)
    assert [m.get_type() for m in wire.sent].count("MISSION_REQUEST_INT") == 6
    assert wire.sent[-1].get_type() == "MISSION_ACK"
    assert wire.sent[-1].type == M.MAV_MISSION_OPERATION_CANCELLED and not t.uploading


def test_a_global_item_without_a_finite_altitude_is_invalid_not_on_the_ground() -> None:
    got = waypoint(item_from(item(0, 1.0, 1.0, math.nan)), PLANE)
    assert not isinstance(got, Waypoint) and got[0] == M.MAV_MISSION_INVALID
