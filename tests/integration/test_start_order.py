"""``qball-ftc run``'s start (companion/flights/process.py): the plant and the companion
start side by side on a socket the parent bound, and the companion opens its links only
once the plant listens, so a slow plant changes nothing in a lockstep flight."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

import companion.flights.process as process
from companion import scenario as scenario_mod
from companion.log.reader import message_counts


def _short(tmp_path: Path) -> Path:
    text = scenario_mod.find("paper-lab").read_text()
    path = tmp_path / "short.toml"
    path.write_text(re.sub(r"duration_s = [0-9.]+", "duration_s = 0.5", text))
    return path


def _fly(tmp_path: Path, name: str, delay_s: float, monkeypatch: pytest.MonkeyPatch) -> Any:
    real = process.launch.start

    def late(program: str, argv: list[str], **kwargs: Any) -> Any:
        """The plant as a process of its own that sleeps ``delay_s`` before it starts."""
        if program != "sitl.cli":
            return real(program, argv, **kwargs)
        fd, index = kwargs["pass_fd"]
        argv = [*argv[:index], str(fd), *argv[index + 1 :]]
        code = (
            f"import runpy, sys, time; time.sleep({delay_s}); sys.argv = ['sitl', *sys.argv[1:]]; "
            "runpy.run_module('sitl', run_name='__main__')"
        )
        return subprocess.Popen(
            [sys.executable, "-c", code, *argv],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            pass_fds=(fd,),
        )

    monkeypatch.setattr(process.launch, "start", late)
    out = tmp_path / name
    out.mkdir()
    record = process.fly_mode(_short(tmp_path), out, "nominal")
    monkeypatch.undo()
    assert record["ok"], record
    return record, message_counts(out / "nominal.mcap")


def test_a_plant_that_starts_late_changes_no_frame(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """1.5 s late: without the wait the companion's handshake heartbeats (one per 0.25 s)
    queued in the socket and each got an answer (frames and log counts grew)."""
    on_time, counts = _fly(tmp_path, "on-time", 0.0, monkeypatch)
    late, late_counts = _fly(tmp_path, "late", 1.5, monkeypatch)
    for key in ("frames_from_plant", "frames_to_plant", "steps"):
        assert late[key] == on_time[key], key
    assert late_counts == counts


def test_a_companion_told_to_wait_whose_stdin_closes_stops_in_one_line() -> None:
    r = subprocess.run(
        [sys.executable, "-m", "companion.cli.companion", "--wait-for-plant"],
        stdin=subprocess.DEVNULL,
        capture_output=True,
        text=True,
        timeout=60,
    )
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1 and "--wait-for-plant" in lines[0], r.stderr


def test_a_companion_that_stops_before_go_is_a_failed_flight(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Its stdin closed under the "go" it was never read: the flight says why, it does not
    raise (a broken pipe)."""
    real = process._companion_args
    monkeypatch.setattr(process, "_companion_args", lambda *a: [*real(*a), "--duration-s", "-1"])
    record = process.fly_mode(_short(tmp_path), tmp_path, "nominal")
    assert record["ok"] is False
    assert record["error"].startswith(
        "companion exited with 2: qball-companion: error: --duration-s"
    )
