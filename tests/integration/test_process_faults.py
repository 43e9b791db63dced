"""Process faults between the real processes (issue 11): the companion killed in flight
(the plant declares link loss and holds hover), then restarted (it picks the vehicle up
where it is and flies to the goal from there)."""

from __future__ import annotations

import json
import os
import signal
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
            *("--mode", "nominal", "--realtime", *args),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=dict(os.environ, PYTHONUNBUFFERED="1"),
        cwd=ROOT,
        start_new_session=True,
    )


def test_a_killed_companion_is_noticed_and_a_restarted_one_flies_on(
    sitl_factory: Any, tmp_path: Path
) -> None:
    plant = sitl_factory("--scenario", str(PAPER), "--realtime", "--no-faults")
    watcher = Client(plant.port, system=255, component=190)  # a ground station on the plant
    alive = threading.Event()

    def heartbeats() -> None:  # stay one of the plant's peers all along
        while not alive.wait(0.5):
            watcher.mav.heartbeat_send(6, 8, 0, 0, 4)

    beat = threading.Thread(target=heartbeats, daemon=True)
    beat.start()
    first = companion_process(plant.port, "--quiet", "--duration-s", "30")
    time.sleep(6.2)  # the move (from 5 s) is under way
    os.killpg(first.pid, signal.SIGKILL)
    killed = time.monotonic()
    first.communicate(timeout=30)  # (and closes its pipes)
    lost = watcher.recv("STATUSTEXT", 5.0)
    while lost is not None and not lost.text.startswith("link lost"):
        lost = watcher.recv("STATUSTEXT", 5.0)
    noticed_s = time.monotonic() - killed
    assert lost is not None and lost.text.startswith("link lost"), lost
    assert noticed_s < 0.5 + 1.0  # the plant's 0.5 s timeout, with room for a busy machine
    pos = watcher.recv("LOCAL_POSITION_NED", 5.0)
    assert pos is not None and -1.45 < pos.x < -0.05  # stopped somewhere along the move
    result = tmp_path / "second.json"
    second = companion_process(plant.port, "--duration-s", "22", "--result", str(result))
    out, err = second.communicate(timeout=120)
    assert second.returncode == 0, err
    assert "joined in flight" in out
    r = json.loads(result.read_text())
    assert r["goal_reached"] is True and r["crashed"] is False, r
    alive.set()
    beat.join(timeout=5)
    watcher.close()
