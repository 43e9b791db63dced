"""``qball-sitl``: run the Qball-X4 plant as a MAVLink 2 endpoint over UDP (SPEC 7.1)."""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import os
import sys
from typing import NoReturn

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # 2 BLAS threads on 2 cores: 4-5x worse p99

import numpy as np

from sitl import scenario as scenario_mod
from sitl.endpoint import PlantEndpoint, TimeMode
from sitl.errors import ConfigError
from sitl.link import UdpServer, is_loopback, parse_listen_url
from sitl.mav import load_signing_key
from sitl.plant import Plant
from sitl.scenario import Failsafe
from sitl.server import Stop, run

MAX_POLL_US = 50_000  # a poll longer than the plant's housekeeping period buys nothing


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="qball-sitl",
        description="Software-in-the-loop Quanser Qball-X4 quadrotor speaking MAVLink 2 over UDP. "
        "Takes motor PWM as SERVO_OUTPUT_RAW, returns ATTITUDE and LOCAL_POSITION_NED.",
    )
    p.add_argument(
        "--listen",
        default="udpin:127.0.0.1:14560",
        metavar="URL",
        help="where to bind, udpin:HOST:PORT (port 0: any free port; default %(default)s)",
    )
    p.add_argument(
        "--listen-fd",
        type=int,
        metavar="FD",
        help="listen on this inherited, already bound UDP socket instead of --listen (how "
        "qball-ftc run starts the plant: it knows the port before the plant has started)",
    )
    mode = p.add_mutually_exclusive_group()
    mode.add_argument(
        "--lockstep",
        dest="realtime",
        action="store_false",
        default=False,
        help="one SERVO_OUTPUT_RAW advances the physics one period (default)",
    )
    mode.add_argument(
        "--realtime",
        dest="realtime",
        action="store_true",
        help="run at 200 Hz on the wall clock with zero-order hold",
    )
    p.add_argument("--scenario", metavar="FILE", help="scenario TOML (default: hover 0.5 m up)")
    p.add_argument(
        "--seed", type=int, metavar="N", help="sensor-noise seed (overrides the scenario)"
    )
    p.add_argument("--no-truth", action="store_true", help="do not publish ground truth")
    p.add_argument(
        "--no-faults",
        action="store_true",
        help="ignore the scenario's [[faults]] (the nominal run of a fault scenario)",
    )
    p.add_argument(
        "--link-timeout-s",
        type=float,
        metavar="S",
        help="real time: silence after which the link is declared lost",
    )
    p.add_argument(
        "--failsafe", choices=[f.value for f in Failsafe], help="real time: what to do on link loss"
    )
    p.add_argument(
        "--signing-key",
        metavar="FILE",
        help="MAVLink 2 signing: a 32-byte key file, or a passphrase file (SHA-256, as "
        "MAVProxy's 'signing setup'); commands must then be signed",
    )
    p.add_argument(
        "--poll-us",
        type=int,
        default=0,
        metavar="US",
        help="lockstep: poll for the next command up to US microseconds before sleeping, "
        "for a plant with a CPU of its own (qball-ftc run: a flight alone; default 0)",
    )
    return p


def configure(args: argparse.Namespace) -> scenario_mod.PlantScenario:
    """The scenario with the command line's overrides applied."""
    sc = scenario_mod.load(args.scenario) if args.scenario else scenario_mod.PlantScenario()
    if args.seed is not None:
        if args.seed < 0:
            raise ConfigError(f"--seed must be >= 0, got {args.seed}")
        sc = dataclasses.replace(sc, seed=args.seed)
    if args.no_faults:
        sc = dataclasses.replace(sc, faults=())
    opts = sc.options
    if args.no_truth:
        opts = dataclasses.replace(opts, publish_truth=False)
    if args.link_timeout_s is not None:
        if not args.link_timeout_s > 0:
            raise ConfigError(f"--link-timeout-s must be > 0, got {args.link_timeout_s}")
        opts = dataclasses.replace(opts, link_timeout_s=args.link_timeout_s)
    if args.failsafe is not None:
        opts = dataclasses.replace(opts, failsafe=Failsafe(args.failsafe))
    return dataclasses.replace(sc, options=opts)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        host, port = parse_listen_url(args.listen)
        if not 0 <= args.poll_us <= MAX_POLL_US:
            raise ConfigError(f"--poll-us {args.poll_us}: expected 0..{MAX_POLL_US}")
        if args.poll_us and args.realtime:
            raise ConfigError("--poll-us is for lockstep (real time keeps the wall clock)")
        sc = configure(args)
        key = load_signing_key(args.signing_key) if args.signing_key else None
        if args.listen_fd is not None:
            link = UdpServer.inherited(args.listen_fd)
            host = link.address[0]
        else:
            link = UdpServer.bind(host, port)
    except ConfigError as exc:
        print(f"qball-sitl: error: {exc}", file=sys.stderr)
        return 2
    if key is None and not is_loopback(host):
        print(
            f"qball-sitl: warning: listening on {host} without --signing-key: anyone who can "
            "reach this port can command the vehicle",
            file=sys.stderr,
            flush=True,
        )
    mode = TimeMode.REALTIME if args.realtime else TimeMode.LOCKSTEP
    plant = Plant(sc, np.random.default_rng(sc.seed))
    endpoint = PlantEndpoint(plant, mode, sc.options, key)
    stop = Stop()
    stop.install()
    bound_host, bound_port = link.address
    print(
        f"qball-sitl: listening on udpin:{bound_host}:{bound_port} ({mode.value}, "
        f"scenario {sc.name}, seed {sc.seed}{', signed' if key else ''})",
        flush=True,
    )
    try:
        run(endpoint, link, stop, args.poll_us / 1e6)
    finally:
        stop.close()
        link.close()
        print(
            f"qball-sitl: stopped after {endpoint.steps} steps (t={endpoint.plant.t_s:.3f} s); "
            f"{endpoint.counters.summary()}",
            file=sys.stderr,
            flush=True,
        )
    return 0


def entry() -> None:
    """The console script: :func:`main`, then out without the interpreter's teardown
    (everything is closed by then; 0.02 s that ``qball-ftc run`` waits for per flight)."""
    code = main()
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(OSError, ValueError):
            stream.flush()
    os._exit(code)


if __name__ == "__main__":
    entry()
