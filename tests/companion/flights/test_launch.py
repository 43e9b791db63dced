"""The launch server: the programs forked from it behave as the console scripts would."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from companion import scenario as scenario_mod
from companion.flights import launch

LISTEN = ["--listen", "udpin:127.0.0.1:0", "--lockstep"]


def _stdio(pid: int) -> list[str]:
    return [os.readlink(f"/proc/{pid}/fd/{fd}") for fd in (0, 1, 2)]


def test_a_programs_exit_code_and_output_come_back() -> None:
    with launch.start("sitl.cli", ["--help"]) as ok:
        assert ok.wait(30) == 0 and "usage: qball-sitl" in ok.stdout.read()
    with launch.start("sitl.cli", ["--no-such-option"]) as bad:
        assert bad.wait(30) == 2 and bad.stderr is not None
        assert "unrecognized arguments: --no-such-option" in bad.stderr.read()


def test_a_user_error_is_one_line_on_stderr() -> None:
    with launch.start("sitl.cli", [*LISTEN, "--scenario", "/nonexistent/scenario.toml"]) as child:
        out, err = child.communicate()
    assert child.returncode == 2 and out == ""
    assert err.startswith("qball-sitl: error:") and len(err.strip().splitlines()) == 1


def test_the_child_is_a_process_of_its_own_that_signals_reach() -> None:
    with launch.start("sitl.cli", LISTEN) as plant:
        assert "listening on udpin:127.0.0.1:" in plant.stdout.readline()
        assert plant.pid != os.getpid() and Path(f"/proc/{plant.pid}").exists()
        assert plant.poll() is None
        with pytest.raises(subprocess.TimeoutExpired):
            plant.wait(0.05)
        plant.terminate()  # the plant stops on SIGTERM as qball-sitl does: code 0
        assert plant.wait(30) == 0 and plant.stderr is not None
        assert "stopped after 0 steps" in plant.stderr.read()
    with launch.start("sitl.cli", LISTEN) as killed:
        killed.stdout.readline()
        killed.kill()
        assert killed.wait(30) == -signal.SIGKILL


def test_the_child_runs_in_the_callers_folder(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    (tmp_path / "here.toml").write_text(scenario_mod.find("paper-lab").read_text())
    launch.warm()  # the server is up elsewhere before the caller moves
    monkeypatch.chdir(tmp_path)
    with launch.start("sitl.cli", [*LISTEN, "--scenario", "here.toml"]) as plant:
        assert "scenario paper-lab" in plant.stdout.readline()
        plant.terminate()


def test_a_socket_handed_down_is_the_one_the_plant_listens_on() -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
        plant = launch.start("sitl.cli", ["--listen-fd", "-1"], pass_fd=(sock.fileno(), 1))
    with plant:
        assert f"udpin:127.0.0.1:{port} " in plant.stdout.readline()
        plant.terminate()


def test_stdin_is_the_callers_pipe() -> None:
    with launch.start(
        "companion.cli.companion", ["--wait-for-plant"], stdin=True, stderr_to_stdout=True
    ) as companion:
        assert companion.stdin is not None and companion.stderr is None
        pipe_in = f"pipe:[{os.fstat(companion.stdin.fileno()).st_ino}]"
        pipe_out = f"pipe:[{os.fstat(companion.stdout.fileno()).st_ino}]"
        wanted = [pipe_in, pipe_out, pipe_out]  # stderr to stdout: one pipe
        deadline = time.monotonic() + 30  # generous: until the child has set its fds up
        while _stdio(companion.pid) != wanted and time.monotonic() < deadline:
            time.sleep(0.01)
        assert _stdio(companion.pid) == wanted
        companion.stdin.close()  # closed before "go": the companion stops in one line
        out = companion.stdout.read()
        assert companion.wait(30) == 2
    assert out.strip() == (
        "qball-companion: error: --wait-for-plant: stdin closed before the plant was ready"
    )


def test_only_the_servers_programs_run_and_a_dead_server_is_replaced() -> None:
    with pytest.raises(ValueError, match="not one of the launch server's programs"):
        launch.start("os", [])
    launch.warm()
    server = launch._server
    assert server is not None
    server.proc.kill()
    server.proc.wait()
    with launch.start("sitl.cli", ["--help"]) as child:
        assert child.wait(30) == 0
    assert launch._server is not server


def test_close_stops_the_server_and_waits_for_it() -> None:
    """A command calls it before it leaves: its flights' resource use is then its own."""
    launch.warm()
    server = launch._server
    assert server is not None and server.alive()
    launch.close()
    assert server.proc.returncode == 0 and launch._server is None
    with launch.start("sitl.cli", ["--help"]) as child:  # and the next flight starts anew
        assert child.wait(30) == 0


def test_the_child_has_the_callers_environment(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Set after the server started: the companion keeps its design where it says."""
    launch.warm()
    monkeypatch.setenv("QBALL_FTC_CACHE", str(tmp_path / "cache"))
    with launch.start(
        "companion.cli.companion", ["--wait-for-plant"], stdin=True, stderr_to_stdout=True
    ) as companion:
        assert companion.stdin is not None
        companion.stdin.close()  # it designs, then stops: no plant
        assert companion.wait(120) == 2
    assert any((tmp_path / "cache").iterdir())


def test_a_child_outlives_a_dead_server_and_signals_still_reach_it() -> None:
    """The exit code is lost with the server (counted 1), not the child: its pidfd."""
    with launch.start("sitl.cli", LISTEN) as plant:
        assert "listening" in plant.stdout.readline()
        server = launch._server
        assert server is not None
        server.proc.kill()
        server.proc.wait()
        assert plant.poll() is None and Path(f"/proc/{plant.pid}").exists()
        plant.kill()
        assert plant.wait(30) == 1


def test_a_server_that_cannot_import_its_programs_is_one_line(tmp_path: Path) -> None:
    """A broken install (here a ``sitl`` that fails to import, found first from the
    folder): the server's own error, then one line from the command, no traceback of it."""
    (tmp_path / "sitl").mkdir()
    (tmp_path / "sitl" / "__init__.py").write_text("")
    (tmp_path / "sitl" / "cli.py").write_text("raise ImportError('broken install')\n")
    cmd = ["-m", "companion.cli.main", "run", "--scenario", "paper-lab", "--out", "out"]
    proc = subprocess.run(
        [sys.executable, *cmd, "--quiet"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 1
    lines = proc.stderr.strip().splitlines()
    assert lines[-1] == (
        "qball-ftc run: error: launch server: it stopped before it started sitl.cli "
        "(its own error, if any, is above)"
    )
    assert "ImportError: broken install" in proc.stderr  # the server's traceback
    assert "companion/cli/run.py" not in proc.stderr  # none of the command's own
