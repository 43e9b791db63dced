"""Process faults between the real processes (issue 11): the companion killed in flight
(the plant declares link loss and holds hover), a companion restarted mid-move (it picks
the vehicle up where it is and flies to the goal from there), a plant restarted (its
time goes back)."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

from tests.integration.conftest import ROOT, Client

PAPER = ROOT / "scenarios" / "paper-fig8.toml"


def companion_process(port: int, *args: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [
            *(sys.executable, "-m", "companion.cli.companion"),
            *("--plant", f"udpout:127.0.0.1:{port}", "--scenario", str(PAPER)),
            *("--mode", "nominal", *args),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=dict(os.environ, PYTHONUNBUFFERED="1"),
        cwd=ROOT,
        start_new_session=True,
    )


def test_a_killed_companion_is_noticed_by_the_plant(sitl_factory: Any) -> None:
    """Real time: the plant declares link loss within its timeout and holds hover."""
    plant = sitl_factory("--scenario", str(PAPER), "--realtime", "--no-faults")
    watcher = Client(plant.port, system=255, component=190)  # a ground station on the plant
    alive = threading.Event()

    def heartbeats() -> None:  # stay one of the plant's peers all along
        while not alive.wait(0.5):
            watcher.mav.heartbeat_send(6, 8, 0, 0, 4)

    beat = threading.Thread(target=heartbeats, daemon=True)
    beat.start()
    try:
        first = companion_process(plant.port, "--realtime", "--quiet", "--duration-s", "30")
        assert watcher.recv("ATTITUDE", 30.0) is not None  # flying
        time.sleep(1.0)
        os.killpg(first.pid, signal.SIGKILL)
        killed = time.monotonic()
        first.communicate(timeout=30)  # (and closes its pipes)
        lost = watcher.recv("STATUSTEXT", 5.0)
        while lost is not None and not lost.text.startswith("link lost"):
            lost = watcher.recv("STATUSTEXT", 5.0)
        noticed_s = time.monotonic() - killed
        assert lost is not None and "failsafe hover" in lost.text, lost
        assert noticed_s < 0.5 + 1.0  # the plant's 0.5 s timeout, with room for a busy machine
    finally:
        alive.set()
        beat.join(timeout=5)
        watcher.close()


def test_a_restarted_companion_picks_the_vehicle_up_mid_move(
    sitl_factory: Any, tmp_path: Path
) -> None:
    """Lockstep, so that the vehicle waits for it: the first companion stops 1.2 s into the
    move; the second finds the vehicle moving away from the start, stops it inside the
    bounds, and flies on to the goal from there."""
    plant = sitl_factory("--scenario", str(PAPER), "--no-faults")
    first = companion_process(plant.port, "--quiet", "--duration-s", "6.2")
    first.communicate(timeout=120)
    assert first.returncode == 0
    result = tmp_path / "second.json"
    second = companion_process(plant.port, "--duration-s", "20", "--result", str(result))
    out, err = second.communicate(timeout=120)
    assert second.returncode == 0, err
    (joined,) = [line for line in out.splitlines() if "joined in flight" in line]
    speed = float(joined.split(" at ")[1].split(" m/s")[0])
    assert speed > 0.5, joined  # it was mid-move
    r = json.loads(result.read_text())
    assert r["goal_reached"] is True and r["crashed"] is False, (r, out)


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


def plant_on(port: int) -> subprocess.Popen[str]:
    proc = subprocess.Popen(
        [sys.executable, "-m", "sitl", "--listen", f"udpin:127.0.0.1:{port}", "--realtime"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=ROOT,
    )
    assert proc.stdout is not None and "listening" in proc.stdout.readline()
    return proc


def test_a_restarted_plant_is_noticed_and_its_time_jump_kept_from_the_estimator(
    tmp_path: Path,
) -> None:
    port = free_port()
    plant = plant_on(port)
    result = tmp_path / "result.json"
    comp = companion_process(port, "--realtime", "--duration-s", "5", "--result", str(result))
    time.sleep(3.0)
    plant.kill()
    plant.communicate(timeout=30)
    plant = plant_on(port)  # the same port, its clock from zero
    out, err = comp.communicate(timeout=120)
    plant.terminate()
    plant.communicate(timeout=30)
    assert comp.returncode == 0, err
    restarted = [line for line in out.splitlines() if "plant restarted" in line]
    assert len(restarted) == 1 and "time went back from" in restarted[0], out
    r = json.loads(result.read_text())
    assert r["plant_restarts"] == 1
    assert r["detected_at_s"] is None  # the jump was never evidence of a fault
