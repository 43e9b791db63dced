"""The machine's pace: a fixed piece of work of the loop's kind, timed.

A shared machine changes speed within minutes (docs/BENCHMARKS.md, issue 13's nineteenth
session: a 10-million-addition loop took 0.86 s and, 25 minutes later, 1.71 s). The
suite times this before and after each section, so a reader sees whether the machine
stayed the same while a section measured: figures of sections run at different paces
are not comparable, ratios measured inside one section still are.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

CALLS = 2000  # numpy calls on 4-vectors and a 4x4 matrix, and plain float arithmetic


def _work() -> float:
    """Small numpy calls and plain Python arithmetic, as a control period mixes them."""
    a = np.arange(16.0).reshape(4, 4) / 16.0
    v = np.ones(4)
    acc = 0.0
    for _ in range(CALLS):
        v = a @ v
        v = v / (1.0 + float(v.dot(v)))
        for k in range(20):
            acc += k * 0.5
    return acc


def pace_ms(reps: int = 5) -> float:
    """The median time of the work over ``reps`` runs [ms], after one untimed (the first
    run of a process can take twice as long)."""
    _work()
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        _work()
        times.append(time.perf_counter() - t0)
    return 1000.0 * statistics.median(times)
