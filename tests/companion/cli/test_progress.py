"""The run's progress: the companion's progress lines feed the bar, its other lines are
printed tagged with the mode (on a terminal or not)."""

from __future__ import annotations

import io

import pytest

from companion.cli import progress

LINES = (
    "qball-companion: t=  3.00/40.0 s  x=+0.000 y=+0.000 z=-0.500 m  pitch= +0.0 deg",
    "qball-companion: fault detected: motor 2 (w_hat 0.15)",
    "qball-companion: t= 39.00/40.0 s  x=-1.500 y=+0.000 z=-0.500 m  pitch= +0.0 deg",
    "qball-companion: done: 8000 steps, goal reached True, final error 0.20 cm",
)


def test_progress_lines_feed_the_bar_and_events_are_printed(
    capsys: pytest.CaptureFixture[str],
) -> None:
    screen = io.StringIO()
    with progress.FlightBars(screen, disable=False).bar("ftc", 40.0) as on_line:
        on_line(LINES[0])
        assert "ftc" in screen.getvalue() and " 3/40 sim s" in screen.getvalue()
        assert "x real time" in screen.getvalue()
        for line in LINES[1:]:
            on_line(line)
    assert "40/40 sim s" in screen.getvalue()  # "done" fills the bar: the flight is over
    out = capsys.readouterr().out
    assert "  [ftc] qball-companion: fault detected: motor 2 (w_hat 0.15)\n" in out
    assert "[ftc] qball-companion: done: 8000 steps" in out
    assert "t=  3.00/40.0" not in out  # the bar's, not a line


def test_off_a_terminal_there_is_no_bar_but_the_events_print(
    capsys: pytest.CaptureFixture[str],
) -> None:
    screen = io.StringIO()  # not a terminal: tqdm's disable=None hides the bar
    with progress.FlightBars(screen).bar("passive", 40.0) as on_line:
        for line in LINES:
            on_line(line)
    assert screen.getvalue() == ""
    assert "[passive] qball-companion: fault detected" in capsys.readouterr().out


def test_the_progress_pattern_reads_the_companions_line() -> None:
    match = progress.PROGRESS_LINE.search(LINES[2])
    assert match is not None and (match.group(1), match.group(2)) == ("39.00", "40.0")
    assert progress.PROGRESS_LINE.search("qball-companion: plan (mission): t_f 2.340s") is None
