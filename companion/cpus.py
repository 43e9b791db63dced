"""Where the companion's helper processes work: beside the control loop, not on its CPU."""

from __future__ import annotations

import contextlib
import os


def leave_the_loops_cpu() -> None:
    """Move a process forked from the companion (the log's writer, the decision's worker)
    off the companion's CPU when the companion is pinned to one (``qball-ftc run`` pins
    every lockstep flight; the fork inherits that pinning), to the other CPUs (a lone
    flight's plant's, which idles while the companion computes): it then works beside the
    control loop, not between its turns. An unpinned companion's helpers stay free."""
    mine = os.sched_getaffinity(0)
    others = set(range(os.cpu_count() or 1)) - mine
    if len(mine) == 1 and others:
        with contextlib.suppress(OSError):
            os.sched_setaffinity(0, others)
