"""``qball-ftc plan``: the minimum-time plan and its certificate, without flying."""

from __future__ import annotations

import argparse
import json
import math
from typing import Any

import numpy as np

from companion.frames import ned_to_xyz
from companion.model import ModelParams


def add_parser(sub: Any) -> None:
    p = sub.add_parser(
        "plan",
        help="minimum-time rest-to-rest plan and its certificate",
        description="Plan the minimum-time move between two points (NED metres) under the PWM "
        "and pitch/roll bounds, optionally after a loss of effectiveness (the paper's (30)).",
    )
    p.add_argument("--from", dest="start", required=True, type=_vec3, metavar="N,E,D")
    p.add_argument("--to", dest="goal", required=True, type=_vec3, metavar="N,E,D")
    p.add_argument(
        "--theta-max-deg",
        type=_positive_deg,
        default=15.0,
        metavar="D",
        help="pitch bound (default %(default)s)",
    )
    p.add_argument(
        "--phi-max-deg",
        type=_positive_deg,
        default=15.0,
        metavar="D",
        help="roll bound (default %(default)s)",
    )
    p.add_argument(
        "--rho",
        type=_rho,
        default=1.0,
        metavar="R",
        help="safety factor of Section 3.4 in (0, 1] (default %(default)s)",
    )
    p.add_argument(
        "--loss",
        action="append",
        type=_loss,
        default=[],
        metavar="M:W",
        help="loss of effectiveness W in [0, 1) on motor M (1-4); repeatable",
    )
    p.add_argument("--json", action="store_true", help="print the certificate as JSON")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from companion.planning.planner import plan_rest_to_rest
    from companion.planning.quadrotor import Limits

    gamma = [1.0, 1.0, 1.0, 1.0]
    for motor, w in args.loss:
        gamma[motor - 1] *= 1.0 - w
    limits = Limits(
        math.radians(args.theta_max_deg),
        math.radians(args.phi_max_deg),
        args.rho,
        (gamma[0], gamma[1], gamma[2], gamma[3]),
    )
    plan = plan_rest_to_rest(
        ModelParams(), np.array(ned_to_xyz(*args.start)), np.array(ned_to_xyz(*args.goal)), limits
    )
    cert = plan.certificate
    if args.json:
        print(
            json.dumps(
                {"from_ned_m": args.start, "to_ned_m": args.goal, **cert.to_json()}, indent=2
            )
        )
    else:
        print(f"plan from NED {_fmt(args.start)} to {_fmt(args.goal)}")
        print(cert.table())
    return 0


def _fmt(v: tuple[float, float, float]) -> str:
    return "(" + ", ".join(f"{x:+.3f}" for x in v) + ") m"


def _vec3(text: str) -> tuple[float, float, float]:
    parts = text.split(",")
    try:
        values = [float(x) for x in parts]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected N,E,D in metres, got {text!r}") from None
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"expected three finite numbers N,E,D, got {text!r}")
    return (values[0], values[1], values[2])


def _positive_deg(text: str) -> float:
    v = _float(text)
    if not 0.0 < v < 90.0:
        raise argparse.ArgumentTypeError(f"an angle bound must be in (0, 90) degrees, got {text}")
    return v


def _rho(text: str) -> float:
    v = _float(text)
    if not 0.0 < v <= 1.0:
        raise argparse.ArgumentTypeError(f"rho must be in (0, 1], got {text}")
    return v


def _loss(text: str) -> tuple[int, float]:
    motor_text, sep, w_text = text.partition(":")
    if not sep or motor_text not in ("1", "2", "3", "4"):
        raise argparse.ArgumentTypeError(f"expected M:W with motor M in 1..4, got {text!r}")
    w = _float(w_text)
    if not 0.0 <= w < 1.0:
        raise argparse.ArgumentTypeError(f"a loss must be in [0, 1), got {w_text}")
    return int(motor_text), w


def _float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"not a finite number: {text!r}")
    return v
