"""One flight as two processes: ``qball-sitl`` on a free loopback port and
``qball-companion`` against it (what ``qball-ftc run`` and ``campaign`` fly).

A lockstep flight's plant and companion take turns: a flight alone (each of ``run``'s,
one after the other) puts them on two CPUs (:func:`lone_cpus`), campaign workers side by
side put both of a flight's processes on the worker's CPU (:func:`loop_cpus`); the
flight's outcome is the companion's result record.
"""

from __future__ import annotations

import collections
import contextlib
import json
import os
import re
import select
import signal
import socket
import subprocess
from collections.abc import Callable
from pathlib import Path
from typing import Any

from companion.errors import ConfigError
from companion.flights import launch

STARTUP_S = 30.0
ERROR_LINES = 3  # the companion's last lines that explain a failed flight
PROGRESS_PREFIX = "qball-companion: t="  # its progress lines explain nothing
INTERRUPTED = (130, -signal.SIGINT)  # the exit of a companion stopped by Ctrl-C
# A lockstep flight alone, its plant and companion on a CPU each, polls for the other's
# frame this long before sleeping (--poll-us): waking a process on the other vCPU of this
# kind of VM costs about as much as a step (docs/BENCHMARKS.md, thirteenth session).
LONE_POLL_US = 2000


def loop_cpus() -> tuple[int, ...]:
    """The CPUs lockstep flights run on (none: one CPU only): a flight alone on two of
    them, campaign workers side by side one CPU each.

    In lockstep a flight's plant and companion take turns; waking a process on the other
    vCPU of this kind of VM costs more than a step (2x end to end for a bare client,
    docs/BENCHMARKS.md), so campaign workers side by side put both on one CPU. The
    recorder, forked by the companion, moves itself to the other CPUs (log/writer.py).
    """
    if not hasattr(os, "sched_getaffinity"):
        return ()
    cpus = tuple(sorted(os.sched_getaffinity(0), reverse=True))
    return cpus if len(cpus) > 1 else ()


def lone_cpus(cpus: tuple[int, ...] | None = None) -> tuple[int, int] | None:
    """Where a lockstep flight alone puts its plant and its companion: two of ``cpus``
    (default :func:`loop_cpus`; None if there are not two). The companion does half its
    period's work once the command is sent (the record, the score, the estimator's next
    gain) while the plant steps, so each needs a CPU; pinned apart, the plant woken by the
    command cannot preempt the companion inside its ``sendto`` either, as it does a third
    of the time unpinned (docs/BENCHMARKS.md, issue 13's twelfth session). The recorder
    moves itself off the companion's CPU, to the plant's, which idles while the companion
    computes."""
    cpus = loop_cpus() if cpus is None else cpus
    return (cpus[1], cpus[0]) if len(cpus) > 1 else None


def loop_cpu() -> int | None:
    """The CPU one lockstep flight's plant and companion share (the benches use it)."""
    cpus = loop_cpus()
    return cpus[0] if cpus else None


def fly_mode(
    scenario: Path,
    out: Path,
    mode: str,
    *,
    realtime: bool = False,
    signing_key: str | None = None,
    cpus: tuple[int, int] | None = None,
    on_line: Callable[[str], None] | None = None,
    figure_series: Path | None = None,
) -> dict[str, Any]:
    """Fly ``mode``: the plant and the companion against it, recording ``out/<mode>.mcap``
    (and the report's series to ``figure_series``, if given).

    ``cpus`` pins the plant and the companion, in that order (the same CPU for both, or
    :func:`lone_cpus`: then both poll for the other's frames, :data:`LONE_POLL_US`); None
    leaves them free. Returns the companion's result record with
    ``ok`` true, or ``{"ok": False, "error": ...}`` naming why. Each line the companion
    prints goes to ``on_line``.
    """
    common = common_args(realtime, signing_key, cpus)
    result_file = out / f"{mode}.result.json"
    result_file.unlink(missing_ok=True)
    # The plant's socket is bound here and handed down, so its port is known at once and
    # both processes start side by side; the companion waits, ready, until the plant's
    # first line confirms it listens, and only then opens its links and its log: its first
    # heartbeat meets a plant in its loop, as when the companion started after the plant
    # (lockstep frames do not depend on which was up first).
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
        plant = launch.start(
            "sitl.cli", _plant_args(scenario, mode, common), pass_fd=(sock.fileno(), 1)
        )
    _pin(plant, None if cpus is None else cpus[0])
    companion: launch.Child | None = None
    last: collections.deque[str] = collections.deque(maxlen=ERROR_LINES)
    try:
        companion = launch.start(
            "companion.cli.companion",
            _companion_args(scenario, out, mode, port, common, figure_series),
            stdin=True,
            stderr_to_stdout=True,
        )
        _pin(companion, None if cpus is None else cpus[1])
        if plant_port(plant) != port:
            raise ConfigError(f"the plant did not listen on the port it was given ({port})")
        _go(companion)
        assert companion.stdout is not None
        for line in companion.stdout:
            if not line.startswith(PROGRESS_PREFIX):
                last.append(line.rstrip())
            if on_line is not None:
                on_line(line.rstrip())
        rc = companion.wait()
    except KeyboardInterrupt:
        for proc in (companion, plant):
            if proc is not None and proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        _reap(companion, plant)
        raise
    finally:
        for proc in (companion, plant):  # still running only if something went wrong
            if proc is not None and proc.poll() is None:
                proc.terminate()
        _reap(companion, plant)
    if rc in INTERRUPTED:
        return {"ok": False, "error": "interrupted"}
    if rc != 0 or not result_file.exists():
        why = " | ".join(line for line in last if line)
        return {"ok": False, "error": f"companion exited with {rc}" + (f": {why}" if why else "")}
    record: dict[str, Any] = json.loads(result_file.read_text())
    record["ok"] = True
    return record


def common_args(realtime: bool, signing_key: str | None, cpus: tuple[int, int] | None) -> list[str]:
    """The options both processes of a flight take: the clock, the signing key, and, for
    a lockstep flight with a CPU for each (``cpus`` apart), polling for the other's
    frames before sleeping."""
    common = ["--realtime"] if realtime else []
    if cpus is not None and cpus[0] != cpus[1] and not realtime:
        common += ["--poll-us", str(LONE_POLL_US)]
    if signing_key:
        common += ["--signing-key", signing_key]
    return common


def _go(companion: launch.Child) -> None:
    """Tell a companion started with ``--wait-for-plant`` that the plant listens."""
    assert companion.stdin is not None
    with contextlib.suppress(BrokenPipeError):  # it exited already: its output says why
        companion.stdin.write("go\n")
        companion.stdin.close()


def _pin(proc: launch.Child, cpu: int | None) -> None:
    """Pin a child to ``cpu`` (set from here: ``preexec_fn`` is unsafe with threads)."""
    if cpu is not None:
        with contextlib.suppress(OSError):  # it may have exited already
            os.sched_setaffinity(proc.pid, {cpu})


def _plant_args(scenario: Path, mode: str, common: list[str]) -> list[str]:
    """``qball-sitl``'s arguments, on the socket handed down (``--listen-fd``, its number
    in the plant set by :func:`launch.start`); ``nominal`` flies without the faults."""
    args = ["--listen-fd", "-1"]
    args += ["--scenario", str(scenario), *common]
    if mode == "nominal":
        args.append("--no-faults")
    return args


def _companion_args(
    scenario: Path,
    out: Path,
    mode: str,
    plant_port: int,
    common: list[str],
    figure_series: Path | None = None,
) -> list[str]:
    """``qball-companion``'s arguments against the plant, recording ``DIR/<mode>.mcap``."""
    series = [] if figure_series is None else ["--figure-series", str(figure_series)]
    return [
        *("--plant", f"udpout:127.0.0.1:{plant_port}", "--gcs", "udpin:127.0.0.1:0"),
        "--wait-for-plant",
        *("--scenario", str(scenario), "--mode", mode),
        *("--result", str(out / f"{mode}.result.json"), "--record", str(out / f"{mode}.mcap")),
        *series,
        *common,
    ]


def plant_port(plant: launch.Child, startup_s: float = STARTUP_S) -> int:
    """The port the plant bound, from the first line it prints, within ``startup_s``.

    The wait is on the pipe (``select``), so a plant that hangs before printing cannot
    hang the command; one that fails is stopped and its stderr becomes the error.
    """
    assert plant.stdout is not None
    ready, _, _ = select.select([plant.stdout], [], [], startup_s)
    line = plant.stdout.readline() if ready else ""
    match = re.search(r"udpin:127\.0\.0\.1:(\d+)", line)
    if match:
        return int(match.group(1))
    if plant.poll() is None:
        plant.kill()
    _, err = plant.communicate()
    why = (line + (err or "")).strip() or f"no port printed within {startup_s:.0f} s"
    raise ConfigError(f"the plant did not start: {why}")


def _reap(*procs: launch.Child | None) -> None:
    """Wait for each process (killing one that hangs) and close our ends of its pipes."""
    for proc in procs:
        if proc is None:
            continue
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        for stream in (proc.stdin, proc.stdout, proc.stderr):
            if stream is not None:
                with contextlib.suppress(OSError):  # stdin of a child gone: "go" unsent
                    stream.close()
