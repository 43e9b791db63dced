"""Shared timing helpers for the bench scripts: medians and p99 over many repetitions."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable


def sample_us(fn: Callable[[], object], repeats: int, warmup: int = 200) -> list[float]:
    """Wall time of each call of ``fn`` in microseconds."""
    for _ in range(warmup):
        fn()
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter_ns()
        fn()
        out.append((time.perf_counter_ns() - t0) / 1000.0)
    return out


def summary(samples_us: list[float]) -> str:
    s = sorted(samples_us)
    p99 = s[min(len(s) - 1, int(0.99 * len(s)))]
    return f"median {statistics.median(s):8.1f} us   p99 {p99:8.1f} us   (n={len(s)})"
