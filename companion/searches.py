"""Where the decision at t_r runs in real time: in a process beside the control loop.

:class:`CompanionCore` hands its decision to an executor (``searches``) and takes the
answer in the period it is in. This one starts what it is given only when the session
says the period's command is out (:meth:`SearchesAfterSend.start`), in a worker process
forked before the flight: the search (0.1-0.4 s of CPU) runs on the other CPU and never
holds the loop's GIL. (On a thread, the loop waited for the GIL each time it took it back
from a socket: periods of 10-21 ms in two of four 20 s flights, all while the search ran;
docs/BENCHMARKS.md, twentieth session.) The decision is a pure function of what it is
given (:func:`~companion.decision.decide`), so the process answers what a thread would.

No thread of the loop's process waits for the answer: each :meth:`~SearchesAfterSend.start`
(every period, after the send) also takes whatever answers have come back, so the core
sees an answer in the period after it came.
"""

from __future__ import annotations

import multiprocessing
import pickle
import signal
from collections import deque
from collections.abc import Callable
from concurrent.futures import Executor, Future
from functools import partial
from multiprocessing.connection import Connection
from multiprocessing.context import ForkContext, SpawnContext
from typing import Any

from companion.cpus import leave_the_loops_cpu


class WorkerGoneError(RuntimeError):
    """The decision's process ended before it answered."""


def _context() -> ForkContext | SpawnContext:
    """fork where there is one: the worker starts with the companion's modules loaded
    (milliseconds, not the second a fresh interpreter's imports take)."""
    if "fork" in multiprocessing.get_all_start_methods():
        return multiprocessing.get_context("fork")
    return multiprocessing.get_context("spawn")


class SearchesAfterSend(Executor):
    def __init__(self) -> None:
        ctx = _context()
        self._conn, theirs = ctx.Pipe()
        self._worker = ctx.Process(
            target=_serve, args=(theirs, self._conn), name="decision", daemon=True
        )
        self._worker.start()
        theirs.close()
        self._queued: list[tuple[Future[Any], Callable[..., Any], tuple[Any, ...]]] = []
        self._running: deque[Future[Any]] = deque()  # sent to the worker, in order

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future[Any]:
        """A future for ``fn(*args, **kwargs)``, which starts at the next :meth:`start`
        (``fn`` and its arguments must pickle: they go to the worker)."""
        future: Future[Any] = Future()
        self._queued.append((future, partial(fn, **kwargs), args))
        return future

    def start(self) -> None:
        """Take the answers that have come back, then start what was submitted since the
        last call (the period's command is out)."""
        self._take_answers()
        for future, fn, args in self._queued:
            if not future.set_running_or_notify_cancel():
                continue
            try:
                self._conn.send((fn, args))
            except (OSError, pickle.PicklingError, TypeError, AttributeError) as exc:
                future.set_exception(exc)
            else:
                self._running.append(future)
        self._queued.clear()

    def _take_answers(self) -> None:
        try:
            while self._running and self._conn.poll():
                ok, value = _answer(self._conn)
                future = self._running.popleft()
                if ok:
                    future.set_result(value)
                else:
                    future.set_exception(value)
        except (EOFError, OSError):
            while self._running:
                self._running.popleft().set_exception(WorkerGoneError("the decision process ended"))

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        """Stop the worker (a search it is running is abandoned, its answer unread); what
        was never started is cancelled."""
        for future, _, _ in self._queued:
            future.cancel()
        self._queued.clear()
        if self._worker.is_alive():
            self._worker.kill()
        self._worker.join(timeout=5.0 if wait else 0.5)
        self._conn.close()


def _answer(conn: Connection) -> tuple[bool, Any]:
    """The next answer; one that does not unpickle here (an object this process cannot
    rebuild, say) fails its search instead of the loop (the message is read
    whole before it is unpickled, so the next one is still in step)."""
    try:
        answer: tuple[bool, Any] = conn.recv()
    except (EOFError, OSError):
        raise
    except Exception as exc:  # whatever unpickling an unknown answer raises
        return False, WorkerGoneError(f"the decision's answer could not be read: {exc!r}")
    return answer


def _serve(conn: Connection, parents: Connection) -> None:
    """The worker: answer each ``(fn, args)`` with ``(True, result)`` or ``(False, error)``
    until the companion's end of the pipe closes (it ended, however it ended)."""
    parents.close()  # only the companion's copy then keeps the pipe open
    leave_the_loops_cpu()
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the companion's to handle
    while True:
        try:
            fn, args = conn.recv()
        except (EOFError, OSError):
            return
        try:
            answer: tuple[bool, Any] = (True, fn(*args))
        except Exception as exc:  # handed back whole, as a thread's would be
            answer = (False, exc)
        try:
            conn.send(answer)
        except (pickle.PicklingError, TypeError, AttributeError) as exc:
            conn.send((False, RuntimeError(f"the decision's answer does not pickle: {exc}")))
        except (BrokenPipeError, OSError):
            return
