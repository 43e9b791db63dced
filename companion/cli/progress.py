"""Progress of flights as tqdm bars: one per mode flown, in simulated seconds, with the
speed-up over real time; the companion's other lines (events) print above the bars.

Bars go to stderr and only to a terminal (tqdm's ``disable=None``); the event lines are
printed either way, so a log of the command keeps what happened.
"""

from __future__ import annotations

import re
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import TextIO

# tqdm is imported where a bar or a line is written: ``qball-ftc run`` imports this module
# before its first flight starts, and tqdm's 0.04 s would delay it.

PROGRESS_LINE = re.compile(r"t=\s*([-\d.]+)/([\d.]+) s")
DONE_LINE = "qball-companion: done:"
BAR_FORMAT = "{desc} {bar} {n:.0f}/{total:.0f} sim s [{elapsed}<{remaining}{postfix}]"


class FlightBars:
    """The bars of the flights one command flies, one after the other."""

    def __init__(self, file: TextIO | None = None, disable: bool | None = None) -> None:
        self._file = file
        self._disable = disable  # None: shown on a terminal only
        self._lock = threading.Lock()  # a flight reports from its thread, the tables from another

    def write(self, text: str) -> None:
        """Print ``text`` (stdout) above the bars of the flights still flying."""
        from tqdm import tqdm

        with self._lock:
            tqdm.write(text)

    @contextmanager
    def bar(self, label: str, duration_s: float) -> Iterator[Callable[[str], None]]:
        """A bar for one flight; yields the function that takes each line the companion
        prints."""
        from tqdm import tqdm

        # No monitor thread (it only paces bars that are not updated): the command forks
        # its figures' processes once the flights are down (cli/run.py, draw).
        tqdm.monitor_interval = 0
        bar = tqdm(
            total=round(duration_s, 3),
            desc=f"{label:<11}",
            leave=True,
            disable=self._disable,
            file=self._file or sys.stderr,
            bar_format=BAR_FORMAT,
        )
        t0 = time.monotonic()

        def on_line(line: str) -> None:
            match = PROGRESS_LINE.search(line)
            with self._lock:
                if match is None:
                    tqdm.write(f"  [{label}] {line}")
                    if DONE_LINE in line:  # the last progress line is a second short of the end
                        bar.update(bar.total - bar.n)
                    return
                t_s = float(match.group(1))
                bar.update(max(t_s - bar.n, 0.0))
                wall_s = time.monotonic() - t0
                if wall_s > 0:
                    bar.set_postfix_str(f"{t_s / wall_s:.1f}x real time", refresh=True)

        try:
            yield on_line
        finally:
            with self._lock:
                bar.close()
