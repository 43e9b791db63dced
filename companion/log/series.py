"""A figure's time series read from a log of any length in bounded memory, and the same
series gathered while the log is written.

A line of the report's figure is a few hundred pixels wide; an hour's flight has 720,000
periods. Up to :data:`MAX_ROWS` rows a series keeps every row (every shipped scenario's
figure draws every period); beyond, each bucket of rows is kept as two, its first time
and its last, with each column's minimum and maximum in the order they came (a step
stays a step, not a spike). The peaks the figure shows stay exact, and memory does not
grow with the flight.
"""

from __future__ import annotations

import math
import os
import pickle
from array import array
from collections import Counter
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:  # channels imports the core: not for a report
    from companion.log.channels import PeriodViews

MAX_ROWS = 20_000  # per series: a 100 s flight, sample by sample


class Series:
    """Rows ``(t, values...)`` of one width, added in time order."""

    def __init__(self, width: int, expected_rows: int) -> None:
        self.width = width
        self.every = 1 if expected_rows <= MAX_ROWS else math.ceil(expected_rows / (MAX_ROWS // 2))
        self.rows = 0  # added, not kept
        self.finite = True
        self._kept = array("d")
        self._bucket: list[Sequence[float]] = []

    def add(self, row: Sequence[float]) -> None:
        self.rows += 1
        self.finite = self.finite and all(map(math.isfinite, row))
        if self.every == 1:
            self._kept.extend(row)
            return
        self._bucket.append(row)
        if len(self._bucket) == self.every:
            self._close_bucket()

    def _close_bucket(self) -> None:
        columns = list(zip(*self._bucket, strict=True))
        first, last = [columns[0][0]], [columns[0][-1]]
        for c in columns[1:]:  # each column's extremes in the order they came
            lo = min(range(len(c)), key=c.__getitem__)
            hi = max(range(len(c)), key=c.__getitem__)
            first.append(c[min(lo, hi)])
            last.append(c[max(lo, hi)])
        self._kept.extend(first)
        self._kept.extend(last)
        self._bucket = []

    def array(self) -> np.ndarray:
        """What is kept, shape (n, width) (n = 0: shape (0,), as ``np.array([])``)."""
        if self._bucket:
            self._close_bucket()
        if not self._kept:
            return np.array([])
        return np.frombuffer(self._kept, dtype=float).reshape(-1, self.width).copy()


# The topics of a period's views that the figure draws (FigureSeries.add_period), then
# those of other records.
PERIOD_TOPICS = ("/vehicle/state", "/companion/reference", "/companion/control", "/companion/fdd")
SERIES_TOPICS = (*PERIOD_TOPICS, "/truth/fault", "/companion/decision")


class FigureSeries:
    """The report's series of one log, filled message by message (``counts``: each topic's
    number of messages, which decides how far a long series is thinned)."""

    def __init__(self, counts: dict[str, int]) -> None:
        self.counts = counts
        self.state = Series(6, counts.get("/vehicle/state", 0))
        self.ref = Series(5, counts.get("/companion/reference", 0))
        self.ctrl = Series(5, counts.get("/companion/control", 0))
        self.fdd = Series(5, counts.get("/companion/fdd", 0))
        self.truth: dict[int, Series] = {}
        self.decisions: list[dict[str, Any]] = []

    def add(self, topic: str, d: Any) -> None:
        if topic == "/vehicle/state":
            self.state.add([d["t_s"], *d["pos_ned_m"], d["rpy_rad"][1], d["rpy_rad"][2]])
        elif topic == "/companion/reference":
            self.ref.add([d["t_s"], *d["pos_ned_m"], d["pitch_rad"]])
        elif topic == "/companion/control":
            self.ctrl.add([d["t_s"], *d["pwm_cmd"]])
        elif topic == "/companion/fdd":
            self.fdd.add([d["t_s"], *d["w_hat"]])
        elif topic == "/truth/fault":
            motor = d["motor"]
            if motor not in self.truth:
                self.truth[motor] = Series(2, self.counts.get("/truth/fault", 0))
            self.truth[motor].add((d["t_s"], d["w"]))
        else:
            self.decisions.append(d)

    def add_period(self, p: PeriodViews) -> None:
        """A period's rows of the four series its views feed, as :meth:`add` takes them
        from the views (the recorder's writer has the numbers before the text)."""
        self.state.add([p.t_s, *p.pos_ned_m, p.rpy_rad[1], p.rpy_rad[2]])
        self.ref.add([p.t_s, *p.ref_pos_ned_m, p.ref_rpy_rad[1]])
        self.ctrl.add([p.t_s, *p.pwm_cmd])
        self.fdd.add([p.t_s, *p.w_hat])

    def arrays(self) -> dict[str, Any]:
        return {
            "state": self.state.array(),
            "ref": self.ref.array(),
            "ctrl": self.ctrl.array(),
            "fdd": self.fdd.array(),
            "truth": {m: [tuple(r) for r in t.array().tolist()] for m, t in self.truth.items()},
            "decisions": self.decisions,
            "steps": self.state.rows,
            "finite": self.state.finite,
        }


class FigureTap:
    """The report's series gathered by the log's writer from the messages it writes, in
    the order it writes them, while no topic has more than :data:`MAX_ROWS` messages: then
    reading the log back keeps every row as well, and both are the same numbers
    (tests/integration/test_log.py holds them to each other). ``qball-ftc run`` draws from
    them instead of reading its log back: parsing a 40 s flight's 32,000 JSON views took
    0.3 s, an eighth of the flight's own time. Longer flights are thinned by their final
    counts, which the writer does not know ahead: the tap gives up, and the figure reads
    the log."""

    def __init__(self) -> None:
        self.series: FigureSeries | None = FigureSeries(dict.fromkeys(SERIES_TOPICS, MAX_ROWS))
        self.counts: Counter[str] = Counter()

    def add(self, topic: str, d: Any) -> None:
        if self.series is None:
            return
        self.counts[topic] += 1
        if self.counts[topic] > MAX_ROWS:
            self.series = None  # thinned when read back: this would draw something else
            return
        self.series.add(topic, d)

    def add_period(self, p: PeriodViews) -> None:
        """A period's views (:meth:`FigureSeries.add_period`): one message on each of
        :data:`PERIOD_TOPICS`."""
        if self.series is None:
            return
        self.counts.update(PERIOD_TOPICS)
        if any(self.counts[topic] > MAX_ROWS for topic in PERIOD_TOPICS):
            self.series = None
            return
        self.series.add_period(p)

    def save(self, path: str | Path) -> bool:
        """The series to ``path``, whole or not at all (never an older file left there);
        False if the tap gave up or the file could not be written (the figure then reads
        the log)."""
        path, tmp = Path(path), Path(f"{path}.part")
        try:
            path.unlink(missing_ok=True)
            if self.series is None:
                return False
            with tmp.open("wb") as f:
                pickle.dump(self.series.arrays(), f, protocol=pickle.HIGHEST_PROTOCOL)
            os.replace(tmp, path)
        except OSError:
            tmp.unlink(missing_ok=True)
            return False
        return True


def load_figure_series(path: str | Path) -> dict[str, Any] | None:
    """What :meth:`FigureTap.save` wrote (a private file of this run's own writer), or None
    if there is none or it is not such a file."""
    try:
        with Path(path).open("rb") as f:
            arrays = pickle.load(f)
    except (OSError, EOFError, ValueError, TypeError, AttributeError, pickle.UnpicklingError):
        return None
    return arrays if isinstance(arrays, dict) else None
