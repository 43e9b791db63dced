"""The ground-station port against what real ground stations send, over real UDP.

QGroundControl's connect sequence and "go to location" from a pymavlink client (as
QGroundControl sends them); the real MAVProxy driven through its command line.
"""

from __future__ import annotations

import itertools
import json
import math
import os
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest
from pymavlink import mavwp

from companion.geodesy import TangentPlane
from companion.link.codec import new_codec, parse_datagram
from companion.log.reader import messages
from companion.log.replay import GOAL_BESIDE, rerun
from companion.tunables import TUNABLES
from tests.integration.conftest import Client, companion, mavutil

M = mavutil.mavlink
ORIGIN = TangentPlane(45.4953, -73.5779, 40.0)  # the default [mission] origin_lla
EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def scenario(tmp_path: Path, extra: str = "") -> Path:
    path = tmp_path / "gcs.toml"
    path.write_text(
        f"""name = "gcs"
duration_s = 60.0
[mission]
start_ned_m = [0.0, 0.0, -0.5]
goal_ned_m = [0.0, 0.0, -0.5]
start_at_s = 100.0
{extra}"""
    )
    return path


def start(sitl_factory: Any, tmp_path: Path, sc: Path, duration_s: float) -> tuple[Any, int]:
    """Plant and companion in real time (the ground station acts as a person would);
    the companion records to ``tmp_path/run.mcap``. Returns it and its GCS port."""
    plant = sitl_factory("--scenario", str(sc), "--realtime")
    proc = companion(
        plant.port, tmp_path / "result.json", "--scenario", str(sc), "--gcs",
        "udpin:127.0.0.1:0", "--realtime", "--duration-s", str(duration_s),
        "--record", str(tmp_path / "run.mcap"),
    )  # fmt: skip
    assert proc.stdout is not None
    line = proc.stdout.readline()
    return proc, int(line.rsplit(":", 1)[1])


def finish(proc: Any, tmp_path: Path) -> dict[str, Any]:
    _, err = proc.communicate(timeout=180)
    assert proc.returncode == 0, err
    return json.loads((tmp_path / "result.json").read_text())


def command(gcs: Client, cmd: int, *params: float) -> Any:
    p = [*params, *[0.0] * (7 - len(params))]
    gcs.mav.command_long_send(1, 1, cmd, 0, *p)
    return gcs.recv("COMMAND_ACK", 10.0, command=cmd)


def until(gcs: Client, kind: str, ok: Any, timeout_s: float) -> Any:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        m = gcs.recv(kind, 1.0)
        if m is not None and ok(m):
            return m
    raise AssertionError(f"no {kind} as wanted within {timeout_s} s")


def median_gap_ms(gcs: Client, kind: str, n: int) -> float:
    """The median time between ``n`` successive ``kind`` (the first two, which may have
    been on their way before the rate changed, are dropped)."""
    stamps = [gcs.recv(kind, 3.0).time_boot_ms for _ in range(n + 2)][2:]
    return statistics.median(b - a for a, b in itertools.pairwise(stamps))


def test_what_qgroundcontrol_sends_on_connect_and_go_to_location(
    sitl_factory: Any, tmp_path: Path
) -> None:
    sc = scenario(
        tmp_path,
        '[[faults]]\nmotor = 2\nloss = 0.3\nat_s = 13.0\n[companion]\nmode = "ftc"\n',
    )
    proc, port = start(sitl_factory, tmp_path, sc, 26.0)
    gcs = Client(port, system=255, component=190)
    gcs.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, M.MAV_STATE_ACTIVE)
    hb = gcs.recv("HEARTBEAT", 10.0)
    assert (hb.get_srcSystem(), hb.get_srcComponent()) == (1, 1)
    assert (hb.type, hb.autopilot) == (M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_GENERIC)
    assert hb.system_status == M.MAV_STATE_ACTIVE and hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED

    # QGroundControl on connect: capabilities, protocol version, parameters, mission, home.
    ack = command(gcs, M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    assert ack.result == M.MAV_RESULT_ACCEPTED
    version = gcs.recv("AUTOPILOT_VERSION", 5.0)  # after its acknowledgement
    assert version.capabilities & M.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    assert version.capabilities & M.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    # PROTOCOL_VERSION is not in pymavlink's common dialect: QGroundControl then takes
    # MAVLink 2 from the frames themselves.
    ack = command(gcs, M.MAV_CMD_REQUEST_PROTOCOL_VERSION)
    assert ack.result == M.MAV_RESULT_UNSUPPORTED
    gcs.mav.param_request_list_send(1, 1)
    values = {}
    while len(values) < len(TUNABLES):
        v = gcs.recv("PARAM_VALUE", 5.0)
        assert v is not None, f"parameters missing: got {sorted(values)}"
        assert v.param_count == len(TUNABLES)
        values[v.param_index] = (v.param_id, v.param_value)
    assert sorted(values) == list(range(len(TUNABLES)))
    assert dict(values.values())["FDD_THRESH"] == pytest.approx(0.08)
    gcs.mav.mission_request_list_send(1, 1, M.MAV_MISSION_TYPE_MISSION)
    assert gcs.recv("MISSION_COUNT", 5.0).count == 0
    assert command(gcs, M.MAV_CMD_GET_HOME_POSITION).result == M.MAV_RESULT_ACCEPTED
    home = gcs.recv("HOME_POSITION", 5.0)
    assert (home.latitude, home.longitude, home.altitude) == (454953000, -735779000, 40000)
    origin = gcs.recv("GPS_GLOBAL_ORIGIN", 5.0)
    assert (origin.latitude, origin.longitude) == (454953000, -735779000)
    pos = gcs.recv("GLOBAL_POSITION_INT", 5.0)  # a map position, consistent with the truth
    assert abs(pos.lat - 454953000) < 20 and abs(pos.relative_alt - 500) < 20
    assert abs(pos.alt - 40500) < 20
    status = gcs.recv("SYS_STATUS", 5.0)
    assert status.onboard_control_sensors_health & M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    assert command(gcs, M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M.MAV_RESULT_UNSUPPORTED

    # "Go to location": COMMAND_INT DO_REPOSITION, frame GLOBAL, at the current altitude.
    lat, lon, _ = ORIGIN.to_global(0.8, -0.6, 0.0)
    gcs.mav.command_int_send(
        1, 1, M.MAV_FRAME_GLOBAL, M.MAV_CMD_DO_REPOSITION, 0, 0, -1,
        M.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE, 0, math.nan, round(lat * 1e7), round(lon * 1e7),
        pos.alt / 1000.0,
    )  # fmt: skip
    assert gcs.recv("COMMAND_ACK", 5.0, command=M.MAV_CMD_DO_REPOSITION).result == 0
    there = until(
        gcs, "LOCAL_POSITION_NED",
        lambda m: math.dist((m.x, m.y, m.z), (0.8, -0.6, -0.5)) < 0.03, 10.0,
    )  # fmt: skip
    assert there.time_boot_ms < 13000  # before the fault

    # Rates: ATTITUDE at 10 Hz on request (from the default 50 Hz).
    interval = command(gcs, M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, 100_000)
    assert interval.result == M.MAV_RESULT_ACCEPTED
    assert 90 <= median_gap_ms(gcs, "ATTITUDE", 12) <= 110  # 100 ms of the plant's time
    gcs.mav.request_data_stream_send(1, 1, M.MAV_DATA_STREAM_POSITION, 2, 1)
    assert 490 <= median_gap_ms(gcs, "GLOBAL_POSITION_INT", 5) <= 510

    # The fault: diagnosed -> CRITICAL, motor health off, the loss in errors_count2.
    critical = until(gcs, "HEARTBEAT", lambda m: m.system_status == M.MAV_STATE_CRITICAL, 12.0)
    assert critical is not None
    status = until(gcs, "SYS_STATUS", lambda m: m.errors_count2 > 0, 5.0)
    assert not status.onboard_control_sensors_health & M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    assert 240 <= status.errors_count2 <= 360  # 30 % loss, in 0.1 %
    assert status.errors_count1 == status.errors_count3 == status.errors_count4 == 0

    # Back where it was sent (the fault pushed it off), land there; then the motors are
    # off, and there is nothing left to terminate.
    until(
        gcs, "LOCAL_POSITION_NED",
        lambda m: math.dist((m.x, m.y, m.z), (0.8, -0.6, -0.5)) < 0.03, 8.0,
    )  # fmt: skip
    assert command(gcs, M.MAV_CMD_NAV_LAND).result == M.MAV_RESULT_ACCEPTED
    down = until(gcs, "HEARTBEAT", lambda m: m.system_status == M.MAV_STATE_STANDBY, 10.0)
    assert not down.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    low = gcs.recv("LOCAL_POSITION_NED", 2.0)
    assert low.z > -0.01 and math.dist((low.x, low.y), (0.8, -0.6)) < 0.04
    ack = command(gcs, M.MAV_CMD_DO_FLIGHTTERMINATION, 1)
    assert ack.result == M.MAV_RESULT_DENIED
    gcs.close()
    r = finish(proc, tmp_path)
    assert r["crashed"] is False and r["diagnosed_motor"] == 2
    said = [m.json() for m in messages(tmp_path / "run.mcap", ("/companion/decision",))]
    kinds = [d["kind"] for d in said]
    assert kinds.count("goal_request") == 1 and "landed" in kinds and "gcs_request" in kinds
    (land,) = [d for d in said if d["kind"] == "gcs_request" and "landing at" in d["text"]]
    assert GOAL_BESIDE.search(land["text"]), land  # after the fault: planned beside the loop
    assert rerun(tmp_path / "run.mcap").differences == []  # the requests replay exactly


def mavproxy() -> str:
    exe = shutil.which("mavproxy.py", path=str(Path(sys.executable).parent)) or shutil.which(
        "mavproxy.py"
    )
    assert exe is not None, (
        "MAVProxy is not installed: pip install --no-deps 'MAVProxy==1.8.75' (see README)"
    )
    return exe


def test_mavproxy_flies_position_param_and_a_mission(sitl_factory: Any, tmp_path: Path) -> None:
    """The README's commands: examples/hover.toml, then MAVProxy's `param show`, `param
    set`, `position`, `wp load examples/square.waypoints` and `long MISSION_START`."""
    sc = EXAMPLES / "hover.toml"
    loader = mavwp.MAVWPLoader()
    loader.load(str(EXAMPLES / "square.waypoints"))
    points = [
        ORIGIN.to_local(w.x, w.y, ORIGIN.alt_m + w.z)
        for w in (loader.wp(k) for k in range(loader.count()))
    ]
    shutil.copy(EXAMPLES / "square.waypoints", tmp_path)
    proc, port = start(sitl_factory, tmp_path, sc, 36.0)
    script = [
        (6.0, "param show FDD*"),
        (1.0, "param set RPL_RESERVE 0.05"),
        (1.5, "position 0.6 -0.9 -0.9"),
        (5.0, "wp load square.waypoints"),
        (2.0, "long MISSION_START 0 0"),
        (14.0, "long DO_FLIGHTTERMINATION 1"),
    ]
    mp = subprocess.Popen(
        [
            mavproxy(), f"--master=udpout:127.0.0.1:{port}",
            "--default-modules=param,wp,cmdlong,misc,mode", f"--state-basedir={tmp_path}",
        ],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        cwd=tmp_path, env=dict(os.environ, PYTHONUNBUFFERED="1"),
    )  # fmt: skip
    assert mp.stdin is not None
    for wait_s, line in script:
        time.sleep(wait_s)
        mp.stdin.write(line + "\n")
        mp.stdin.flush()
    time.sleep(2.0)
    mp.stdin.write("exit\n")
    mp.stdin.flush()
    try:
        out, _ = mp.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        mp.kill()
        out, _ = mp.communicate()
    r = finish(proc, tmp_path)
    assert "FDD_THRESH       0.0799" in out, out  # param show
    assert "param RPL_RESERVE 0.06 -> 0.05" in out, out  # param set, and its event
    assert "goal accepted" in out and "Got MISSION_ACK: TYPE_MISSION: ACCEPTED" in out, out
    assert "Got COMMAND_ACK: MISSION_START: ACCEPTED" in out and "mission complete" in out, out
    assert "Got COMMAND_ACK: DO_FLIGHTTERMINATION: ACCEPTED" in out, out
    assert "flight terminated: motors cut" in out, out
    assert r["crashed"] is False  # a termination is asked for, not a loss of control

    # The raw frames from the plant show each goal flown: the vehicle was there.
    log = tmp_path / "run.mcap"
    codec, seen = new_codec(), []
    for m in messages(log, ("/mavlink/plant_to_companion",)):
        for f in parse_datagram(codec, m.data)[0]:
            if f.get_type() == "LOCAL_POSITION_NED":
                seen.append((f.x, f.y, f.z))
    for goal in [(0.6, -0.9, -0.9), *points]:
        closest = min(math.dist(p, goal) for p in seen)
        assert closest < 0.03, (goal, closest)
    decisions = [m.json() for m in messages(log, ("/companion/decision",))]
    requests = [d["request"]["type"] for d in decisions if d["kind"] == "gcs_request"]
    assert requests == ["param_set", "upload_route", "start_route", "terminate"], requests
    (started,) = [d for d in decisions if d["kind"] == "gcs_request" and "item 0" in d["text"]]
    assert GOAL_BESIDE.search(started["text"]), started  # planned beside the loop
    assert [d["seq"] for d in decisions if d["kind"] == "waypoint_reached"] == [0, 1, 2, 3]
    to_gcs = [
        f
        for m in messages(log, ("/mavlink/gcs",))
        if m.direction == "companion_to_gcs"
        for f in parse_datagram(new_codec(255, 190), m.data)[0]
    ]
    reached = [f.seq for f in to_gcs if f.get_type() == "MISSION_ITEM_REACHED"]
    assert reached == [0, 1, 2, 3], reached  # what the ground station was told
    assert rerun(log).differences == []
