"""``qball-ftc replay``, ``report``, ``export-tlog`` and ``recover``: the log's commands."""

from __future__ import annotations

import argparse
import json
from typing import Any


def add_parsers(sub: Any) -> None:
    p = sub.add_parser(
        "replay",
        help="re-run the companion on a log, or re-stream it",
        description="--rerun: feed the recorded plant frames to the companion "
        "core offline and compare its commands and decisions with the recorded "
        "ones. --to URL: re-stream the telemetry to a ground station with the "
        "recorded timing.",
    )
    p.add_argument("log", metavar="LOG.mcap")
    p.add_argument("--rerun", action="store_true", help="re-run and compare (the default)")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="TABLE.KEY=VALUE",
        help="change the scenario for the re-run, e.g. companion.fdd.threshold=0.2",
    )
    p.add_argument(
        "--to", metavar="URL", help="re-stream to a ground station, e.g. udpout:127.0.0.1:14550"
    )
    p.add_argument("--speed", type=float, default=1.0, metavar="S", help="re-stream speed factor")
    p.set_defaults(run=_replay)
    r = sub.add_parser("report", help="plots (PNG) and the summary of one log")
    r.add_argument("log", metavar="LOG.mcap")
    r.add_argument("--out", required=True, metavar="DIR")
    r.set_defaults(run=_report)
    e = sub.add_parser("export-tlog", help="MAVLink telemetry log for pymavlink and MAVExplorer")
    e.add_argument("log", metavar="LOG.mcap")
    e.add_argument("out", metavar="OUT.tlog")
    e.set_defaults(run=_export)
    c = sub.add_parser("recover", help="rewrite a truncated log (after a crash) as a valid one")
    c.add_argument("broken", metavar="BROKEN.mcap")
    c.add_argument("fixed", metavar="FIXED.mcap")
    c.set_defaults(run=_recover)


def _replay(args: argparse.Namespace) -> int:
    from companion.log.replay import rerun, restream  # the whole companion: only to replay

    if args.to:
        n = restream(args.log, args.to, args.speed)
        print(f"re-streamed {n} frames to {args.to}")
        if not args.rerun:
            return 0
    c = rerun(args.log, args.set)
    if c.identical:
        print(f"identical: {c.steps} steps, {c.events} decisions reproduced")
        return 0
    print(f"DIFFERENT: {len(c.differences)} difference(s) in {c.steps} steps; first ones:")
    for d in c.differences:
        print(
            f"  step {d.step:6d}  t={d.t_s:8.3f} s  {d.field}: recorded {d.recorded} "
            f"replayed {d.replayed}"
        )
    return 1


def _report(args: argparse.Namespace) -> int:
    from companion.log.report import report  # matplotlib: only to draw

    info = report(args.log, args.out)
    print(json.dumps(info, indent=2))
    return 0


def _export(args: argparse.Namespace) -> int:
    from companion.log.reader import export_tlog

    print(f"{export_tlog(args.log, args.out)} frames written to {args.out}")
    return 0


def _recover(args: argparse.Namespace) -> int:
    from companion.log.reader import recover

    r = recover(args.broken, args.fixed)
    state = "complete" if r.complete else "truncated"
    print(
        f"{args.broken} was {state}: {r.messages} messages kept, up to log time "
        f"{r.last_log_ns / 1e9:.3f} s, in {args.fixed}"
    )
    return 0
