"""Ctrl-C while ``qball-companion`` waits for its plant's first state is an interruption,
not a link failure: "interrupted", exit code 130, the log closed and readable."""

from __future__ import annotations

import signal
import socket
import subprocess
import sys
from pathlib import Path

from mcap.reader import make_reader


def test_ctrl_c_in_the_handshake_is_an_interruption(tmp_path: Path) -> None:
    plant = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)  # a plant that never answers
    plant.bind(("127.0.0.1", 0))
    plant.settimeout(60.0)
    log = tmp_path / "handshake.mcap"
    cmd = [sys.executable, "-m", "companion.cli.companion", "--quiet", "--record", str(log)]
    cmd += ["--plant", f"udpout:127.0.0.1:{plant.getsockname()[1]}"]
    proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True)
    try:
        plant.recvfrom(2048)  # its first heartbeat: it is in the handshake
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
        plant.close()
    assert proc.returncode == 130, err
    assert err.strip().splitlines() == ["qball-companion: interrupted"], err
    with log.open("rb") as f:  # indexed and complete: every heartbeat it sent is in it
        sent = [m for _, ch, m in make_reader(f).iter_messages() if ch.topic.endswith("_to_plant")]
    assert sent
