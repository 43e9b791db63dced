"""The plant as a real process, flown by pymavlink over UDP loopback (issue 2)."""

from __future__ import annotations

import math
import socket
import time
from pathlib import Path
from typing import Any

import pytest

from tests.integration.conftest import Client

HOVER_US = 1572


def fly(port: int, steps: int, pwm: tuple[int, int, int, int] = (HOVER_US,) * 4) -> list[tuple]:
    c = Client(port)
    try:
        out = []
        for k in range(steps):
            att, pos = c.step(k * 5000, pwm)
            out.append(
                (
                    att.time_boot_ms,
                    att.roll,
                    att.pitch,
                    att.yaw,
                    att.rollspeed,
                    pos.x,
                    pos.y,
                    pos.z,
                    pos.vx,
                    pos.vy,
                    pos.vz,
                )
            )
        return out
    finally:
        c.close()


def test_lockstep_is_deterministic_per_seed(sitl_factory: Any) -> None:
    a = fly(sitl_factory("--seed", "5").port, 300, (1580, 1570, 1575, 1572))
    b = fly(sitl_factory("--seed", "5").port, 300, (1580, 1570, 1575, 1572))
    c = fly(sitl_factory("--seed", "6").port, 300, (1580, 1570, 1575, 1572))
    assert a == b
    assert [r[0] for r in a] == [5 * (k + 1) for k in range(300)]
    assert a != c
    # Different seeds differ only by sensor noise: millimetres, not trajectories.
    assert max(abs(ra[5] - rc[5]) for ra, rc in zip(a, c, strict=True)) < 0.01


def test_a_plant_that_polls_for_commands_flies_the_same_frames(sitl_factory: Any) -> None:
    """``--poll-us`` (a plant with a CPU of its own) changes when it wakes, not what it sends."""
    pwm = (1580, 1570, 1575, 1572)
    polling = fly(sitl_factory("--seed", "5", "--poll-us", "2000").port, 300, pwm)
    assert polling == fly(sitl_factory("--seed", "5").port, 300, pwm)


def test_scheduled_fault_from_scenario(sitl_factory: Any, tmp_path: Path) -> None:
    sc = tmp_path / "f.toml"
    sc.write_text('name = "f"\n[[faults]]\nmotor = 2\nloss = 0.3\nat_s = 0.5\n')
    p = sitl_factory("--scenario", str(sc))
    c = Client(p.port)
    truth: dict[int, float] = {}
    for k in range(150):
        c.mav.servo_output_raw_send(k * 5000, 0, *(HOVER_US,) * 4, 0, 0, 0, 0)
        while (
            m := c.conn.recv_match(
                type=["NAMED_VALUE_FLOAT", "ATTITUDE"], blocking=True, timeout=2.0
            )
        ) is not None:
            if m.get_type() == "NAMED_VALUE_FLOAT" and m.name == "W_TRUE2":
                truth[m.time_boot_ms] = m.value
            if m.get_type() == "ATTITUDE" and m.time_boot_ms == 5 * (k + 1):
                last = m
                break
    c.close()
    assert truth[400] == 0.0
    assert truth[500] == pytest.approx(0.3)
    assert last.pitch < -0.01  # motor 2 weak: motor 1 pitches the nose down


def test_param_set_engine_fail_and_protocol_round_trip(sitl_factory: Any) -> None:
    p = sitl_factory()
    gcs = Client(p.port, system=255, component=190)
    gcs.mav.param_request_list_send(1, 1)
    names = set()
    for _ in range(7):
        m = gcs.recv("PARAM_VALUE", 5.0)
        assert m is not None
        names.add(m.param_id)
    assert {"SIM_ENGINE_FAIL", "SIM_ENGINE_MUL", "SIM_MOT1_LOSS", "SIM_TRUTH"} <= names
    gcs.mav.param_set_send(1, 1, b"SIM_ENGINE_MUL", 0.6, 9)
    assert gcs.recv("PARAM_VALUE", 5.0, param_id="SIM_ENGINE_MUL").param_value == pytest.approx(0.6)
    gcs.mav.param_set_send(1, 1, b"SIM_ENGINE_FAIL", 8, 6)  # bit 3 = motor 4
    assert gcs.recv("PARAM_VALUE", 5.0, param_id="SIM_ENGINE_FAIL").param_value == 8
    gcs.mav.param_set_send(1, 1, b"SIM_MOT1_LOSS", 0.25, 9)
    gcs.recv("PARAM_VALUE", 5.0, param_id="SIM_MOT1_LOSS")
    gcs.mav.param_request_read_send(1, 1, b"SIM_ENGINE_MUL", -1)
    assert gcs.recv("PARAM_VALUE", 5.0).param_value == pytest.approx(0.6)
    fc = Client(p.port)
    fc.mav.servo_output_raw_send(0, 0, *(HOVER_US,) * 4, 0, 0, 0, 0)
    truth = {}
    while len(truth) < 4:
        m = fc.recv("NAMED_VALUE_FLOAT", 5.0)
        assert m is not None
        truth[m.name] = m.value
    assert truth["W_TRUE4"] == pytest.approx(0.4, abs=1e-6)
    assert truth["W_TRUE1"] == pytest.approx(0.25, abs=1e-6)
    assert truth["W_TRUE2"] == truth["W_TRUE3"] == 0.0
    gcs.close()
    fc.close()


def test_inject_failure_command(sitl_factory: Any) -> None:
    p = sitl_factory()
    gcs = Client(p.port, system=255, component=190)
    gcs.mav.command_long_send(1, 1, 420, 0, 101, 1, 3, 0, 0, 0, 0)  # motor 3 OFF
    ack = gcs.recv("COMMAND_ACK", 5.0)
    assert ack.command == 420 and ack.result == 0
    fc = Client(p.port)
    att = None
    for k in range(40):
        att, _ = fc.step(k * 5000, (HOVER_US,) * 4)
    assert att.roll < -0.05  # motor 4 alone: rolls left
    gcs.mav.command_long_send(1, 1, 420, 0, 101, 0, 0, 0, 0, 0, 0)  # all OK
    assert gcs.recv("COMMAND_ACK", 5.0).result == 0
    gcs.close()
    fc.close()


def test_bad_input_survives_is_counted_and_never_steps(sitl_factory: Any, tmp_path: Path) -> None:
    sc = tmp_path / "r.toml"
    sc.write_text("[sitl]\nreport_period_s = 0.2\n")
    p = sitl_factory("--scenario", str(sc))
    c = Client(p.port)
    c.step(0, (HOVER_US,) * 4)
    raw = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    frame = c.mav.servo_output_raw_encode(5000, 0, *(HOVER_US,) * 4, 0, 0, 0, 0).pack(c.mav)
    bad_crc = bytearray(frame)
    bad_crc[-2] ^= 0x55
    junk = [b"", b"\x00" * 300, b"hello plant", bytes(bad_crc), frame[:10], bytes(range(256))]
    for d in junk:
        raw.sendto(d, ("127.0.0.1", p.port))
    other = Client(p.port, system=7, component=191)
    other.mav.servo_output_raw_send(5000, 0, *(2000,) * 4, 0, 0, 0, 0)
    time.sleep(0.3)
    # Still alive, still at t = 5 ms: the next good command steps exactly once.
    att, _ = c.step(5000, (900, 2100, HOVER_US, HOVER_US))
    assert att.time_boot_ms == 10
    report = c.recv("STATUSTEXT", 5.0)
    assert report is not None and report.text.startswith("bad input:")
    assert "crc=1" in report.text and "foreign=1" in report.text
    raw.close()
    other.close()
    c.close()
    assert p.stop() == 0
    assert "bad_crc=1" in p.stderr and "pwm_clamped=2" in p.stderr and "foreign=1" in p.stderr
    assert "Traceback" not in p.stderr


def test_realtime_reports_link_loss_and_applies_failsafe(sitl_factory: Any) -> None:
    p = sitl_factory("--realtime", "--link-timeout-s", "0.2", "--failsafe", "cut")
    c = Client(p.port)
    start = time.monotonic()
    while time.monotonic() - start < 0.5:
        c.mav.servo_output_raw_send(0, 0, *(HOVER_US,) * 4, 0, 0, 0, 0)
        time.sleep(0.01)
    lost = c.recv("STATUSTEXT", 5.0)
    assert lost is not None and lost.text.startswith("link lost") and "failsafe cut" in lost.text
    # With the motors cut the vehicle falls from 0.5 m and lands (down -> 0).
    deadline = time.monotonic() + 10.0
    pos = None
    while time.monotonic() < deadline:
        pos = c.recv("LOCAL_POSITION_NED", 1.0)
        if pos is not None and pos.z > -0.01:
            break
    assert pos is not None and pos.z > -0.01
    c.mav.servo_output_raw_send(0, 0, *(HOVER_US,) * 4, 0, 0, 0, 0)
    back = c.recv("STATUSTEXT", 5.0)
    assert back is not None and back.text.startswith("link regained")
    c.close()


def test_realtime_runs_at_200_hz(sitl_factory: Any) -> None:
    p = sitl_factory("--realtime")
    c = Client(p.port)
    c.mav.heartbeat_send(18, 8, 0, 0, 4)
    first = c.recv("ATTITUDE", 5.0)
    t0 = time.monotonic()
    last = first
    while time.monotonic() - t0 < 1.0:
        last = c.recv("ATTITUDE", 1.0) or last
    sim_s = (last.time_boot_ms - first.time_boot_ms) / 1000.0
    assert math.isclose(sim_s, time.monotonic() - t0, abs_tol=0.3)
    c.close()


def test_bad_arguments_give_one_line(tmp_path: Path) -> None:
    import subprocess
    import sys

    bad = tmp_path / "bad.toml"
    bad.write_text("[vehicle]\nmass_kg = 'x'\n")
    for args in (
        ["--listen", "tcp:1.2.3.4"],
        ["--scenario", str(bad)],
        ["--nope"],
        ["--seed", "-1"],
        ["--failsafe", "pray"],
        ["--poll-us", "-5"],
        ["--poll-us", "60000"],
        ["--poll-us", "100", "--realtime"],
    ):
        r = subprocess.run(
            [sys.executable, "-m", "sitl", *args], capture_output=True, text=True, timeout=30
        )
        assert r.returncode == 2, args
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and "error" in lines[0] and "Traceback" not in r.stderr, r.stderr


def test_an_inherited_socket_is_listened_on_and_keeps_what_came_early() -> None:
    """``--listen-fd``: how ``qball-ftc run`` starts the plant and the companion side by
    side. A command sent before the plant process exists waits in the socket's queue and
    is answered: the period's state comes back, stepped once."""
    import subprocess
    import sys

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
        c = Client(port)
        c.mav.servo_output_raw_send(0, 0, *(HOVER_US,) * 4, 0, 0, 0, 0)  # nobody reads yet
        proc = subprocess.Popen(
            [sys.executable, "-m", "sitl", "--listen-fd", str(sock.fileno())],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            pass_fds=(sock.fileno(),),
        )
    try:
        assert proc.stdout is not None
        assert f"udpin:127.0.0.1:{port} " in proc.stdout.readline()
        att = c.recv("ATTITUDE", 10.0, time_boot_ms=5)
        assert att is not None  # the early command was kept and stepped the plant
        assert c.step(5000, (HOVER_US,) * 4)[0].time_boot_ms == 10
    finally:
        c.close()
        proc.terminate()
        proc.communicate(timeout=30)


def test_a_listen_fd_that_is_no_bound_udp_socket_is_one_line() -> None:
    import subprocess
    import sys

    tcp = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    unbound = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        for fd, why in ((99, "not an open socket"), (-1, "not a file descriptor"),
                        (tcp.fileno(), "not an IPv4 UDP socket"),
                        (unbound.fileno(), "not bound")):  # fmt: skip
            r = subprocess.run(
                [sys.executable, "-m", "sitl", "--listen-fd", str(fd)],
                capture_output=True,
                text=True,
                timeout=30,
                pass_fds=(tcp.fileno(), unbound.fileno()),
            )
            lines = r.stderr.strip().splitlines()
            assert r.returncode == 2 and len(lines) == 1 and why in lines[0], r.stderr
    finally:
        tcp.close()
        unbound.close()
