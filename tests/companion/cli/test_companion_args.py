"""``qball-companion``'s own arguments: a bad one is one line and exit code 2, before any
link or log is opened."""

from __future__ import annotations

from pathlib import Path

import pytest

from companion.cli.companion import main


@pytest.mark.parametrize(
    ("args", "why"),
    [
        (["--poll-us", "-1"], "--poll-us -1: expected 0..50000"),
        (["--poll-us", "60000"], "--poll-us 60000: expected 0..50000"),
        (["--poll-us", "100", "--realtime"], "--poll-us is for lockstep"),
        (["--figure-series", "/tmp/series"], "--figure-series comes with --record"),
    ],
)
def test_a_bad_option_is_one_line(
    args: list[str], why: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main([*args, "--plant", "udpout:127.0.0.1:9"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("qball-companion: error: " + why), err


def test_a_figure_series_file_that_cannot_be_its_own_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The log itself, or a place that cannot be written: one line before the log opens."""
    log = tmp_path / "run.mcap"
    for series, why in (
        (log, f"--figure-series {log}: the log itself (--record)"),
        (tmp_path / "no" / "such.series", "--figure-series"),
        (tmp_path, f"--figure-series {tmp_path}: cannot write"),
    ):
        argv = ["--plant", "udpout:127.0.0.1:9", "--record", str(log), "--figure-series"]
        assert main([*argv, str(series)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("qball-companion: error: " + why), err
        assert not log.exists()  # nothing opened
