"""What a decision's searches compute more than once, kept while it lasts.

A decision at t_r (companion/decision.py) tries its re-plans in rounds, under the yaw
shift the plans count on and then twice that: each round's searches probe the same
durations from the same state, and neither the expected signal rows of a duration (they
depend on the tilt, on whether yaw is free and on the graces, not on the bounds'
values) nor a row's exact extrema depend on the bounds. Inside :func:`remembering` they are computed
once (:func:`~companion.planning.quadrotor.signal_rows`,
:func:`~companion.planning.extrema.extrema`, keyed by their exact inputs), so the
answers are the same numbers bit for bit. On paper-lab's decision 77 of 141 signal-row
computations and 86 of 217 rows' extrema were repeats (docs/BENCHMARKS.md, issue 13's
seventeenth session). Outside it (a lone plan, which repeats nothing) nothing is kept.

The memo belongs to the context that opened it (a decision in its process beside the
loop does not share it with the loop) and forgets everything once it holds
:data:`MAX_ENTRIES` of a kind.
"""

from __future__ import annotations

from collections.abc import Hashable, Iterator
from contextlib import contextmanager
from contextvars import ContextVar
from typing import Any

MAX_ENTRIES = 4096  # a decision's probes fit many times over


class Memo:
    """Values by key, per kind of computation."""

    def __init__(self) -> None:
        self._values: dict[str, dict[Hashable, Any]] = {}

    def get(self, kind: str, key: Hashable) -> Any:
        return self._values.get(kind, {}).get(key)

    def put(self, kind: str, key: Hashable, value: Any) -> None:
        values = self._values.setdefault(kind, {})
        if len(values) >= MAX_ENTRIES:
            values.clear()
        values[key] = value


_ACTIVE: ContextVar[Memo | None] = ContextVar("planning_memo", default=None)


def active() -> Memo | None:
    """The memo of the decision under way in this context, if one is."""
    return _ACTIVE.get()


@contextmanager
def remembering() -> Iterator[Memo]:
    """Keep what the planner computes until the block ends (nested: the outer one's)."""
    memo = _ACTIVE.get()
    if memo is not None:
        yield memo
        return
    token = _ACTIVE.set(memo := Memo())
    try:
        yield memo
    finally:
        _ACTIVE.reset(token)
