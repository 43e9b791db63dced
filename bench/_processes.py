"""One lockstep flight of the two real processes over loopback UDP, for the benches."""

from __future__ import annotations

import contextlib
import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

from companion.flights.process import loop_cpu


def pin(pid: int) -> None:
    """Put a process on the CPU ``qball-ftc run`` gives a lockstep flight (``loop_cpu``)."""
    cpu = loop_cpu()
    if cpu is not None:
        with contextlib.suppress(OSError):
            os.sched_setaffinity(pid, {cpu})


def start_plant(*args: str) -> tuple[subprocess.Popen[str], int]:
    """``qball-sitl`` on a free loopback port with ``args``; the process and its port."""
    plant = subprocess.Popen(
        [sys.executable, "-m", "sitl", "--listen", "udpin:127.0.0.1:0", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=dict(os.environ, OPENBLAS_NUM_THREADS="1"),
    )
    assert plant.stdout is not None
    return plant, int(plant.stdout.readline().split("udpin:127.0.0.1:")[1].split()[0])


def flight(
    scenario: Path, mode: str, result: Path, pinned: bool = True, *extra: str
) -> dict[str, Any]:
    """Run plant and companion once (on one CPU when ``pinned``); the companion's summary."""
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    plant = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "sitl",
            "--listen",
            "udpin:127.0.0.1:0",
            "--scenario",
            str(scenario),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
        env=env,
    )
    if pinned:
        pin(plant.pid)
    assert plant.stdout is not None
    port = plant.stdout.readline().split("udpin:127.0.0.1:")[1].split()[0]
    comp = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "companion.cli.companion",
            "--plant",
            f"udpout:127.0.0.1:{port}",
            "--scenario",
            str(scenario),
            "--mode",
            mode,
            "--quiet",
            "--result",
            str(result),
            *extra,
        ],
        env=env,
    )
    if pinned:
        pin(comp.pid)
    assert comp.wait() == 0
    plant.terminate()
    plant.wait()
    return json.loads(result.read_text())
