"""The run's progress: the companion's progress lines feed the bar, its other lines are
printed tagged with the mode (on a terminal or not)."""

from __future__ import annotations

import pytest

from companion.cli import progress


def test_progress_lines_feed_the_bar_and_events_are_printed(
    capsys: pytest.CaptureFixture[str],
) -> None:
    with progress.flight_bar("ftc", 40.0) as on_line:
        on_line("qball-companion: t=  3.00/40.0 s  x=+0.000 y=+0.000 z=-0.500 m  pitch= +0.0 deg")
        on_line("qball-companion: fault detected: motor 2 (w_hat 0.15)")
        on_line("qball-companion: done: 8000 steps, goal reached True, final error 0.20 cm")
    out = capsys.readouterr().out
    assert "  [ftc] qball-companion: fault detected: motor 2 (w_hat 0.15)\n" in out
    assert "[ftc] qball-companion: done: 8000 steps" in out
    assert "t=  3.00/40.0" not in out  # the bar's, not a line


def test_the_progress_pattern_reads_the_companions_line() -> None:
    match = progress.PROGRESS_LINE.search("qball-companion: t= 12.00/40.0 s  x=+0.1")
    assert match is not None and (match.group(1), match.group(2)) == ("12.00", "40.0")
    assert progress.PROGRESS_LINE.search("qball-companion: plan (mission): t_f 2.340s") is None
