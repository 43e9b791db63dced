"""The log (issue 6): MCAP read back, crash recovery, replay, tlog export, report."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path
from typing import Any

import pytest
from mcap.reader import make_reader

from companion.log.reader import recover
from tests.integration.conftest import ROOT, fly

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

SATURATING = ROOT / "scenarios" / "saturating.toml"


def recorded_flight(
    sitl_factory: Any, tmp_path: Path, name: str = "run"
) -> tuple[Path, dict[str, Any]]:
    log = tmp_path / f"{name}.mcap"
    r = fly(
        sitl_factory,
        tmp_path,
        SATURATING,
        "--mode",
        "ftc+replan",
        "--duration-s",
        "8",
        "--record",
        str(log),
        name=name,
    )
    return log, r


def qball_ftc(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "companion.cli.main", *args],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=ROOT,
    )


def test_the_log_holds_every_frame_and_decision(sitl_factory: Any, tmp_path: Path) -> None:
    log, r = recorded_flight(sitl_factory, tmp_path)
    with open(log, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None
        counts = summary.statistics.channel_message_counts
        for ch in summary.channels.values():
            if ch.message_encoding == "mavlink":
                assert ch.schema_id == 0 and ch.metadata["dialect"] == "common"
            else:
                assert ch.message_encoding == "json" and ch.schema_id in summary.schemas
        by_topic: dict[str, int] = {}
        for ch in summary.channels.values():
            by_topic[ch.topic + ch.metadata.get("direction", "")] = counts.get(ch.id, 0)
        assert by_topic["/mavlink/plant_to_companionplant_to_companion"] == r["frames_from_plant"]
        assert by_topic["/mavlink/companion_to_plantcompanion_to_plant"] == r["frames_to_plant"]
        for topic in (
            "/vehicle/state",
            "/vehicle/pose",
            "/companion/reference",
            "/companion/fdd",
            "/companion/control",
            "/companion/reference_pose",
        ):
            assert by_topic[topic] == r["steps"]
        assert by_topic["/companion/decision"] >= 4 and by_topic["/truth/fault"] > 0
        codec = mavlink.MAVLink(None)
        kinds = set()
        for _, _ch, msg in reader.iter_messages(
            topics=["/mavlink/plant_to_companion", "/mavlink/companion_to_plant"]
        ):
            decoded = codec.parse_buffer(msg.data) or []
            assert len(decoded) == 1 and decoded[0].get_msgbuf() == msg.data
            kinds.add(decoded[0].get_type())
        assert {"ATTITUDE", "LOCAL_POSITION_NED", "SERVO_OUTPUT_RAW", "HEARTBEAT"} <= kinds
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
    assert "[mission]" in meta["scenario"]["toml"] and meta["versions"]["mode"] == "ftc+replan"
    assert json.loads(meta["summary"]["json"])["replanned"] is True
    assert meta["recorder"]["dropped_records"] == "0" and r["recorder_dropped"] == 0


def test_lockstep_logs_are_bit_identical(sitl_factory: Any, tmp_path: Path) -> None:
    a, _ = recorded_flight(sitl_factory, tmp_path, "a")
    b, _ = recorded_flight(sitl_factory, tmp_path, "b")
    assert a.read_bytes() == b.read_bytes()


@pytest.mark.parametrize("kill_after_s", [2.2, 3.45, 4.7])
def test_a_killed_recorder_loses_at_most_half_a_second(
    sitl_factory: Any, tmp_path: Path, kill_after_s: float
) -> None:
    plant = sitl_factory("--scenario", str(SATURATING), "--realtime")
    log = tmp_path / "killed.mcap"
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "companion.cli.companion",
            "--plant",
            f"udpout:127.0.0.1:{plant.port}",
            "--scenario",
            str(SATURATING),
            "--realtime",
            "--quiet",
            "--record",
            str(log),
        ],
        env=env,
        cwd=ROOT,
        start_new_session=True,
    )
    time.sleep(kill_after_s)
    killed_ns = time.time_ns()
    os.killpg(proc.pid, signal.SIGKILL)  # the companion and its writer process, at once
    proc.wait()
    with pytest.raises(Exception), open(log, "rb") as f:  # noqa: B017 - no index: any error
        list(make_reader(f).iter_messages())
    fixed = tmp_path / "fixed.mcap"
    r = qball_ftc("recover", str(log), str(fixed))
    assert r.returncode == 0, r.stderr
    info = recover(log, tmp_path / "again.mcap")
    assert not info.complete and info.messages > 1000
    assert killed_ns - info.last_log_ns < 500_000_000  # at most the last half second lost
    with open(fixed, "rb") as f:
        reader = make_reader(f)
        assert reader.get_summary() is not None
        assert sum(1 for _ in reader.iter_messages()) == info.messages


def test_replay_reproduces_and_reports_a_changed_parameter(
    sitl_factory: Any, tmp_path: Path
) -> None:
    log, _ = recorded_flight(sitl_factory, tmp_path)
    same = qball_ftc("replay", str(log), "--rerun")
    assert same.returncode == 0, same.stderr
    assert same.stdout.startswith("identical: 1600 steps")
    changed = qball_ftc("replay", str(log), "--rerun", "--set", "companion.fdd.threshold=0.2")
    assert changed.returncode == 1
    # Detection moves; the diagnosis (and so every command) does not: exactly that is reported.
    assert "DIFFERENT: 2 difference(s)" in changed.stdout and "fault detected" in changed.stdout
    slower = qball_ftc("replay", str(log), "--rerun", "--set", "mission.rho=0.85")
    assert slower.returncode == 1
    # rho changes the decision at t_r (its bounds) and the move planned at 5 s, so commands.
    assert "t=   4.440 s  events" in slower.stdout and "servo1_raw" in slower.stdout


def test_tlog_export_reads_back_with_pymavlink(sitl_factory: Any, tmp_path: Path) -> None:
    log, r = recorded_flight(sitl_factory, tmp_path)
    tlog = tmp_path / "run.tlog"
    out = qball_ftc("export-tlog", str(log), str(tlog))
    assert out.returncode == 0, out.stderr
    expected = []
    with open(log, "rb") as f:
        for _, _ch, msg in make_reader(f).iter_messages(
            log_time_order=True,
            topics=["/mavlink/plant_to_companion", "/mavlink/companion_to_plant", "/mavlink/gcs"],
        ):
            expected.append((msg.log_time // 1000, msg.data))
    conn = mavutil.mavlink_connection(str(tlog))
    got = []
    while (m := conn.recv_match()) is not None:
        got.append((round(m._timestamp * 1e6), m.get_msgbuf()))
    assert len(got) == len(expected) == r["frames_from_plant"] + r["frames_to_plant"]
    assert [d for _, d in got] == [d for _, d in expected]
    assert all(abs(a - b) <= 1 for (a, _), (b, _) in zip(got, expected, strict=True))


def test_report_draws_the_papers_panels(sitl_factory: Any, tmp_path: Path) -> None:
    """The figure shows the log's own numbers: each panel's lines checked against the
    flight's summary and the scenario (SATURATING: 30 % on motor 2 at 4 s, ftc+replan)."""
    import matplotlib.image

    log, r = recorded_flight(sitl_factory, tmp_path)
    rep = qball_ftc("report", str(log), "--out", str(tmp_path / "rep"))
    assert rep.returncode == 0, rep.stderr
    info = json.loads(rep.stdout)
    panels = info["panels"]
    assert list(panels) == [
        "Height",
        "Pitch",
        "Position north",
        "Motor PWM",
        "Loss of effectiveness",
    ]
    steps = r["steps"]
    pwm = panels["Motor PWM"]
    for i in range(4):  # every period, peaking where the companion says it peaked
        n, _, peak, _ = pwm[f"motor {i + 1}"]
        assert n == steps
        assert peak == pytest.approx(r["peak_pwm"][i], abs=1e-12)
    assert pwm["saturation"][1:3] == [0.05, 0.05]
    height = panels["Height"]["height"]
    assert height[0] == steps and 0.3 < height[1] < height[2] < 0.7  # hovering near 0.5 m
    mission = tomllib.loads(SATURATING.read_text())["mission"]
    yaw = panels["Pitch"]["yaw"]  # drawn every period, as far as the summary says it went
    assert yaw[0] == steps and max(-yaw[1], yaw[2]) == pytest.approx(r["peak_yaw_deg"], abs=1e-3)
    bound = panels["Pitch"]["bound"]  # rho * theta_max, as planned
    assert bound[1] == bound[2] == pytest.approx(mission["theta_max_deg"] * mission["rho"])
    north = panels["Position north"]["reference"]
    assert north[1] == pytest.approx(mission["goal_ned_m"][0], abs=1e-6)  # the move is drawn
    loss = panels["Loss of effectiveness"]
    assert loss["w2 true"][2] == pytest.approx(0.3) and loss["w1 true"][2] == 0.0
    assert loss["ŵ2"][2] > 0.2 > loss["ŵ1"][2]
    marks = panels["Loss of effectiveness"]
    assert marks["_fault"][3] == pytest.approx(4.0, abs=0.01)
    assert marks["_fault_detected"][3] == pytest.approx(r["detected_at_s"], abs=1e-9)
    assert marks["_fault_diagnosed"][3] == pytest.approx(r["diagnosed_at_s"], abs=1e-9)
    assert "_replan" in marks
    # The title's key names the marks drawn, and only those (no crash in this flight).
    assert (
        info["key"] == "red dashed: fault; orange: detected; red dotted: diagnosed; purple: re-plan"
    )
    img = matplotlib.image.imread(info["png"])
    assert img.shape[0] > 1000 and img.shape[1] > 700  # five stacked panels
    assert json.loads(Path(info["summary"]).read_text())["diagnosed_motor"] == 2


def test_the_writers_figure_series_are_the_logs_own(sitl_factory: Any, tmp_path: Path) -> None:
    """``qball-ftc run`` draws from the series the writer saved as it wrote the log: the
    same numbers, bit for bit, as reading the log back, so the same figure."""
    import pickle

    from companion.log.report import _series, report
    from companion.log.series import load_figure_series

    log, saved = tmp_path / "run.mcap", tmp_path / "run.series"
    fly(sitl_factory, tmp_path, SATURATING, "--mode", "ftc+replan", "--duration-s", "8",
        "--record", str(log), "--figure-series", str(saved))  # fmt: skip
    mine, read_back = load_figure_series(saved), _series(log)
    assert mine is not None and set(mine) == set(read_back)
    for key in ("state", "ref", "ctrl", "fdd"):
        assert mine[key].shape == read_back[key].shape == (1600, mine[key].shape[1])
        assert mine[key].tobytes() == read_back[key].tobytes()
    for key in ("truth", "decisions", "steps", "finite"):
        assert pickle.dumps(mine[key]) == pickle.dumps(read_back[key]), key
    assert set(mine["truth"]) == {1, 2, 3, 4} and len(mine["decisions"]) >= 3
    drawn = report(log, tmp_path / "a", saved)
    png = Path(drawn["png"]).read_bytes()
    assert png == Path(report(log, tmp_path / "b")["png"]).read_bytes()
    # As run and demo draw them, once the flights are down: on two forked processes.
    from companion.cli.run import Figure, draw

    draw([Figure(log, tmp_path / "c", saved), Figure(log, tmp_path / "d", saved)], 2)
    for folder in ("c", "d"):
        assert (tmp_path / folder / "run.png").read_bytes() == png
        assert (tmp_path / folder / "run.summary.json").read_text() == Path(
            drawn["summary"]
        ).read_text()


def test_replay_restreams_the_telemetry_to_a_ground_station(
    sitl_factory: Any, tmp_path: Path
) -> None:
    import socket

    log, r = recorded_flight(sitl_factory, tmp_path)
    gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    # A busy machine may not read for a while: room for the whole stream, so that a slow
    # reader loses nothing (a full socket buffer is the only way loopback UDP drops).
    gcs.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 8 << 20)
    gcs.bind(("127.0.0.1", 0))
    gcs.settimeout(0.5)
    port = gcs.getsockname()[1]
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "companion.cli.main",
            "replay",
            str(log),
            "--to",
            f"udpout:127.0.0.1:{port}",
            "--speed",
            "40",
        ],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        text=True,
    )
    codec = mavlink.MAVLink(None)
    kinds: dict[str, int] = {}
    first: float | None = None
    last = 0.0
    try:
        deadline = time.monotonic() + 120.0
        while sum(kinds.values()) < r["frames_from_plant"] and time.monotonic() < deadline:
            try:
                data, _ = gcs.recvfrom(65535)
            except TimeoutError:
                if proc.poll() is not None:  # the replay is over and nothing more is coming
                    break
                continue
            last = time.monotonic()
            first = last if first is None else first
            for m in codec.parse_buffer(data) or []:
                kinds[m.get_type()] = kinds.get(m.get_type(), 0) + 1
        out, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
        gcs.close()
    assert first is not None
    elapsed = last - first
    assert proc.returncode == 0 and f"re-streamed {r['frames_from_plant']} frames" in out
    assert kinds["ATTITUDE"] == kinds["LOCAL_POSITION_NED"] >= r["steps"]
    assert elapsed > 8.0 / 40 * 0.5  # paced by the recorded timing, not sent at once
