"""``qball-ftc campaign`` (issue 14): real lockstep flights over loopback UDP, through the
local pool and through a Dask ``LocalCluster``, with the same rows; resume; a broken run
is recorded and the rest complete."""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import pytest
from distributed import LocalCluster

from companion.cli.companion import WALL_CLOCK_FIELDS
from tests.integration.conftest import ROOT

TIMEOUT_S = 600  # generous: a few short flights
WALL_CLOCK = {*WALL_CLOCK_FIELDS, "run_wall_s"}

BASE = (ROOT / "scenarios" / "paper-fig8.toml").read_text()
CAMPAIGN = """base = "base.toml"
keep_logs = true
[axes]
"faults.0.motor" = [1, 2]
"faults.0.loss" = [0.3, 1.5]   # 1.5 is no loss of effectiveness: the plant refuses it
"companion.mode" = ["ftc"]
"""


@pytest.fixture
def campaign_file(tmp_path: Path) -> Path:
    (tmp_path / "base.toml").write_text(BASE.replace("duration_s = 40.0", "duration_s = 7.0"))
    path = tmp_path / "c.toml"
    path.write_text(CAMPAIGN)
    return path


def campaign(path: Path, out: Path, *args: str) -> subprocess.CompletedProcess[str]:
    cmd = [sys.executable, "-m", "companion.cli.main", "campaign", str(path), "--out", str(out)]
    return subprocess.run(cmd + list(args), capture_output=True, text=True, timeout=TIMEOUT_S)


def rows(out: Path) -> list[dict[str, str]]:
    with (out / "results.csv").open(newline="") as fh:
        return list(csv.DictReader(fh))


def flight_fields(r: dict[str, str]) -> dict[str, str]:
    return {k: v for k, v in r.items() if k not in WALL_CLOCK}


def test_pool_and_dask_fly_the_same_rows_and_a_broken_run_is_recorded(
    campaign_file: Path, tmp_path: Path
) -> None:
    pooled = campaign(campaign_file, tmp_path / "pool", "--workers", "2", "--quiet")
    assert pooled.returncode == 1, pooled.stderr  # two runs failed, the others flew
    assert "4 runs, 0 done already, 4 to fly with 2 workers" in pooled.stdout
    got = rows(tmp_path / "pool")
    assert [(r["faults.0.motor"], r["faults.0.loss"], r["status"]) for r in got] == [
        ("1", "0.3", "ok"), ("1", "1.5", "failed"), ("2", "0.3", "ok"), ("2", "1.5", "failed"),
    ]  # fmt: skip
    broken = got[1]
    assert "faults[0].loss must be in [0, 1], got 1.5" in broken["error"]
    assert "/tmp/" not in broken["error"]  # named by the run, not by a worker's folder
    for r, motor in ((got[0], 1), (got[2], 2)):
        assert r["diagnosed_motor"] == str(motor) and r["steps"] == "1400"
        assert abs(float(r["loss_estimate"]) - 0.3) < 0.05
        assert (tmp_path / "pool" / "logs" / f"{r['run_id']}.mcap").stat().st_size > 100_000
    assert (tmp_path / "pool" / "campaign.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "| ftc | 4 | 2 | " in (tmp_path / "pool" / "summary.md").read_text()

    with LocalCluster(
        n_workers=2, threads_per_worker=1, dashboard_address=None, processes=True
    ) as cluster:
        on_dask = campaign(
            campaign_file, tmp_path / "dask", "--scheduler", cluster.scheduler_address, "--quiet"
        )
    assert on_dask.returncode == 1, on_dask.stderr
    assert f"4 to fly on {cluster.scheduler_address}" in on_dask.stdout
    assert [flight_fields(r) for r in rows(tmp_path / "dask")] == [flight_fields(r) for r in got]


def test_a_campaign_run_again_skips_what_is_done(campaign_file: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    campaign_file.write_text(CAMPAIGN.replace("[1, 2]", "[1]"))
    first = campaign(campaign_file, out, "--quiet")
    assert "2 runs, 0 done already, 2 to fly" in first.stdout, first.stderr
    before = {r["run_id"]: r for r in rows(out)}
    campaign_file.write_text(CAMPAIGN.replace("[1, 2]", "[1, 3]"))  # one more motor
    again = campaign(campaign_file, out, "--quiet")
    # the finished run is skipped; the failed one is flown again, with motor 3's two
    assert "4 runs, 1 done already, 3 to fly" in again.stdout, again.stderr
    after = {r["run_id"]: r for r in rows(out)}
    done = next(k for k, r in before.items() if r["status"] == "ok")
    assert after[done] == before[done]  # not flown again: even its wall time is the same
    assert len(after) == 4 and sum(r["status"] == "ok" for r in after.values()) == 2
    # narrowed again: motor 3's rows leave the results and the report, kept aside ...
    campaign_file.write_text(CAMPAIGN.replace("[1, 2]", "[1]"))
    narrowed = campaign(campaign_file, out, "--quiet")
    assert "2 rows of runs this campaign no longer has: moved to results.old.csv" in (
        narrowed.stdout
    )
    assert {r["faults.0.motor"] for r in rows(out)} == {"1"}
    assert "| ftc | 2 | 1 | " in (out / "summary.md").read_text()
    # ... and come back when the campaign has them again, not flown twice
    campaign_file.write_text(CAMPAIGN.replace("[1, 2]", "[1, 3]"))
    back = campaign(campaign_file, out, "--quiet")
    assert "4 runs, 2 done already, 2 to fly" in back.stdout, back.stderr
    assert {r["run_id"]: r for r in rows(out)}.keys() == after.keys()
    assert not (out / "results.old.csv").exists()


@pytest.mark.parametrize(
    ("text", "args", "error"),
    [
        ('base = "missing.toml"\n', (), "missing.toml: cannot read"),
        (CAMPAIGN.replace('["ftc"]', '["ftc", "fct"]'), (), "mode must be one of"),
        (CAMPAIGN, ("--scheduler", "http://127.0.0.1:8787"), "--scheduler http://127.0.0.1:8787"),
        (CAMPAIGN, ("--workers", "0"), "--workers: must be at least 1"),
    ],
)
def test_a_bad_campaign_or_argument_is_one_line_and_writes_nothing(
    campaign_file: Path, tmp_path: Path, text: str, args: tuple[str, ...], error: str
) -> None:
    campaign_file.write_text(text)
    done = campaign(campaign_file, tmp_path / "out", *args)
    assert done.returncode == 2
    assert done.stderr.count("\n") == 1 and error in done.stderr, done.stderr
    assert not (tmp_path / "out").exists()
