"""``qball-ftc``: the project's command line (SPEC 7.1)."""

from __future__ import annotations

import argparse
import os
import sys

from companion.cli.args import Parser, join_negative_values
from companion.cli.leave import run_and_leave
from companion.errors import ConfigError, InfeasibleError
from companion.flights import launch

FLYING_HERE = ("run", "demo", "campaign")  # commands whose flights fork from the launch server


def build_parser() -> argparse.ArgumentParser:
    # The commands (numpy and the rest, 0.16 s) are imported here, not with this module:
    # see entry().
    from companion.cli import bench, campaign, log, plan, run

    p = Parser(
        prog="qball-ftc",
        description="Active fault-tolerant control of a Qball-X4 "
        "quadrotor over MAVLink: plan, fly, replay and report.",
    )
    sub = p.add_subparsers(dest="command", required=True, parser_class=Parser)
    plan.add_parser(sub)
    run.add_parsers(sub)
    log.add_parsers(sub)
    campaign.add_parser(sub)
    bench.add_parser(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(join_negative_values(sys.argv[1:] if argv is None else argv))
    try:
        return int(args.run(args))
    except (ConfigError, InfeasibleError) as exc:
        kind = "infeasible" if isinstance(exc, InfeasibleError) else "error"
        print(f"qball-ftc {args.command}: {kind}: {exc}", file=sys.stderr)
        return 2 if kind == "error" else 1
    except launch.LaunchError as exc:  # the flights' processes could not be started
        print(f"qball-ftc {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:  # the children got it too, and have stopped
        print(f"qball-ftc {args.command}: interrupted", file=sys.stderr)
        return 130


def entry() -> None:
    """The console script: :func:`main`, then out without the teardown. A command that
    flies here (not a campaign on a cluster) starts the launch server first, so that the
    flights' programs are imported while this process imports its own."""
    os.environ.setdefault(launch.BLAS_THREADS, "1")  # before numpy: no BLAS threads here
    argv = sys.argv[1:]
    if argv[:1] and argv[0] in FLYING_HERE and "--scheduler" not in argv:
        launch.warm()
    run_and_leave(_main_and_close)


def _main_and_close() -> int:
    """:func:`main`, then the launch server stopped and waited for (``launch.close``)."""
    try:
        return main()
    finally:
        launch.close()


if __name__ == "__main__":
    entry()
