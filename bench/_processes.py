"""One lockstep flight of the two real processes over loopback UDP, for the benches."""

from __future__ import annotations

import contextlib
import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

from companion.flights.process import common_args, lone_cpus, loop_cpu

# Where a flight's plant and companion go: "lone" as ``qball-ftc run`` flies one flight
# (two CPUs, flights/process.py ``lone_cpus``, each polling for the other's frames),
# "shared" as campaign workers side by side place theirs (both on one CPU), "free"
# unpinned.
PLACEMENTS = ("lone", "shared", "free")


def checkouts(baseline: Path | None) -> dict[str, Path | None]:
    """What a before-and-after bench flies, in turn: ``baseline`` (another checkout, put
    first on PYTHONPATH) if given, then this one (None)."""
    out: dict[str, Path | None] = {"baseline": baseline.resolve()} if baseline else {}
    out["this"] = None
    return out


def _cpus(placement: str) -> tuple[int | None, int | None]:
    """The plant's CPU and the companion's for ``placement`` (None: unpinned)."""
    if placement == "lone" and (two := lone_cpus()) is not None:
        return two
    if placement == "shared":
        return loop_cpu(), loop_cpu()
    return None, None


def pin(pid: int, cpu: int | None) -> None:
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
    scenario: Path, mode: str, result: Path, placement: str = "lone", *extra: str
) -> dict[str, Any]:
    """Run plant and companion once, placed as :data:`PLACEMENTS` says; the companion's
    summary."""
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    plant_cpu, companion_cpu = _cpus(placement)
    pinned = None if plant_cpu is None or companion_cpu is None else (plant_cpu, companion_cpu)
    both = common_args(False, None, pinned)  # as qball-ftc run: polling when apart
    plant = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "sitl",
            "--listen",
            "udpin:127.0.0.1:0",
            "--scenario",
            str(scenario),
            *both,
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
        env=env,
    )
    pin(plant.pid, plant_cpu)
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
            *both,
            *extra,
        ],
        env=env,
    )
    pin(comp.pid, companion_cpu)
    assert comp.wait() == 0
    plant.terminate()
    plant.wait()
    return json.loads(result.read_text())
