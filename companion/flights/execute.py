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
from companion.flights.process import fly_mode, loop_cpus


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


def fly_task(task: Task, cpu: int | None = None) -> Outcome:
    """Fly one run as two processes in a temporary folder (on whichever machine runs it)."""
    t0 = time.monotonic()
    with tempfile.TemporaryDirectory(prefix=f"qball-{task.run_id}-") as tmp:
        folder = Path(tmp)
        scenario = folder / "scenario.toml"
        scenario.write_text(task.scenario_toml, encoding="utf-8")
        try:
            record = fly_mode(scenario, folder, task.mode, cpu=cpu)
        except ConfigError as exc:  # the plant refused the scenario or did not start
            record = {"ok": False, "error": str(exc)}
        except Exception as exc:  # a run's bug is its own row, not the campaign's end
            last = traceback.format_exception_only(exc)[-1].strip()
            record = {"ok": False, "error": f"{type(exc).__name__}: {last}"}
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
    """``workers`` flights at a time on this machine. With no more workers than CPUs each
    holds one CPU, its plant and companion pinned to it (as ``qball-ftc run`` does)."""
    cpus = loop_cpus()
    slots: queue.Queue[int | None] = queue.Queue()
    for k in range(workers):
        slots.put(cpus[k] if workers <= len(cpus) else None)

    def one(task: Task) -> Outcome:
        cpu = slots.get()
        try:
            return fly_task(task, cpu)
        finally:
            slots.put(cpu)

    with ThreadPoolExecutor(workers) as pool:
        for future in as_completed([pool.submit(one, t) for t in tasks]):
            on_done(future.result())


def run_dask(tasks: Iterable[Task], address: str, on_done: Callable[[Outcome], None]) -> None:
    """Every run as a task on the Dask scheduler at ``address`` (``tcp://host:8786``); each
    worker thread flies one run at a time."""
    try:
        from distributed import Client
        from distributed import as_completed as dask_completed
    except ImportError:
        raise ConfigError(
            "--scheduler needs Dask distributed: pip install 'qball-ftc[cluster]'"
        ) from None
    try:
        client = Client(address, timeout="20s")
    except (OSError, TimeoutError) as exc:
        raise ConfigError(f"--scheduler {address}: cannot connect ({exc})") from None
    with client:
        futures = {client.submit(fly_task, t, key=f"qball-run-{t.run_id}"): t for t in tasks}
        for future in dask_completed(futures):
            task = futures[future]
            try:
                outcome = future.result()
            except Exception as exc:  # the worker died or could not run it
                outcome = Outcome(
                    task.run_id, False, f"dask: {type(exc).__name__}: {exc}", 0.0, None
                )
            on_done(outcome)
