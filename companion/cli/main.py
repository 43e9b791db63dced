"""``qball-ftc``: the project's command line (SPEC 7.1)."""

from __future__ import annotations

import argparse
import re
import sys
from typing import NoReturn

from companion.cli import campaign, log, plan, run
from companion.errors import ConfigError, InfeasibleError


class Parser(argparse.ArgumentParser):
    """argparse that reports a bad argument in one line, without the usage block."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def build_parser() -> argparse.ArgumentParser:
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
    return p


VECTOR_OPTIONS = ("--from", "--to")
NEGATIVE_VALUE = re.compile(r"^-\.?\d")


def join_negative_values(argv: list[str]) -> list[str]:
    """``--to -1.5,0,-0.5`` as ``--to=-1.5,0,-0.5``: argparse would take it for an option."""
    out: list[str] = []
    i = 0
    while i < len(argv):
        if argv[i] in VECTOR_OPTIONS and i + 1 < len(argv) and NEGATIVE_VALUE.match(argv[i + 1]):
            out.append(f"{argv[i]}={argv[i + 1]}")
            i += 2
        else:
            out.append(argv[i])
            i += 1
    return out


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(join_negative_values(sys.argv[1:] if argv is None else argv))
    try:
        return int(args.run(args))
    except (ConfigError, InfeasibleError) as exc:
        kind = "infeasible" if isinstance(exc, InfeasibleError) else "error"
        print(f"qball-ftc {args.command}: {kind}: {exc}", file=sys.stderr)
        return 2 if kind == "error" else 1
    except KeyboardInterrupt:  # the children got it too, and have stopped
        print(f"qball-ftc {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
