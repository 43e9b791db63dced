"""``qball-ftc bench``: the benchmark suite (SPEC 7.1), ``python -m bench`` of the checkout.

The suite's scripts live in ``bench/`` beside the package, not in the wheel: the command
runs them from the source checkout this package is installed from (``pip install -e``),
and says so when there is none.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import companion
from companion.errors import ConfigError

CHECKOUT = Path(companion.__file__).resolve().parents[1]


def add_parser(sub: Any) -> None:
    p = sub.add_parser(
        "bench",
        help="the benchmark suite: the project against the wire limit and a peer",
        description="Run bench/suite.py of the source checkout: flights repeated and given as "
        "medians, per-call figures as the median and p99 of many calls, every comparison "
        "measured side by side; writes DIR/BENCHMARKS-SUITE.md and DIR/benchmarks.json.",
    )
    p.add_argument(
        "--out", default="out/bench", metavar="DIR", help="default %(default)s (docs: the table)"
    )
    p.add_argument("--quick", action="store_true", help="one repetition each (a smoke run)")
    p.add_argument("--long", action="store_true", help="scaling up to 1000 s of flight")
    p.add_argument("--only", metavar="NAME,...", help="sections: wire, peer, companion, ...")
    p.add_argument(
        "--realtime-s",
        type=float,
        metavar="S",
        help="the real-time flight's length (default 60, --quick 20; the aim is over 600)",
    )
    p.set_defaults(run=_bench)


def _bench(args: argparse.Namespace) -> int:
    if not (CHECKOUT / "bench" / "suite.py").exists():
        raise ConfigError(
            f"the suite is bench/ of a source checkout, and {CHECKOUT} has none: clone the "
            "repository and pip install -e it"
        )
    argv = ["--out", str(Path(args.out).resolve())]
    argv += ["--quick"] * args.quick + ["--long"] * args.long
    argv += ["--only", args.only] if args.only else []
    argv += ["--realtime-s", str(args.realtime_s)] if args.realtime_s else []
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    return subprocess.run([sys.executable, "-m", "bench", *argv], cwd=CHECKOUT, env=env).returncode
