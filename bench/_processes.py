"""One lockstep flight of the two real processes over loopback UDP, for the benches."""

from __future__ import annotations

import contextlib
import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any


def pin(pid: int) -> None:
    """Put plant and companion on one CPU: in lockstep they take turns, and waking a process
    on the other vCPU of this kind of VM costs more than the step itself (2x end to end,
    docs/BENCHMARKS.md)."""
    if hasattr(os, "sched_setaffinity"):
        cpus = sorted(os.sched_getaffinity(0))
        with contextlib.suppress(OSError):
            os.sched_setaffinity(pid, {cpus[-1]})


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
