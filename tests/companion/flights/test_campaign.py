"""A campaign file expands into runs (pure), and rows are read back the way they were
written; the report's tables from hand-made rows."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from companion.errors import ConfigError
from companion.flights import campaign_report, results
from companion.flights.campaign import Run, expand, hover_limit_loss, limits, load, set_path
from companion.flights.execute import Outcome

BASE = """name = "b"
duration_s = 6.0
seed = 1
[vehicle]
mass_kg = 1.4
[[faults]]
motor = 2
loss = 0.3
at_s = 3.0
[companion]
mode = "ftc"
"""


def write(tmp_path: Path, axes: str, extra: str = "") -> Path:
    (tmp_path / "base.toml").write_text(BASE)
    path = tmp_path / "c.toml"
    path.write_text(f'base = "base.toml"\n{extra}[axes]\n{axes}')
    return path


def test_every_combination_is_one_run_the_last_axis_fastest(tmp_path: Path) -> None:
    c = load(write(tmp_path, '"faults.0.motor" = [1, 3]\n"companion.mode" = ["ftc", "passive"]\n'))
    runs = expand(c)
    assert [(r.values["faults.0.motor"], r.mode) for r in runs] == [
        (1, "ftc"), (1, "passive"), (3, "ftc"), (3, "passive"),
    ]  # fmt: skip
    data = tomllib.loads(runs[2].scenario_toml)
    assert data["faults"][0] == {"motor": 3, "loss": 0.3, "at_s": 3.0}
    assert data["companion"]["mode"] == "ftc" and data["vehicle"]["mass_kg"] == 1.4
    assert len({r.run_id for r in runs}) == 4


def test_a_run_keeps_its_id_whatever_the_order_of_the_axes(tmp_path: Path) -> None:
    a = expand(load(write(tmp_path, '"faults.0.loss" = [0.2, 0.4]\nseed = [1, 2]\n')))
    b = expand(load(write(tmp_path, 'seed = [2, 1]\n"faults.0.loss" = [0.4, 0.2]\n')))
    assert {r.run_id for r in a} == {r.run_id for r in b}
    c = expand(load(write(tmp_path, '"faults.0.loss" = [0.2, 0.4]\nseed = [1, 3]\n')))
    assert len({r.run_id for r in a} & {r.run_id for r in c}) == 2  # seed 1 only


def test_tables_an_axis_makes_do_not_make_the_id_depend_on_the_axis_order(
    tmp_path: Path,
) -> None:
    axes = ('"mission.rho" = [0.9]\n', '"companion.lqr.r_wrench" = [[1.0, 1.0, 1.0, 1.0]]\n')
    a = expand(load(write(tmp_path, axes[0] + axes[1])))
    b = expand(load(write(tmp_path, axes[1] + axes[0])))
    assert [r.run_id for r in a] == [r.run_id for r in b]


def test_two_combinations_that_are_one_flight_are_refused(tmp_path: Path) -> None:
    # the later axis overwrites the table the earlier one set: both runs fly "passive"
    axes = '"companion.mode" = ["ftc", "passive"]\ncompanion = [{mode = "passive"}]\n'
    with pytest.raises(ConfigError, match=r"are the same flight"):
        load(write(tmp_path, axes))


def test_nominal_flies_without_the_fault_so_hover_stays_possible(tmp_path: Path) -> None:
    c = load(write(tmp_path, '"faults.0.loss" = [0.5]\n"companion.mode" = ["nominal", "ftc"]\n'))
    assert [(r.mode, r.hover_possible) for r in c.runs] == [("nominal", True), ("ftc", False)]


def test_no_one_limit_when_the_vehicle_or_rho_is_swept(tmp_path: Path) -> None:
    hover, plan = limits(load(write(tmp_path, '"faults.0.loss" = [0.2]\n')))
    assert hover is not None and plan is not None and plan == pytest.approx(hover)  # rho 1
    assert limits(load(write(tmp_path, '"vehicle.mass_kg" = [1.4, 1.6]\n'))) == (None, None)
    assert limits(load(write(tmp_path, '"mission.rho" = [0.9, 1.0]\n'))) == (None, None)


def test_a_table_that_is_missing_is_made_an_array_entry_is_not() -> None:
    s: dict[str, object] = {"faults": [{"motor": 1}]}
    set_path(s, "companion.fdd.threshold", 0.1)
    assert s["companion"] == {"fdd": {"threshold": 0.1}}
    with pytest.raises(ConfigError, match=r"the base has no faults.1 \(1 entries\)"):
        set_path(s, "faults.1.motor", 2)
    with pytest.raises(ConfigError, match=r"the base has no sensors array"):
        set_path(s, "sensors.0.noise", 2)  # an index into nothing is not a new table
    with pytest.raises(ConfigError, match=r"faults\.0\.motor is a value, not a table"):
        set_path(s, "faults.0.motor.x", 2)


@pytest.mark.parametrize(
    ("text", "error"),
    [
        ('[axes]\n"faults.3.loss" = [0.1]\n', "the base has no faults.3"),
        ("[axes]\nseed = []\n", "must be a non-empty list"),
        ("[axes]\nseed = 3\n", "must be a non-empty list"),
        ('colour = "red"\n', "unknown field 'colour'"),
        ("[axes]\nseed = [1, 2, 1]\n", "lists 1 twice"),
        (
            '[axes]\n"mision.rho" = [0.9]\n',
            r"the run mision.rho=0.9: unknown top-level field 'mision'",
        ),
        (
            '[axes]\n"companion.mode" = ["ftc", "ftc-replan"]\n',
            r"the run companion.mode='ftc-replan': \[companion\] mode must be one of",
        ),
        ('[axes]\n"mission.rho" = [0.0]\n', r"rho must be in \(0, 1\]"),
        ('keep_logs = "yes"\n', "keep_logs must be true or false"),
    ],
)
def test_a_bad_campaign_file_is_one_line_naming_the_problem(
    tmp_path: Path, text: str, error: str
) -> None:
    (tmp_path / "base.toml").write_text(BASE)
    path = tmp_path / "c.toml"
    path.write_text('base = "base.toml"\n' + text)
    with pytest.raises(ConfigError, match=error) as info:
        expand(load(path))
    assert "\n" not in str(info.value) and str(path) in str(info.value)


def test_a_missing_base_is_named(tmp_path: Path) -> None:
    path = tmp_path / "c.toml"
    path.write_text('base = "nowhere.toml"\n')
    with pytest.raises(ConfigError, match=r"base .*nowhere.toml: cannot read"):
        load(path)


def test_hover_is_impossible_past_the_limit_loss(tmp_path: Path) -> None:
    c = load(write(tmp_path, '"faults.0.loss" = [0.42, 0.44]\n'))
    limit = hover_limit_loss(c.base)
    assert 0.42 < limit < 0.44  # 1.4 kg: mg/4K is 0.0286 of the 0.05 range
    assert [r.hover_possible for r in expand(c)] == [True, False]


SUMMARY = {
    "mission_time_s": 2.5,
    "goal_reached": True,
    "final_error_m": float("nan"),
    "peak_pwm": [0.03, 0.05, 0.03, 0.03],
    "saturated_after_tr_s": [0.0, 0.25, 0.0, 0.0],
    "fault_true": [{"motor": 2, "loss": 0.3, "at_s": 3.0}],
    "detected_at_s": 3.1,
    "diagnosed_motor": 2,
    "loss_estimate": 0.29,
    "crashed": False,
    "t_frep_s": None,
}


def test_a_row_holds_the_summary_flat_and_reads_back(tmp_path: Path) -> None:
    run, other = expand(load(write(tmp_path, '"faults.0.loss" = [0.3, 0.4]\n')))
    r = results.row(run, Outcome(run.run_id, True, None, 2.0, SUMMARY))
    assert r["peak_pwm_2"] == "0.05" and r["saturated_after_tr_s_2"] == "0.25"
    assert r["final_error_m"] == "" and r["t_frep_s"] == "" and r["faults.0.loss"] == "0.3"
    failed = results.row(other, Outcome(other.run_id, False, "the plant did not start", 0.5, None))
    results.write(tmp_path, [r, failed], ("faults.0.loss",))
    back = results.read(tmp_path)
    assert back[run.run_id] == r
    assert back[other.run_id]["error"] == "the plant did not start"
    assert back[other.run_id]["status"] == "failed" and back[other.run_id]["peak_pwm_2"] == ""
    assert list(back[run.run_id])[:3] == ["run_id", "faults.0.loss", "mode"]


def _row(run: Run, mode: str, motor: int, loss: float, sat: float, goal: bool) -> results.Row:
    """A row as a sweep over motor x loss at onset 3 s would write it."""
    s = dict(SUMMARY, goal_reached=goal, fault_true=[{"motor": motor, "loss": loss, "at_s": 3.0}])
    s["saturated_after_tr_s"] = [sat if m == motor else 0.0 for m in range(1, 5)]
    s["diagnosed_motor"] = motor
    r = results.row(run, Outcome(run.run_id, True, None, 1.0, s))
    axes = {"faults.0.motor": str(motor), "faults.0.loss": str(loss), "faults.0.at_s": "3.0"}
    return {**r, **axes, "mode": mode}


def test_the_report_counts_per_mode_and_draws_the_grid(tmp_path: Path) -> None:
    run = expand(load(write(tmp_path, '"faults.0.motor" = [1]\n')))[0]
    rows = [
        _row(run, "ftc", 1, 0.2, 0.0, True),
        _row(run, "ftc", 1, 0.4, 0.5, False),
        _row(run, "ftc+replan", 1, 0.2, 0.0, True),
        _row(run, "ftc+replan", 1, 0.4, 0.3, True),
    ]
    table = campaign_report.summary_table(rows)
    ftc = next(line for line in table.splitlines() if line.startswith("| ftc |"))
    assert ftc.split("|")[4].strip() == "1"  # goal reached once of two
    assert ftc.split("|")[11].strip() == "1/2"  # the damaged motor saturated once
    grid = campaign_report.grid(rows)
    assert grid is not None
    assert "ftc\n  onset  3.000 s  .X" in grid and "ftc+replan\n  onset  3.000 s  .s" in grid
    assert campaign_report.grid([*rows, rows[0]]) is None  # two runs in a cell: no grid


@pytest.mark.parametrize(
    ("workers", "expected"),
    [
        (1, [(0, 1)]),  # one at a time, as `run` flies one mode: plant and companion apart
        (2, [(1, 1), (0, 0)]),  # a CPU each: the two workers side by side
        (3, [None, None, None]),  # more workers than CPUs: unpinned
    ],
    ids=["one", "a-cpu-each", "oversubscribed"],
)
def test_where_a_local_workers_flight_goes(
    monkeypatch: pytest.MonkeyPatch, workers: int, expected: list[tuple[int, int] | None]
) -> None:
    import threading
    import time

    from companion.flights import execute

    placed: list[tuple[int, int] | None] = []
    gate = threading.Barrier(workers, timeout=10)

    def fly_mode(*args: object, cpus: tuple[int, int] | None, **kw: object) -> dict[str, object]:
        placed.append(cpus)
        gate.wait()  # every worker holds its slot before any gives it back
        time.sleep(0.01)
        return {"ok": False, "error": "not flown"}

    monkeypatch.setattr(execute, "fly_mode", fly_mode)
    monkeypatch.setattr(execute, "loop_cpus", lambda: (1, 0))
    tasks = [execute.Task(str(k), BASE, "ftc") for k in range(workers)]
    outcomes: list[Outcome] = []
    execute.run_local(tasks, workers, outcomes.append)
    assert [o.error for o in outcomes] == ["not flown"] * workers
    assert sorted(placed, key=str) == sorted(expected, key=str)
