"""Real plant processes and real pymavlink (mavutil) clients over loopback UDP."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil

from tests.integration.relay import Impairment, Relay

ROOT = Path(__file__).resolve().parents[2]
STARTUP_TIMEOUT_S = 30.0


class SitlProcess:
    """``python -m sitl`` on an ephemeral port; stopped with SIGTERM, stderr kept."""

    def __init__(self, *args: str) -> None:
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "sitl", "--listen", "udpin:127.0.0.1:0", *args],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=env,
            cwd=ROOT,
        )
        assert self.proc.stdout is not None
        line = self.proc.stdout.readline()
        match = re.search(r"udpin:127\.0\.0\.1:(\d+)", line)
        if not match:
            self.proc.kill()
            raise AssertionError(f"plant did not start: {line!r} {self.proc.stderr.read()!r}")
        self.port = int(match.group(1))
        self.stderr = ""

    def stop(self) -> int:
        if self.proc.poll() is None:
            self.proc.terminate()
        try:
            _, self.stderr = self.proc.communicate(timeout=STARTUP_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            _, self.stderr = self.proc.communicate()
        return self.proc.returncode


class Client:
    """A pymavlink ``mavutil`` connection to the plant, as any MAVLink tool would open it."""

    def __init__(self, port: int, system: int = 1, component: int = 191) -> None:
        self.conn: Any = mavutil.mavlink_connection(
            f"udpout:127.0.0.1:{port}", source_system=system, source_component=component
        )
        self.mav = self.conn.mav
        self.sock = self.conn.port

    def recv(self, types: list[str] | str, timeout_s: float = 5.0, **match: Any) -> Any:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            m = self.conn.recv_match(type=types, blocking=True, timeout=0.2)
            if m is not None and all(getattr(m, k) == v for k, v in match.items()):
                return m
        return None

    def step(self, t_us: int, pwm_us: tuple[int, int, int, int]) -> tuple[Any, Any]:
        """Lockstep: send one command and return that period's ATTITUDE and LOCAL_POSITION_NED."""
        t_ms = (t_us + 5000) // 1000
        for _ in range(5):
            self.mav.servo_output_raw_send(t_us % (1 << 32), 0, *pwm_us, 0, 0, 0, 0)
            att = self.recv("ATTITUDE", 1.0, time_boot_ms=t_ms)
            pos = self.recv("LOCAL_POSITION_NED", 1.0, time_boot_ms=t_ms)
            if att is not None and pos is not None:
                return att, pos
        raise AssertionError(f"no answer for step at t_us={t_us}")

    def close(self) -> None:
        self.conn.close()


def companion(plant_port: int, result: Path, *args: str) -> subprocess.Popen[str]:
    """``python -m companion.cli.companion`` against a plant port, writing its result JSON."""
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    return subprocess.Popen(
        [
            sys.executable,
            "-m",
            "companion.cli.companion",
            "--plant",
            f"udpout:127.0.0.1:{plant_port}",
            "--result",
            str(result),
            *args,
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        cwd=ROOT,
    )


def fly(
    sitl_factory: Any,
    tmp_path: Path,
    scenario: Path,
    *companion_args: str,
    plant_args: tuple[str, ...] = (),
    name: str = "result",
) -> dict[str, Any]:
    """One flight of the two real processes; the companion's summary record."""
    return fly_through_relay(
        sitl_factory,
        tmp_path,
        scenario,
        *companion_args,
        plant_args=plant_args,
        name=name,
        relay=False,
    )[1]


def fly_through_relay(
    sitl_factory: Any,
    tmp_path: Path,
    scenario: Path,
    *companion_args: str,
    plant_args: tuple[str, ...] = (),
    name: str = "result",
    drop: Callable[[int], bool] = lambda k: False,
    relay: bool = True,
    impairment: Impairment | None = None,
) -> tuple[Relay | None, dict[str, Any], SitlProcess]:
    """A flight with a :class:`Relay` (recording commands, maybe dropping answers) between
    the processes; returns the relay, the summary record and the stopped plant."""
    plant = sitl_factory("--scenario", str(scenario), *plant_args)
    middle = Relay(plant.port, drop, impairment) if relay else None
    result = tmp_path / f"{name}.json"
    port = middle.port if middle is not None else plant.port
    proc = companion(port, result, "--scenario", str(scenario), "--quiet", *companion_args)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    if middle is not None:
        middle.close()
    plant.stop()
    return middle, json.loads(result.read_text()), plant


@pytest.fixture
def sitl_factory() -> Iterator[Any]:
    procs: list[SitlProcess] = []

    def start(*args: str) -> SitlProcess:
        p = SitlProcess(*args)
        procs.append(p)
        return p

    yield start
    for p in procs:
        p.stop()
