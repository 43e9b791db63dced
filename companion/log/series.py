"""A figure's time series read from a log of any length in bounded memory.

A line of the report's figure is a few hundred pixels wide; an hour's flight has 720,000
periods. Up to :data:`MAX_ROWS` rows a series keeps every row (every shipped scenario's
figure draws every period); beyond, each bucket of rows is kept as two, its first time
and its last, with each column's minimum and maximum in the order they came (a step
stays a step, not a spike). The peaks the figure shows stay exact, and memory does not
grow with the flight.
"""

from __future__ import annotations

import math
from array import array
from collections.abc import Sequence

import numpy as np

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
        self.finite = self.finite and all(math.isfinite(v) for v in row)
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
