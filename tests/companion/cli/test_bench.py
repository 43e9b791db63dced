"""``qball-ftc bench``: the suite of the checkout runs a section and writes its table and
its numbers (the figures themselves are docs/BENCHMARKS-SUITE.md's business)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path


def bench(*args: str) -> subprocess.CompletedProcess[str]:
    cmd = [sys.executable, "-m", "companion.cli.main", "bench", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=600)


def test_a_section_writes_its_figures_as_a_table_and_as_json(tmp_path: Path) -> None:
    done = bench("--only", "planner", "--quick", "--out", str(tmp_path))
    assert done.returncode == 0, done.stderr
    data = json.loads((tmp_path / "benchmarks.json").read_text())
    names = [f["name"] for f in data["results"]["planner"]]
    assert names == ["t_f, closed form vs numeric", "moving-state re-plan incl. certificate"]
    closed_vs_numeric, replan = data["results"]["planner"]
    assert closed_vs_numeric["value"] > 1.0  # the closed form is the faster one
    assert replan["unit"] == "ms" and replan["aim"] == "<= 0.2" and replan["value"] > 0
    assert data["machine"]["cpus"] >= 1 and data["machine"]["versions"]["numpy"]
    table = (tmp_path / "BENCHMARKS-SUITE.md").read_text()
    assert "| planner | moving-state re-plan incl. certificate |" in table
    assert "python -m bench --out" in table  # the command that produced it


def test_an_unknown_section_is_one_line(tmp_path: Path) -> None:
    done = bench("--only", "warp-drive", "--out", str(tmp_path))
    assert done.returncode == 2
    assert "no section 'warp-drive'" in done.stderr and done.stderr.count("\n") == 1
