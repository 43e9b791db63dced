"""The benchmark suite (issue 13): the project against the wire limit and a peer, side by
side, in one run; ``qball-ftc bench`` or ``python -m bench`` from a checkout.

Flights and whole commands are repeated (3 times, 1 with ``--quick``) and reported as
the median with [min, max]; per-call figures (the core step, the estimator, the planner)
are the median of thousands of calls with their p99. Each comparison is a ratio of two
things measured in the same run. Writes ``DIR/BENCHMARKS-SUITE.md`` (the table and the
machine, and the machine's pace before and after each section: ``bench/_pace.py``) and
``DIR/benchmarks.json`` (the figures), after every section.

    OPENBLAS_NUM_THREADS=1 python -m bench [--out out/bench] [--quick] [--only NAME,...]
        [--realtime-s 600]

``--out docs`` refreshes the committed table (docs/BENCHMARKS-SUITE.md).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from importlib import metadata
from pathlib import Path
from typing import Any

import _pace
import campaign_throughput
import companion_bench
import demo_time
import fdd_bench
import peer_rotorpy
import planning_bench
import realtime_jitter
import recording_bench
import scaling
import wire_limit

Figure = dict[str, Any]  # name, value, unit, aim, spread, what


def _p99(xs: list[float]) -> float:
    s = sorted(xs)
    return s[min(len(s) - 1, int(0.99 * len(s)))]


def _fig(name: str, value: float | None, unit: str, aim: str, spread: str, what: str) -> Figure:
    return {"name": name, "value": value, "unit": unit, "aim": aim, "spread": spread, "what": what}


def wire(reps: int) -> list[Figure]:
    """The bare pymavlink ping-pong and qball-ftc run, alternating."""
    m = wire_limit.measure(reps)
    bare, speed, fixed = m["bare_one_cpu"], m["speed"], m["fixed_s"]
    free = m["bare_free"]
    limit = max(statistics.median(bare), statistics.median(free))
    periods = statistics.median(speed) / wire_limit.PERIOD_S
    return [
        _fig("bare pymavlink ping-pong, one CPU", statistics.median(bare), "exchanges/s", "",
             f"[{min(bare):.0f}, {max(bare):.0f}]", "the wire limit, pinned"),
        _fig("bare pymavlink ping-pong, free", statistics.median(free), "exchanges/s", "",
             f"[{min(free):.0f}, {max(free):.0f}]", "the wire limit, unpinned"),
        _fig("end to end, qball-ftc run, ftc+replan, recording", statistics.median(speed),
             "x real time", ">= 20", f"[{min(speed):.1f}, {max(speed):.1f}]",
             "paper-lab, 40 s against 2 s timed from outside"),
        _fig("project exchange rate / wire limit", periods / limit, "", ">= 0.5", "",
             f"{periods:.0f} periods/s against {limit:.0f} exchanges/s"),
        _fig("fixed cost per mode (start-up + PNG)", statistics.median(fixed), "s", "<= 1",
             f"[{min(fixed):.2f}, {max(fixed):.2f}]", "the 2 s flight beyond its flying"),
    ]  # fmt: skip


def peer(reps: int) -> list[Figure]:
    m = peer_rotorpy.measure(reps)
    what = f"{peer_rotorpy.DURATION_S:g} s of hover at 5 ms, in-process"
    lo, hi = m["plant_range"]
    out = [_fig("plant physics + sensors", m["plant_x"], "simulated s/s", "",
                f"[{_number(lo)}, {_number(hi)}]", what)]  # fmt: skip
    if m["rotorpy_x"] is None:
        return [*out, _fig("RotorPy Multirotor", None, "simulated s/s", "", "", "not installed")]
    lo, hi = m["rotorpy_range"]
    return [
        *out,
        _fig("RotorPy Multirotor (solve_ivp)", m["rotorpy_x"], "simulated s/s", "",
             f"[{_number(lo)}, {_number(hi)}]", what),
        _fig("plant / RotorPy", m["ratio"], "x", "", "", "same duration and step"),
    ]  # fmt: skip


def companion_step(reps: int) -> list[Figure]:
    rows = recording_bench.flights(reps)
    figs = []
    for record in (True, False):
        med = [r["step_latency_median_us"] for r in rows[record]]
        p99 = [r["step_latency_p99_us"] for r in rows[record]]
        label = "with recording" if record else "without recording"
        figs.append(_fig(f"companion step latency median, {label}", statistics.median(med), "us",
                         "<= 150" if record else "", f"[{min(med):.0f}, {max(med):.0f}]",
                         "state in hand -> command sent, saturating, ftc+replan"))  # fmt: skip
        figs.append(_fig(f"companion step latency p99, {label}", statistics.median(p99), "us",
                         "<= 500" if record else "", f"[{min(p99):.0f}, {max(p99):.0f}]",
                         "of the 5 ms period"))  # fmt: skip
    step, ahead = companion_bench.core_step("ftc+replan")
    both = [a + b for a, b in zip(step, ahead, strict=True)]
    figs += [
        _fig("core step (FDD + decision + control + FTC) median", statistics.median(both), "us",
             "<= 80", f"p99 {_p99(both):.0f}", "paper flight, all of a period's"),
        _fig("core step, state -> command", statistics.median(step), "us", "",
             f"p99 {_p99(step):.0f}", "the FDD's gain prepared the period before"),
        _fig("core step, prepared after the command", statistics.median(ahead), "us", "",
             f"p99 {_p99(ahead):.0f}", "while the plant steps"),
    ]  # fmt: skip
    return figs


def estimator(reps: int) -> list[Figure]:
    times, diff = fdd_bench.cost_samples()
    ratio = statistics.median(times[False]) / statistics.median(times[True])
    return [
        _fig("FDD step, vectorised", statistics.median(times[True]), "us", "",
             f"p99 {_p99(times[True]):.0f}", "12 s flight, motor 2 at 30 %"),
        _fig("FDD step vs plain filterpy (one call per sigma point)", ratio, "x", ">= 3", "",
             f"the estimates agree to {diff:.1e}"),
    ]  # fmt: skip


def planner(reps: int) -> list[Figure]:
    s = planning_bench.samples()
    ratio = statistics.median(s["numeric"]) / statistics.median(s["closed"])
    return [
        _fig("t_f, closed form vs numeric", ratio, "x", "", "",
             f"closed {statistics.median(s['closed']):.1f} us, numeric "
             f"{statistics.median(s['numeric']) / 1000:.1f} ms"),
        _fig("moving-state re-plan incl. certificate", statistics.median(s["from_state"]) / 1000,
             "ms", "<= 0.2", f"p99 {_p99(s['from_state']) / 1000:.2f}", "4100 moving starts"),
    ]  # fmt: skip


def scale(reps: int, long: bool) -> list[Figure]:
    rows = scaling.measure((10.0, 100.0, 1000.0) if long else (10.0, 100.0))
    return [
        _fig(f"{r['duration_s']:g} s flight", r["wall_s"], "s wall", "linear",
             f"max RSS {r['max_rss_mb']:.0f} MB, log {r['mcap_mb']:.1f} MB",
             "qball-ftc run, ftc+replan, recording")
        for r in rows
    ]  # fmt: skip


def campaigns(reps: int) -> list[Figure]:
    times: dict[int, list[float]] = {1: [], 2: []}
    with tempfile.TemporaryDirectory() as tmp:
        path = campaign_throughput.write_campaign(Path(tmp))
        for rep in range(reps):
            for w in times:
                times[w].append(campaign_throughput.timed(path, Path(tmp) / f"o{rep}-{w}", w))
    per_min = {w: campaign_throughput.RUNS / statistics.median(t) * 60 for w, t in times.items()}
    return [
        _fig(f"campaign throughput, {w} worker{'s' * (w > 1)}", per_min[w], "runs/min", "",
             f"[{min(times[w]):.1f}, {max(times[w]):.1f}] s", "8 flights of 10 s")
        for w in times
    ]  # fmt: skip


def demo(reps: int) -> list[Figure]:
    times = demo_time.measure(reps)["qball-ftc demo"]
    return [
        _fig("qball-ftc demo wall time", statistics.median(times), "s", "<= 20",
             f"[{min(times):.1f}, {max(times):.1f}]",
             "3 scenarios x 4 modes, then the 12 figures, timed from outside")
    ]  # fmt: skip


def realtime(seconds: float) -> list[Figure]:
    """``qball-ftc run --realtime`` with the machine's stall probe on each CPU beside it."""
    with tempfile.TemporaryDirectory() as tmp:
        dt, _, found = realtime_jitter.fly(seconds, Path(tmp), None, probe=True)
    s = realtime_jitter.stats(dt)
    what = f"run --realtime, paper-lab, ftc+replan, {seconds:g} s"
    return [
        _fig("interval between commands sent, median", s["p50_ms"], "ms", "", "", what),
        _fig("interval between commands sent, p99", s["p99_ms"], "ms", "", "", what),
        _fig("interval between commands sent, p99.9", s["p999_ms"], "ms", "<= 7.5",
             f"max {s['max_ms']:.2f} ms", what),
        _fig("gaps over 10 ms", s["gaps_over_10ms"], "", "0 in 600 s",
             f"{found['machine_gaps']} under a stall of the machine",
             "a real-time-priority probe per CPU beside the flight (bench/_stall_probe.py)"),
    ]  # fmt: skip


SECTIONS: dict[str, Callable[[argparse.Namespace], list[Figure]]] = {
    "wire": lambda a: wire(a.reps),
    "peer": lambda a: peer(a.reps),
    "companion": lambda a: companion_step(a.reps),
    "estimator": lambda a: estimator(a.reps),
    "planner": lambda a: planner(a.reps),
    "scaling": lambda a: scale(a.reps, a.long),
    "campaign": lambda a: campaigns(a.reps),
    "demo": lambda a: demo(a.reps),
    "realtime": lambda a: realtime(a.realtime_s or (20.0 if a.quick else 60.0)),
}


def machine() -> dict[str, Any]:
    cpu = "?"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    versions = {}
    names = ("qball-ftc", "numpy", "scipy", "pymavlink", "filterpy", "control", "slycot", "mcap")
    for name in (*names, "rotorpy"):
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return {
        "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
        "cpu": cpu,
        "cpus": len(os.sched_getaffinity(0))
        if hasattr(os, "sched_getaffinity")
        else os.cpu_count(),
        "python": platform.python_version(),
        "platform": platform.platform(),
        "OPENBLAS_NUM_THREADS": os.environ.get("OPENBLAS_NUM_THREADS"),
        "versions": versions,
    }


def _number(v: float) -> str:
    """Three significant digits, without exponents: 9,790 / 266 / 6.25 / 0.105."""
    if abs(v) >= 100:
        return f"{v:,.0f}"
    return f"{v:.3g}"


def markdown(
    results: dict[str, list[Figure]],
    info: dict[str, Any],
    argv: list[str],
    pace: dict[str, list[float]],
) -> str:
    lines = [
        "# Benchmark suite",
        "",
        f"`OPENBLAS_NUM_THREADS={info['OPENBLAS_NUM_THREADS'] or '(unset)'} python -m bench "
        f"{' '.join(argv)}` on {info['date']}: "
        f"{info['cpu']}, {info['cpus']} CPUs, Python {info['python']}, "
        + ", ".join(f"{k} {v}" for k, v in info["versions"].items() if v),
        "",
        "| section | figure | value | aim | spread | what |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for section, figs in results.items():
        for f in figs:
            value = "-" if f["value"] is None else f"{_number(f['value'])} {f['unit']}".strip()
            lines.append(
                f"| {section} | {f['name']} | {value} | {f['aim']} | {f['spread']} | {f['what']} |"
            )
    if pace:  # the sections done so far
        lines += [
            "",
            f"The machine's pace: `bench/_pace.py` ({_pace.CALLS:,} small numpy calls and plain "
            "arithmetic, median of 5) timed before and after each section. A section whose two "
            "differ, or that differs from the others, ran while the machine changed speed: its "
            "figures do not compare with the others' (its ratios, measured inside it, still do).",
            "",
            "| section | pace before | pace after |",
            "| --- | --- | --- |",
            *(f"| {name} | {b:.1f} ms | {a:.1f} ms |" for name, (b, a) in pace.items()),
        ]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    p = argparse.ArgumentParser(prog="python -m bench", description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, default=Path("out/bench"), metavar="DIR")
    p.add_argument("--quick", action="store_true", help="one repetition each (a smoke run)")
    p.add_argument("--long", action="store_true", help="scaling up to 1000 s of flight")
    p.add_argument("--realtime-s", type=float, default=None, metavar="S",
                   help="the real-time flight's length (default 60, --quick 20; the aim is "
                   "over 600)")  # fmt: skip
    p.add_argument("--only", default=",".join(SECTIONS), help="sections, comma-separated")
    args = p.parse_args(argv)
    args.reps = 1 if args.quick else 3
    chosen = [s.strip() for s in args.only.split(",") if s.strip()]
    unknown = [s for s in chosen if s not in SECTIONS]
    if unknown or not chosen:
        which = f"no section {unknown[0]!r}" if unknown else "no section named"
        print(f"python -m bench: error: --only: {which} (sections: {', '.join(SECTIONS)})",
              file=sys.stderr)  # fmt: skip
        return 2
    try:  # a folder that cannot take the results says so now, not after the measuring
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "benchmarks.json").touch()
    except OSError as exc:
        print(f"python -m bench: error: --out {args.out}: {exc.strerror}", file=sys.stderr)
        return 2
    info = machine()
    results: dict[str, list[Figure]] = {}
    pace: dict[str, list[float]] = {}
    for name in chosen:
        before = _pace.pace_ms()
        t0 = time.perf_counter()
        results[name] = SECTIONS[name](args)
        print(f"{name}: {time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)
        pace[name] = [before, _pace.pace_ms()]
        _write(args.out, results, info, argv, pace)  # a later section's crash loses no figure
    print(markdown(results, info, argv, pace))
    return 0


def _write(
    out: Path,
    results: dict[str, list[Figure]],
    info: dict[str, Any],
    argv: list[str],
    pace: dict[str, list[float]],
) -> None:
    data = {"machine": info, "argv": argv, "results": results, "pace_ms": pace}
    (out / "benchmarks.json").write_text(json.dumps(data, indent=1) + "\n")
    (out / "BENCHMARKS-SUITE.md").write_text(markdown(results, info, argv, pace))
