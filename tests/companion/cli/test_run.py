"""``qball-ftc run``'s process plumbing: where the demo's scenarios are, and the plant's
start-up line read with a deadline (a plant that hangs cannot hang the command)."""

from __future__ import annotations

import subprocess
import sys
import time

import pytest

from companion.cli.run import DEMO_SCENARIOS, SCENARIOS, _plant_port
from companion.errors import ConfigError
from companion.scenario import load


def test_the_demo_scenarios_are_where_the_command_looks() -> None:
    for name in DEMO_SCENARIOS:
        assert load(SCENARIOS / f"{name}.toml").name == name


def _python(code: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-c", code],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def test_the_port_comes_from_the_plants_first_line() -> None:
    proc = _python("print('qball-sitl: listening on udpin:127.0.0.1:45678', flush=True)")
    assert _plant_port(proc, 30.0) == 45678
    proc.communicate(timeout=30)


def test_a_plant_that_prints_nothing_is_stopped_at_the_deadline() -> None:
    proc = _python("import time; time.sleep(60)")
    t0 = time.monotonic()
    with pytest.raises(ConfigError, match="no port printed within 1 s"):
        _plant_port(proc, 1.0)
    assert time.monotonic() - t0 < 30.0  # generous: the point is that it returns
    assert proc.poll() is not None  # and the hung plant is gone


def test_a_plant_that_fails_says_why() -> None:
    proc = _python("import sys; sys.exit('qball-sitl: error: bad scenario')")
    with pytest.raises(ConfigError, match="the plant did not start: qball-sitl: error: bad"):
        _plant_port(proc, 30.0)
