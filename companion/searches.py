"""Where the decision at t_r runs in real time: on a thread beside the control loop.

:class:`CompanionCore` hands its decision to an executor (``searches``) and takes the
answer in the period it is in. This one starts what it is given only when the session
says the period's command is out (:meth:`SearchesAfterSend.start`), so the search does not
compete for the GIL with the period that asked for it; while it runs, the loop waits at
most ``switch_interval_s`` for the GIL (Python's default, 5 ms, would be a period).
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from concurrent.futures import Executor, Future, ThreadPoolExecutor
from functools import partial
from typing import Any

SWITCH_INTERVAL_S = 0.0005


class SearchesAfterSend(Executor):
    def __init__(self, switch_interval_s: float = SWITCH_INTERVAL_S) -> None:
        sys.setswitchinterval(switch_interval_s)
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="decision")
        self._queued: list[tuple[Future[Any], Callable[..., Any], tuple[Any, ...]]] = []

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future[Any]:
        """A future for ``fn(*args)``, which starts at the next :meth:`start`."""
        future: Future[Any] = Future()
        self._queued.append((future, partial(fn, **kwargs), args))
        return future

    def start(self) -> None:
        """Start what was submitted since the last call (the period's command is out)."""
        for future, fn, args in self._queued:
            self._pool.submit(fn, *args).add_done_callback(partial(_copy, future))
        self._queued.clear()

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        """Stop the thread; what was never started is cancelled. A search already running
        runs to its end (a thread cannot be stopped) or until the process leaves, its
        answer unread."""
        for future, _, _ in self._queued:
            future.cancel()
        self._queued.clear()
        self._pool.shutdown(wait=wait, cancel_futures=cancel_futures)


def _copy(to: Future[Any], done: Future[Any]) -> None:
    if done.cancelled():
        to.cancel()
    elif (exc := done.exception()) is not None:
        to.set_exception(exc)
    else:
        to.set_result(done.result())
