"""``qball-ftc run`` and ``qball-ftc demo``: plant and companion as two processes over UDP.

For each mode it starts ``qball-sitl`` on a free loopback port and ``qball-companion``
against it, relays the companion's progress, and on Ctrl-C stops both. Then it writes
``DIR/summary.json`` (one record per mode, SPEC 7.3) and prints a comparison table.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import multiprocessing
import os
import re
import sys
import tempfile
import threading
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

from companion import scenario as scenario_mod
from companion.cli.progress import FlightBars
from companion.errors import ConfigError
from companion.flights.process import fly_mode, lone_cpus, loop_cpus

DEMO_SCENARIOS = ("paper-fig8", "saturating", "paper-lab")


def add_parsers(sub: Any) -> None:
    run = sub.add_parser(
        "run",
        help="fly a scenario: plant + companion over loopback UDP",
        description="Start qball-sitl and qball-companion over loopback UDP, fly "
        "the scenario in each mode, write DIR/summary.json and print a table.",
    )
    run.add_argument(
        "--scenario",
        required=True,
        metavar="FILE|NAME",
        help="a scenario file, or a shipped one by name: "
        + ", ".join(scenario_mod.shipped_names()),
    )
    run.add_argument("--out", required=True, metavar="DIR")
    run.add_argument(
        "--mode",
        action="append",
        choices=[m.value for m in scenario_mod.Mode],
        help="mode to fly (repeatable; default: the scenario's)",
    )
    run.add_argument("--realtime", action="store_true", help="fly on the wall clock at 200 Hz")
    run.add_argument(
        "--signing-key", metavar="FILE", help="MAVLink 2 signing on both links (see qball-sitl)"
    )
    run.add_argument("--quiet", action="store_true", help="no progress lines")
    run.add_argument(
        "--no-pin",
        action="store_true",
        help="leave the processes to the scheduler (lockstep otherwise flies each mode "
        "with its plant and companion on two CPUs, each polling for the other's frames "
        "before it sleeps; the modes in turn either way)",
    )
    run.set_defaults(run=_run)
    demo = sub.add_parser(
        "demo",
        help="the three shipped scenarios in all four modes",
        description="qball-ftc run in all four modes on scenarios/paper-fig8.toml (the paper's "
        "numbers), scenarios/saturating.toml (a faster move whose pre-fault reference would "
        "saturate the damaged motor) and scenarios/paper-lab.toml (the paper's mission on a "
        "vehicle with the paper's margin); logs, plots and summaries in DIR/<scenario>/.",
    )
    demo.add_argument("--out", default="out/demo", metavar="DIR", help="default %(default)s")
    demo.add_argument("--quiet", action="store_true", help="no progress lines")
    demo.set_defaults(run=_demo)


def _demo(args: argparse.Namespace) -> int:
    modes = [m.value for m in scenario_mod.Mode]
    jobs = [Job(scenario_mod.find(name), Path(args.out) / name, modes) for name in DEMO_SCENARIOS]
    return fly_all(jobs, False, args.quiet, None, loop_cpus(), titles=DEMO_SCENARIOS)


def _run(args: argparse.Namespace) -> int:
    scenario = scenario_mod.find(args.scenario)
    sc = scenario_mod.load(scenario)  # a bad file stops here with one line, before --out
    modes = args.mode or [sc.mode.value]
    twice = sorted({m for m in modes if modes.count(m) > 1})
    if twice:
        raise ConfigError(f"--mode {twice[0]} given twice (each mode writes its own files)")
    if args.signing_key and not Path(args.signing_key).is_file():
        raise ConfigError(f"--signing-key {args.signing_key}: no such file")
    cpus = () if args.realtime or args.no_pin else loop_cpus()
    job = Job(scenario, Path(args.out), modes)
    return fly_all([job], args.realtime, args.quiet, args.signing_key, cpus)


@dataclass(frozen=True)
class Job:
    """One scenario's modes, written to ``out`` (its logs, figures and ``summary.json``)."""

    scenario: Path
    out: Path
    modes: list[str]


def fly_all(
    jobs: list[Job],
    realtime: bool,
    quiet: bool,
    signing_key: str | None = None,
    cpus: tuple[int, ...] = (),
    titles: tuple[str, ...] | None = None,
) -> int:
    """Fly every job's modes, one after the other, and print each job's table (under its
    title, if given) once its modes are down, in the jobs' order, and then the flights'
    figures (:func:`draw`). In lockstep with ``cpus`` each flight's plant and
    companion are on two CPUs (``lone_cpus``, each polling for the other's frames): the
    demo in 23.4-26.2 s against 26.2-28.1 s with one flight per CPU side by side, each
    pinned to its own (docs/BENCHMARKS.md, issue 13's seventeenth session; a lockstep
    flight's frames do not depend on where it flies). Without ``cpus`` (real time,
    ``--no-pin``) unpinned."""
    durations = {job.scenario: scenario_mod.load(job.scenario).duration_s for job in jobs}
    # Each flight's writer saves the figure's series here: drawn without reading back the
    # log (companion/log/series.py, FigureTap). Removed at the end, or at exit.
    series_dir = tempfile.TemporaryDirectory(prefix="qball-ftc-")
    created = {job.out: not job.out.exists() for job in jobs}
    for job in jobs:
        try:
            job.out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ConfigError(f"--out {job.out}: cannot create ({exc.strerror})") from None
    flights = [(job, mode) for job in jobs for mode in job.modes]
    # Where each flight's plant and companion go (None: unpinned): in lockstep on two
    # CPUs, as the companion does half its period's work while the plant steps
    # (flights/process.py, lone_cpus).
    placement = None if realtime else lone_cpus(cpus)
    # The figures need pyplot once a flight is down: import it while the first one flies.
    unpinned_alone = len(flights) == 1 and placement is None and bool(loop_cpus())
    importing = threading.Thread(
        target=_import_pyplot_meanwhile,
        args=(unpinned_alone,),
        name="import-pyplot",
        daemon=True,
    )
    importing.start()
    bars = FlightBars()

    def series_file(job: Job, mode: str) -> Path:
        return Path(series_dir.name) / f"{jobs.index(job)}-{mode}.pickle"

    def one(job: Job, mode: str) -> dict[str, Any]:
        with contextlib.ExitStack() as stack:
            on_line = None
            if not quiet:
                label = mode if len(jobs) == 1 else f"{job.out.name}/{mode}"
                on_line = stack.enter_context(bars.bar(label, durations[job.scenario]))
            return fly_mode(
                job.scenario, job.out, mode, realtime=realtime, signing_key=signing_key,
                cpus=placement, on_line=on_line, figure_series=series_file(job, mode),
            )  # fmt: skip

    pool = ThreadPoolExecutor(1)
    ok = True
    figures: list[Figure] = []
    try:
        futures = iter([pool.submit(one, job, mode) for job, mode in flights])
        for k, job in enumerate(jobs):
            results: dict[str, Any] = {}
            for mode in job.modes:
                results[mode] = next(futures).result()
                if results[mode].get("ok"):
                    log = job.out / f"{mode}.mcap"
                    figures.append(Figure(log, job.out, series_file(job, mode)))
                (job.out / "summary.json").write_text(json.dumps(results, indent=2) + "\n")
            title = f"### {titles[k]}\n" if titles is not None else ""
            # Above the bars of the flights still flying (the next scenario's).
            bars.write(f"{title}{table(results)}\nsummary: {job.out / 'summary.json'}")
            ok = ok and all(r.get("ok") for r in results.values())
        pool.shutdown(wait=True)
        importing.join()
        draw(figures, max(len(loop_cpus()), 1))
    finally:
        pool.shutdown(wait=True, cancel_futures=True)  # Ctrl-C: flights not started never fly
        series_dir.cleanup()
        for job in jobs:  # nothing flew: leave nothing behind
            if created[job.out] and job.out.exists() and not any(job.out.iterdir()):
                job.out.rmdir()
    return 0 if ok else 1


def _import_pyplot_meanwhile(low_priority: bool) -> None:
    """Import the report and pyplot (0.33 s of CPU) on this thread, at the lowest priority
    if ``low_priority`` (one flight, unpinned, several CPUs): on Linux a thread has its
    own nice value, so the children's start-up (the companion's imports and design, the
    critical path of a flight) gets the CPUs first and the import fills the gaps of the
    other CPU. Not with several flights: the next flight's children would take the CPU
    while the first figure waits for the starved import (the demo took 1.5 s longer when
    its flights flew side by side); nor on one CPU; nor for a flight pinned to two CPUs,
    whose children have their CPUs anyway (a 2 s flight of ``run`` 1.139 s at
    nice 19, 1.113 s without, medians of 8, alternating). The report is imported here,
    not with this module, for the same reason (its mcap reader, and tqdm, before the
    first flight starts)."""
    if low_priority and sys.platform.startswith("linux"):  # a thread's own nice value
        with contextlib.suppress(OSError):
            os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), 19)
    from companion.log.report import import_pyplot

    import_pyplot()


class Figure(NamedTuple):
    """A flight's figure and summary to draw: its log, the folder, its saved series."""

    log: Path
    out: Path
    series: Path


def draw(figures: list[Figure], cpus: int) -> None:
    """Draw the flights' figures once they are all down, on up to ``cpus`` processes.

    Each is 0.33 s of CPU: drawn while the next flight flies, it took as much from that
    flight (whose plant and companion poll on both CPUs), and the demo's twelve cost it
    4.8 s (docs/BENCHMARKS.md, issue 13's eighteenth session). The drawing processes are
    forked from this one, with pyplot imported and no other thread left (the flights'
    thread and pyplot's import joined, tqdm without its monitor, one BLAS thread)."""
    if len(figures) < 2 or cpus < 2:
        for f in figures:
            report(*f)
        return
    ctx = multiprocessing.get_context("fork")
    with ProcessPoolExecutor(min(cpus, len(figures)), mp_context=ctx) as pool:
        for done in [pool.submit(report, *f) for f in figures]:
            done.result()


def report(log: Path, out: Path, series: Path) -> None:
    """The flight's figure and summary (:func:`companion.log.report.report`), from the
    series its writer saved (if it did)."""
    from companion.log.report import report as draw_report

    draw_report(log, out, series)


def _fmt(v: Any, spec: str) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return format("-", ">" + re.sub(r"\D.*", "", spec))
    return format(v, spec)


def _cm(v_m: float | None) -> float | None:
    """Metres to centimetres; None (a flight too short to be scored) stays None."""
    return None if v_m is None else v_m * 100


def _sat_after(values: list[float] | None) -> str:
    return "-" if values is None else " ".join(f"{v:.2f}" for v in values)


def _goal(r: dict[str, Any]) -> str:
    """``yes``, ``no``, or ``crash`` when the crash rule cut the motors (SPEC 4)."""
    if r.get("crashed"):
        return "crash"
    return "yes" if r["goal_reached"] else "no"


def table(results: dict[str, Any]) -> str:
    """The comparison table of SPEC 3.6."""
    head = (
        f"{'mode':<11} {'goal':<5} {'mission s':>9} {'final cm':>8} {'rmse cm':>7} "
        f"{'peak PWM (1..4)':<31} {'sat s (1..4)':<23} {'sat after t_r s':<23} "
        f"{'detect s':>8} {'motor':>5} "
        f"{'w est':>6} {'replan':>6} {'yaw given up s':>14} {'peak yaw deg':>12}"
    )
    lines = [head, "-" * len(head)]
    for mode, r in results.items():
        if not r.get("ok"):
            lines.append(f"{mode:<11} failed: {r.get('error')}")
            continue
        lines.append(
            f"{mode:<11} {_goal(r):<5} "
            f"{_fmt(r['mission_time_s'], '9.2f')} {_fmt(_cm(r['final_error_m']), '8.2f')} "
            f"{_fmt(_cm(r['rmse_m']), '7.2f')} "
            f"{' '.join(f'{v:.4f}' for v in r['peak_pwm']):<31} "
            f"{' '.join(f'{v:.2f}' for v in r['saturated_time_s']):<23} "
            f"{_sat_after(r.get('saturated_after_tr_s')):<23} "
            f"{_fmt(r['detected_at_s'], '8.3f')} {_fmt(r['diagnosed_motor'], '5d')} "
            f"{_fmt(r['loss_estimate'], '6.3f')} {'yes' if r['replanned'] else 'no':>6} "
            f"{_fmt(r.get('yaw_given_up_s'), '14.2f')} {_fmt(r.get('peak_yaw_deg'), '12.1f')}"
        )
    return "\n".join(lines)
