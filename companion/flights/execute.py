"""Flying a campaign's runs: a local pool of workers, or a Dask distributed cluster.

A run is self-contained (its scenario travels as TOML text), so a worker needs the
installed package and nothing else: it flies in a temporary folder and sends back the
summary, and the log's bytes when they are kept. A run that fails comes back as a
failed outcome with its error; it never stops the others.
"""

from __future__ import annotations

import queue
import tempfile
import time
import traceback
from collections.abc import Callable, Iterable
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from companion.errors import ConfigError
from companion.flights.process import fly_mode, lone_cpus, loop_cpus


@dataclass(frozen=True)
class Task:
    run_id: str
    scenario_toml: str
    mode: str
    keep_log: bool = False


@dataclass(frozen=True)
class Outcome:
    run_id: str
    ok: bool
    error: str | None
    wall_s: float  # the run timed from outside: start-up, flight, shutdown
    summary: dict[str, Any] | None
    mcap: bytes | None = None


def fly_task(task: Task, cpus: tuple[int, int] | None = None) -> Outcome:
    """Fly one run as two processes in a temporary folder (on whichever machine runs it),
    pinned to ``cpus`` (the plant's and the companion's, as ``fly_mode`` takes them)."""
    t0 = time.monotonic()
    with tempfile.TemporaryDirectory(prefix=f"qball-{task.run_id}-") as tmp:
        folder = Path(tmp)
        scenario = folder / "scenario.toml"
        scenario.write_text(task.scenario_toml, encoding="utf-8")
        try:
            record = fly_mode(scenario, folder, task.mode, cpus=cpus)
        except ConfigError as exc:  # the plant refused the scenario or did not start
            record = {"ok": False, "error": str(exc)}
        except Exception as exc:  # a run's bug is its own row, not the campaign's end
            record = {"ok": False, "error": traceback.format_exception_only(exc)[-1].strip()}
        if record.get("interrupted"):  # stopped by a signal: a partial flight is no result
            record = {"ok": False, "error": "interrupted"}
        ok = bool(record.pop("ok"))
        error = str(record.get("error", "")).replace(str(scenario), f"run {task.run_id}")
        log = folder / f"{task.mode}.mcap"
        mcap = log.read_bytes() if ok and task.keep_log and log.exists() else None
    return Outcome(
        task.run_id,
        ok,
        None if ok else error,
        time.monotonic() - t0,
        record if ok else None,
        mcap,
    )


def run_local(tasks: Iterable[Task], workers: int, on_done: Callable[[Outcome], None]) -> None:
    """``workers`` flights at a time on this machine: one worker's plant and companion on
    two CPUs (``lone_cpus``, as ``qball-ftc run`` flies each mode); with more, but no
    more than CPUs, each worker holds one CPU, its plant and companion pinned to it; with
    more workers than CPUs unpinned.

    On Ctrl-C the runs not started are dropped, the ones in the air end (they got the
    signal too, from a terminal) and are reported, then the interrupt goes on."""
    cpus = loop_cpus()
    slots: queue.Queue[tuple[int, int] | None] = queue.Queue()
    for k in range(workers):
        if workers == 1:
            slots.put(lone_cpus(cpus))
        else:
            slots.put((cpus[k], cpus[k]) if workers <= len(cpus) else None)

    def one(task: Task) -> Outcome:
        placement = slots.get()
        try:
            return fly_task(task, placement)
        finally:
            slots.put(placement)

    pool = ThreadPoolExecutor(workers)
    futures = [pool.submit(one, t) for t in tasks]
    try:
        for future in as_completed(futures):
            on_done(future.result())
    except KeyboardInterrupt:
        pool.shutdown(wait=True, cancel_futures=True)
        for future in futures:
            if future.done() and not future.cancelled():
                on_done(future.result())  # a second report of one done: the row is the same
        raise
    finally:
        pool.shutdown(wait=True)


def connect(address: str) -> Any:
    """A Dask distributed client of the scheduler at ``address`` (``tcp://host:8786``)."""
    try:
        from distributed import Client
    except ImportError:
        raise ConfigError(
            "--scheduler needs Dask distributed: pip install 'qball-ftc[cluster]'"
        ) from None
    try:
        return Client(address, timeout="20s")
    except (OSError, TimeoutError, ValueError) as exc:
        raise ConfigError(f"--scheduler {address}: cannot connect ({exc})") from None


def run_dask(client: Any, tasks: Iterable[Task], on_done: Callable[[Outcome], None]) -> None:
    """Every run as a task on the cluster; each worker thread flies one run at a time.
    On Ctrl-C the runs not finished are cancelled on the cluster."""
    from distributed import as_completed as dask_completed

    futures = {client.submit(fly_task, t, key=f"qball-run-{t.run_id}"): t for t in tasks}
    try:
        for future in dask_completed(futures):
            task = futures[future]
            try:
                outcome = future.result()
            except Exception as exc:  # the worker died or could not run it
                why = f"dask: {traceback.format_exception_only(exc)[-1].strip()}"
                outcome = Outcome(task.run_id, False, why, 0.0, None)
            on_done(outcome)
    except KeyboardInterrupt:
        client.cancel(list(futures))
        raise
