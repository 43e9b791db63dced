"""``qball-ftc bench``: the suite of the checkout runs a section and writes its table and
its figures (the figures themselves are docs/BENCHMARKS-SUITE.md's business: no test
asserts on a speed)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest


def bench(*args: str) -> subprocess.CompletedProcess[str]:
    cmd = [sys.executable, "-m", "companion.cli.main", "bench", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=600)


def test_a_section_writes_its_figures_as_a_table_and_as_json(tmp_path: Path) -> None:
    done = bench("--only", "estimator", "--quick", "--out", str(tmp_path))
    assert done.returncode == 0, done.stderr
    data = json.loads((tmp_path / "benchmarks.json").read_text())
    assert list(data["results"]) == ["estimator"]
    vectorised, against = data["results"]["estimator"]
    assert vectorised["name"] == "FDD step, vectorised" and vectorised["unit"] == "us"
    assert against["aim"] == ">= 3" and against["what"].startswith("the estimates agree to")
    assert float(against["what"].rsplit(" ", 1)[1]) < 1e-9  # the two filters agree
    assert data["machine"]["versions"]["filterpy"] and data["argv"][:2] == ["--out", str(tmp_path)]
    table = (tmp_path / "BENCHMARKS-SUITE.md").read_text()
    assert "| estimator | FDD step vs plain filterpy (one call per sigma point) |" in table
    assert f"python -m bench --out {tmp_path}" in table  # the command that produced it
    before, after = data["pace_ms"]["estimator"]  # the machine's pace around the section
    assert 0 < before < 10_000 and 0 < after < 10_000
    assert f"| estimator | {before:.1f} ms | {after:.1f} ms |" in table


@pytest.mark.parametrize(
    ("args", "error"),
    [
        (("--only", "warp-drive"), "no section 'warp-drive'"),
        (("--only", ","), "no section named"),
    ],
)
def test_a_bad_section_is_one_line(tmp_path: Path, args: tuple[str, ...], error: str) -> None:
    done = bench(*args, "--out", str(tmp_path))
    assert done.returncode == 2
    assert error in done.stderr and done.stderr.count("\n") == 1


def test_an_out_that_cannot_take_the_results_is_refused_before_measuring(tmp_path: Path) -> None:
    (tmp_path / "a-file").write_text("")
    done = bench("--only", "planner", "--out", str(tmp_path / "a-file" / "x"))
    assert done.returncode == 2 and "--out" in done.stderr and done.stderr.count("\n") == 1


def test_the_real_time_section_counts_the_gaps_and_the_machines(tmp_path: Path) -> None:
    done = bench("--only", "realtime", "--realtime-s", "3", "--out", str(tmp_path))
    assert done.returncode == 0, done.stderr
    figures = json.loads((tmp_path / "benchmarks.json").read_text())["results"]["realtime"]
    median, p99, p999, gaps = figures
    assert 4.0 < median["value"] < 6.0  # the 5 ms period, on the wall clock
    assert median["value"] <= p99["value"] <= p999["value"] and p999["aim"] == "<= 7.5"
    assert all(f["what"] == "run --realtime, paper-lab, ftc+replan, 3 s" for f in (median, p99))
    assert gaps["name"] == "gaps over 10 ms" and gaps["value"] >= 0
    machines = int(gaps["spread"].split()[0])
    assert 0 <= machines <= gaps["value"]
    assert gaps["spread"].endswith("under a stall of the machine")
