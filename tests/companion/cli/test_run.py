"""``qball-ftc run``'s process plumbing: where the demo's scenarios are, and the plant's
start-up line read with a deadline (a plant that hangs cannot hang the command)."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest

from companion.cli.run import DEMO_SCENARIOS, table
from companion.errors import ConfigError
from companion.flights.process import plant_port
from companion.scenario import find, load, shipped_names


def test_the_demo_scenarios_ship_with_the_package() -> None:
    assert set(DEMO_SCENARIOS) <= set(shipped_names())
    for name in DEMO_SCENARIOS:
        assert load(find(name)).name == name


def test_a_scenario_is_a_file_or_a_shipped_name(tmp_path: Path) -> None:
    assert find("scenarios/paper-fig8.toml") == Path("scenarios/paper-fig8.toml")
    assert find(tmp_path / "mine.toml") == tmp_path / "mine.toml"  # load says if it is missing
    with pytest.raises(ConfigError, match=r"nor a shipped scenario .*paper-fig8"):
        find("paper-fig9")


def _python(code: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-c", code],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def test_the_port_comes_from_the_plants_first_line() -> None:
    proc = _python("print('qball-sitl: listening on udpin:127.0.0.1:45678', flush=True)")
    assert plant_port(proc, 30.0) == 45678
    proc.communicate(timeout=30)


def test_a_plant_that_prints_nothing_is_stopped_at_the_deadline() -> None:
    proc = _python("import time; time.sleep(60)")
    t0 = time.monotonic()
    with pytest.raises(ConfigError, match="no port printed within 1 s"):
        plant_port(proc, 1.0)
    assert time.monotonic() - t0 < 30.0  # generous: the point is that it returns
    assert proc.poll() is not None  # and the hung plant is gone


def test_a_plant_that_fails_says_why() -> None:
    proc = _python("import sys; sys.exit('qball-sitl: error: bad scenario')")
    with pytest.raises(ConfigError, match="the plant did not start: qball-sitl: error: bad"):
        plant_port(proc, 30.0)


def test_the_table_shows_a_flight_too_short_to_score_with_dashes() -> None:
    record = {
        "ok": True, "goal_reached": False, "mission_time_s": None, "final_error_m": 1.4994,
        "rmse_m": None, "peak_pwm": [0.0335] * 4, "saturated_time_s": [0.0] * 4,
        "saturated_after_tr_s": None, "detected_at_s": None, "diagnosed_motor": None,
        "loss_estimate": None, "replanned": False,
    }  # fmt: skip
    row = table({"ftc+replan": record}).splitlines()[-1]
    assert row.split()[:5] == ["ftc+replan", "no", "-", "149.94", "-"], row


@pytest.mark.parametrize(
    ("modes", "realtime", "cpus", "expected"),
    [
        (["ftc+replan"], False, (1, 0), [(0, 1)]),  # alone: plant and companion apart
        (["ftc+replan"], True, (), [None]),  # real time: unpinned
        (["ftc+replan"], False, (), [None]),  # --no-pin, or one CPU
        (["nominal", "ftc"], False, (1, 0), [(0, 1), (0, 1)]),  # in turn, each as alone
        (["nominal", "ftc"], True, (1, 0), [None, None]),
    ],
    ids=["alone", "realtime", "no-pin", "in-turn", "in-turn-realtime"],
)
def test_where_the_flights_plant_and_companion_go(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    modes: list[str],
    realtime: bool,
    cpus: tuple[int, ...],
    expected: list[tuple[int, int] | None],
) -> None:
    from companion.cli import run

    placed: list[tuple[int, int] | None] = []
    flying: list[int] = []

    def fly_mode(
        *args: object, cpus: tuple[int, int] | None, **kwargs: object
    ) -> dict[str, object]:
        placed.append(cpus)
        flying.append(1)
        assert len(flying) == 1, "flights in the air at once"
        time.sleep(0.2)  # a second flight started meanwhile would be seen
        flying.pop()
        return {"ok": False, "error": "not flown"}

    monkeypatch.setattr(run, "fly_mode", fly_mode)
    job = run.Job(find("paper-lab"), tmp_path / "out", modes)
    assert run.fly_all([job], realtime, True, None, cpus) == 1  # nothing flew
    assert placed == expected


@pytest.mark.parametrize(
    ("realtime", "cpus", "polls"),
    [
        (False, (0, 1), True),  # alone: a CPU each, so each polls for the other's frames
        (False, (1, 1), False),  # campaign workers side by side: turns on one CPU
        (False, None, False),  # unpinned
        (True, None, False),  # real time keeps the wall clock
    ],
)
def test_only_a_flight_with_a_cpu_for_each_process_polls(
    realtime: bool, cpus: tuple[int, int] | None, polls: bool
) -> None:
    from companion.flights.process import LONE_POLL_US, common_args

    args = common_args(realtime, "key.bin", cpus)
    assert ("--poll-us" in args) is polls
    if polls:
        assert args[args.index("--poll-us") + 1] == str(LONE_POLL_US)
    assert args[-2:] == ["--signing-key", "key.bin"]
    assert ("--realtime" in args) is realtime


def test_each_figure_is_drawn_from_its_own_flights_saved_series(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Every flight is given a series file of its own, and its figure is drawn from that
    file, while it is there (two scenarios, two modes each: four files); none is left.
    (``draw`` itself, on forked processes: tests/integration/test_log.py.)"""
    from companion.cli import run

    given: dict[tuple[str, str], Path] = {}
    drawn: list[tuple[Path, Path, bytes]] = []

    def fly_mode(
        scenario: Path, out: Path, mode: str, *, figure_series: Path, **kwargs: object
    ) -> dict[str, object]:
        given[(out.name, mode)] = figure_series
        figure_series.write_bytes(f"{out.name}/{mode}".encode())
        return {"ok": True}

    def report(log: Path, out: Path, series: Path) -> None:
        drawn.append((log, series, series.read_bytes()))

    monkeypatch.setattr(run, "fly_mode", fly_mode)
    # Once every flight is down (the series all there); in this process, to count them.
    monkeypatch.setattr(run, "draw", lambda figures, cpus: [report(*f) for f in figures])
    monkeypatch.setattr(run, "table", lambda results: "")
    modes = ["nominal", "ftc"]
    jobs = [run.Job(find(name), tmp_path / name, modes) for name in ("paper-lab", "saturating")]
    assert run.fly_all(jobs, False, True, None, ()) == 0
    assert len(set(given.values())) == 4
    for log, series, content in drawn:
        name, mode = log.parent.name, log.stem
        assert series == given[(name, mode)] and content == f"{name}/{mode}".encode()
    assert len(drawn) == 4 and not any(p.exists() for p in given.values())


def test_a_mode_given_twice_is_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    from companion.cli.main import main

    argv = [
        "run",
        "--scenario",
        "paper-lab",
        "--out",
        "/nonexistent/out",
        "--mode",
        "ftc",
        "--mode",
        "ftc",
    ]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["qball-ftc run: error: --mode ftc given twice (each mode writes its own files)"]


def test_no_thread_but_the_main_one_is_left_when_the_figures_fork(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """``draw`` forks this process: the flights' thread, pyplot's import and tqdm's monitor
    (its bars are made even when they are not shown) are gone by then."""
    import threading

    from companion.cli import run

    before = set(threading.enumerate())  # another test's (a campaign's tqdm monitor)
    left: list[list[str]] = []
    monkeypatch.setattr(run, "fly_mode", lambda *a, **k: {"ok": True})
    monkeypatch.setattr(
        run,
        "draw",
        lambda figures, cpus: left.append([t.name for t in set(threading.enumerate()) - before]),
    )
    monkeypatch.setattr(run, "table", lambda results: "")
    jobs = [run.Job(find("paper-lab"), tmp_path / "lab", ["nominal", "ftc"])]
    assert run.fly_all(jobs, False, False, None, ()) == 0  # not quiet: the bars are made
    assert left == [[]]
