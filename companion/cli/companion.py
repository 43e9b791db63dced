"""``qball-companion``: the companion process against a plant, serving a ground station."""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import signal
import sys
from collections.abc import Callable
from pathlib import Path
from types import FrameType
from typing import Any

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # 2 BLAS threads on 2 cores: 4-5x worse p99

import numpy as np

from companion import __version__
from companion import scenario as scenario_mod
from companion.cli.args import Parser, join_negative_values
from companion.cli.design_cache import cached_design
from companion.cli.leave import run_and_leave
from companion.core import CompanionCore, StepOutput
from companion.errors import ConfigError
from companion.link.codec import load_signing_key
from companion.link.ground_station import GroundStation
from companion.link.udp import UdpServerLink, is_loopback, open_link, parse_url
from companion.log.record import RecordingLink
from companion.log.writer import Recorder
from companion.searches import SearchesAfterSend
from companion.session import LinkError, Session
from companion.state import ITH, IX, IY, IZ

PROGRESS_PERIOD_S = 1.0
MAX_POLL_US = 50_000  # a poll longer than the plant's housekeeping period buys nothing
WALL_CLOCK_FIELDS = ("wall_time_s", "resends", "step_latency_median_us", "step_latency_p99_us")


def build_parser() -> Parser:
    p = Parser(
        prog="qball-companion",
        description="The fault-tolerant flight companion: flies "
        "a qball-sitl plant over MAVLink and serves a ground-station port.",
    )
    p.add_argument(
        "--plant",
        default="udpout:127.0.0.1:14560",
        metavar="URL",
        help="the plant, udpout:HOST:PORT (default %(default)s)",
    )
    p.add_argument(
        "--gcs",
        metavar="URL",
        help="ground-station port: udpout:HOST:PORT to send to a listening GCS "
        "(MAVProxy --master=udpin:..., QGroundControl), or udpin:HOST:PORT to bind",
    )
    p.add_argument("--scenario", metavar="FILE", help="scenario TOML (default: the paper's move)")
    p.add_argument(
        "--mode",
        choices=[m.value for m in scenario_mod.Mode],
        help="overrides the scenario's [companion] mode",
    )
    p.add_argument(
        "--realtime",
        action="store_true",
        help="the plant runs on the wall clock (qball-sitl --realtime)",
    )
    p.add_argument("--duration-s", type=float, metavar="S", help="overrides duration_s")
    p.add_argument("--result", metavar="FILE", help="write this flight's summary record (JSON)")
    p.add_argument("--record", metavar="FILE.mcap", help="record every frame and decision to MCAP")
    p.add_argument(
        "--figure-series",
        metavar="FILE",
        help="with --record, also save the report's series to FILE once the log is complete "
        "(qball-ftc run draws its figure from them instead of reading the log back)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.add_argument(
        "--wait-for-plant",
        action="store_true",
        help="get ready, then wait for a line on stdin before opening the links and the log "
        "(qball-ftc run starts the companion beside the plant and writes it once the plant "
        "listens; end of input first: exit)",
    )
    p.add_argument(
        "--signing-key",
        metavar="FILE",
        help="MAVLink 2 signing on the plant link and the ground-station port: a 32-byte key "
        "file, or a passphrase file (SHA-256, as MAVProxy's 'signing setup')",
    )
    p.add_argument(
        "--poll-us",
        type=int,
        default=0,
        metavar="US",
        help="lockstep: poll for the plant's state up to US microseconds before sleeping, "
        "for a companion with a CPU of its own (qball-ftc run: a flight alone; default 0)",
    )
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(join_negative_values(sys.argv[1:] if argv is None else argv))
    opened: list[Any] = []  # links to close if a later argument is refused
    try:
        sc = _scenario(args)
        if not 0 <= args.poll_us <= MAX_POLL_US:
            raise ConfigError(f"--poll-us {args.poll_us}: expected 0..{MAX_POLL_US}")
        if args.poll_us and args.realtime:
            raise ConfigError("--poll-us is for lockstep (real time keeps the wall clock)")
        if args.figure_series and not args.record:
            raise ConfigError("--figure-series comes with --record (the series of its log)")
        if parse_url(args.plant)[0] != "udpout":
            raise ConfigError(
                f"--plant {args.plant!r}: the companion connects: use udpout:HOST:PORT"
            )
        key = load_signing_key(args.signing_key) if args.signing_key else None
        searches = SearchesAfterSend() if args.realtime else None
        core = CompanionCore(sc, cached_design(sc.model, sc.lqr), searches)
        if args.wait_for_plant and not sys.stdin.readline():
            raise ConfigError("--wait-for-plant: stdin closed before the plant was ready")
        plant = open_link(args.plant, args.poll_us / 1e6)
        opened.append(plant)
        gcs_link = open_link(args.gcs) if args.gcs else None
        opened.append(gcs_link)
        recorder = _recorder(args, sc) if args.record else None
    except ConfigError as exc:
        for link in opened:
            if link is not None:
                link.close()
        print(f"qball-companion: error: {exc}", file=sys.stderr)
        return 2
    if isinstance(gcs_link, UdpServerLink):
        host, port = gcs_link.address
        print(f"qball-companion: ground station on udpin:{host}:{port}", flush=True)
        if key is None and not is_loopback(host):
            print(
                f"qball-companion: warning: ground-station port on {host} without "
                "--signing-key: anyone who can reach it can send goals",
                file=sys.stderr,
                flush=True,
            )
    session = Session(
        core, plant, None, lockstep=not args.realtime, recorder=recorder, signing_key=key
    )
    if gcs_link is not None:
        link = gcs_link if recorder is None else RecordingLink(gcs_link, recorder, session.log_ns)
        session.gcs = GroundStation(link, key)
    _install_stop(session)
    if not args.quiet:
        session.on_step = _progress(sc.duration_s)
        session.on_event_text = lambda text: print(f"qball-companion: {text}", flush=True)
    try:
        summary = session.run(sc.duration_s)
    except LinkError as exc:
        print(f"qball-companion: error: {exc} (plant {args.plant})", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("qball-companion: interrupted", file=sys.stderr)
        return 130
    finally:
        plant.close()
        if gcs_link is not None:
            gcs_link.close()
        if recorder is not None:
            recorder.close(_loggable(session.last_summary) if session.last_summary else None)
        if searches is not None:
            searches.shutdown(wait=False, cancel_futures=True)
    _write_result(args, summary)
    return 130 if summary["interrupted"] else 0


def _scenario(args: argparse.Namespace) -> scenario_mod.CompanionScenario:
    """The scenario file (or the defaults) with the command line's overrides."""
    sc = scenario_mod.load(args.scenario) if args.scenario else scenario_mod.CompanionScenario()
    if args.mode:
        sc = dataclasses.replace(sc, mode=scenario_mod.Mode(args.mode))
    if args.duration_s is not None:
        if not (math.isfinite(args.duration_s) and args.duration_s > 0):
            raise ConfigError(f"--duration-s must be > 0, got {args.duration_s}")
        sc = dataclasses.replace(sc, duration_s=args.duration_s)
    return sc


def _recorder(args: argparse.Namespace, sc: scenario_mod.CompanionScenario) -> Recorder:
    """The MCAP log of this run, with the scenario's text and what produced it."""
    text = Path(args.scenario).read_text() if args.scenario else ""
    versions = {
        "mode": sc.mode.value,
        "qball-ftc": __version__,
        "clock": "realtime" if args.realtime else "lockstep",
    }
    return Recorder(args.record, text, versions, args.figure_series)


def _write_result(args: argparse.Namespace, summary: dict[str, Any]) -> None:
    if args.result:
        Path(args.result).write_text(json.dumps(_json_safe(summary), indent=2) + "\n")
    if not args.quiet:
        print(
            f"qball-companion: done: {summary['steps']} steps, goal reached "
            f"{summary['goal_reached']}, final error {summary['final_error_m'] * 100:.2f} cm",
            flush=True,
        )


def _loggable(record: dict[str, Any]) -> dict[str, Any]:
    """The summary as the log keeps it: without what depends on the wall clock, so that two
    lockstep runs write identical files."""
    return {k: v for k, v in _json_safe(record).items() if k not in WALL_CLOCK_FIELDS}


def _json_safe(record: dict[str, Any]) -> dict[str, Any]:
    """Non-finite numbers become null: JSON has no NaN."""
    return {
        k: None if isinstance(v, float) and not math.isfinite(v) else v for k, v in record.items()
    }


def _progress(duration_s: float) -> Callable[[StepOutput, np.ndarray], None]:
    state = {"next": 0.0}

    def show(out: StepOutput, x: np.ndarray) -> None:
        if out.t_s >= state["next"]:
            state["next"] = out.t_s + PROGRESS_PERIOD_S
            print(
                f"qball-companion: t={out.t_s:6.2f}/{duration_s:.1f} s  x={x[IX]:+.3f} "
                f"y={x[IY]:+.3f} z={x[IZ]:+.3f} m  pitch={np.degrees(-x[ITH]):+5.1f} deg",
                flush=True,
            )

    return show


def _install_stop(session: Session) -> None:
    def handle(signum: int, frame: FrameType | None) -> None:
        session.stop_requested = True

    signal.signal(signal.SIGINT, handle)
    signal.signal(signal.SIGTERM, handle)


def entry() -> None:
    """The console script: :func:`main`, then out without the teardown."""
    run_and_leave(main)


if __name__ == "__main__":
    entry()
