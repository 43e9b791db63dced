"""MAVLink 2 signing between the real processes and real pymavlink peers (SPEC 4): a
signed flight; a peer with the key (as MAVProxy's ``signing`` module) is heard, one
without it is refused and counted; the ground-station port alike; and the exposure warning."""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
from pathlib import Path
from typing import Any

from companion.log.reader import messages
from tests.integration.conftest import ROOT, Client, SitlProcess, companion, fly_through_relay

PAPER = ROOT / "scenarios" / "paper-fig8.toml"
PASSPHRASE = "correct horse battery staple"
KEY = hashlib.sha256(PASSPHRASE.encode()).digest()  # what MAVProxy's 'signing setup' makes


def key_file(tmp_path: Path) -> Path:
    path = tmp_path / "signing.key"
    path.write_text(PASSPHRASE + "\n")
    return path


def test_a_signed_flight_signs_every_frame_and_loses_none(
    sitl_factory: Any, tmp_path: Path
) -> None:
    key = str(key_file(tmp_path))
    log = tmp_path / "signed.mcap"
    relay, r, plant = fly_through_relay(
        sitl_factory,
        tmp_path,
        PAPER,
        *("--mode", "ftc+replan", "--duration-s", "8", "--record", str(log)),
        "--signing-key",
        key,
        plant_args=("--signing-key", key),
    )
    assert relay is not None and len(relay.commands) == 1600
    assert r["bad_signature_frames"] == 0 and r["resends"] == 0
    assert "bad_signature=0" in plant.stderr and "steps" in plant.stderr
    raw = list(messages(log, ("/mavlink/companion_to_plant", "/mavlink/plant_to_companion")))
    assert raw and all(m.data[2] & 0x01 for m in raw)  # MAVLINK_IFLAG_SIGNED on every frame


def test_a_peer_with_the_key_is_heard_and_one_without_is_refused(
    sitl_factory: Any, tmp_path: Path
) -> None:
    plant = sitl_factory("--signing-key", str(key_file(tmp_path)))
    stranger = Client(plant.port, system=255, component=190)
    stranger.mav.param_set_send(1, 1, b"SIM_ENGINE_MUL", 0.5, 9)
    assert stranger.recv("PARAM_VALUE", 3.0) is None
    stranger.close()
    friend = Client(plant.port, system=255, component=190)
    friend.conn.setup_signing(KEY, sign_outgoing=True)  # pymavlink's own signing
    friend.mav.param_set_send(1, 1, b"SIM_ENGINE_MUL", 0.7, 9)
    value = friend.recv("PARAM_VALUE", 5.0, param_id="SIM_ENGINE_MUL")
    assert value is not None and abs(value.param_value - 0.7) < 1e-6
    friend.close()
    plant.stop()
    assert "bad_signature=1" in plant.stderr


def test_the_ground_station_port_takes_signed_goals_only(sitl_factory: Any, tmp_path: Path) -> None:
    key = str(key_file(tmp_path))
    # The vehicle hovers the whole flight: the goals arrive at a wall-clock moment, and a
    # goal that lands mid-move is a planning question (it may be refused), not a signing one.
    hover = tmp_path / "hover.toml"
    text = PAPER.read_text()
    assert "start_at_s  = 5.0" in text
    hover.write_text(text.replace("start_at_s  = 5.0", "start_at_s  = 60.0"))
    plant = sitl_factory("--scenario", str(hover), "--realtime", "--signing-key", key)
    result = tmp_path / "result.json"
    proc = companion(
        plant.port,
        result,
        *("--scenario", str(hover), "--realtime", "--duration-s", "6"),
        *("--gcs", "udpin:127.0.0.1:0", "--signing-key", key),
    )
    assert proc.stdout is not None
    gcs_port = int(proc.stdout.readline().rsplit(":", 1)[1])
    mask = 0b0000_1111_1111_1000  # position only
    stranger = Client(gcs_port, system=255, component=190)
    stranger.mav.heartbeat_send(6, 8, 0, 0, 4)  # taken, but makes no peer: no telemetry
    assert stranger.recv("HEARTBEAT", 3.0) is None
    stranger.mav.set_position_target_local_ned_send(
        0, 1, 1, 1, mask, 0.8, -0.6, -0.9, 0, 0, 0, 0, 0, 0, 0, 0
    )
    friend = Client(gcs_port, system=255, component=191)
    friend.conn.setup_signing(KEY, sign_outgoing=True)
    friend.mav.heartbeat_send(6, 8, 0, 0, 4)
    assert friend.recv("HEARTBEAT", 10.0) is not None  # a signed peer gets the telemetry
    friend.mav.set_position_target_local_ned_send(
        0, 1, 1, 1, mask, 0.3, 0.0, -0.5, 0, 0, 0, 0, 0, 0, 0, 0
    )
    answer = friend.recv("STATUSTEXT", 10.0)
    while answer is not None and not answer.text.startswith("goal"):  # progress events
        answer = friend.recv("STATUSTEXT", 10.0)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    r = json.loads(result.read_text())
    assert r["bad_signature_frames"] == 1  # the stranger's goal
    assert answer is not None and answer.text.startswith("goal accepted")  # the friend's
    stranger.close()
    friend.close()


def test_binding_beyond_loopback_without_a_key_warns() -> None:
    for extra, warned in (((), True), (("--signing-key", str(Path(__file__))), False)):
        p = SitlProcess.__new__(SitlProcess)  # not via the helper: it binds to 127.0.0.1
        proc = subprocess.Popen(
            [sys.executable, "-m", "sitl", "--listen", "udpin:0.0.0.0:0", *extra],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            cwd=ROOT,
        )
        assert proc.stdout is not None and "listening on udpin:0.0.0.0" in proc.stdout.readline()
        proc.terminate()
        _, err = proc.communicate(timeout=30)
        assert ("warning: listening on 0.0.0.0 without --signing-key" in err) is warned, err
        del p
