"""The wire limit: a bare pymavlink ping-pong against the project's lockstep exchange rate.

Two processes on loopback UDP exchange what a lockstep period exchanges, one
``SERVO_OUTPUT_RAW`` out and ``ATTITUDE`` + ``LOCAL_POSITION_NED`` back, each side doing
nothing but pymavlink's packing and parsing (no physics, no control, no log). That is
the most any lockstep MAVLink pair in Python can exchange here. The project's rate is
``qball-ftc run`` flying paper-lab in ftc+replan with recording, timed from outside as
bench/run_speed.py does, in the same run. The bare pair is measured on one CPU (as
campaign workers side by side place a flight) and free; the limit is the faster of the
two.

    OPENBLAS_NUM_THREADS=1 python bench/wire_limit.py [--reps 5] [--exchanges 10000]
"""

from __future__ import annotations

import argparse
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ["MAVLINK20"] = "1"
from pymavlink.dialects.v20 import common as mavlink
from run_speed import LONG_S, SHORT_S, scenario_for, timed_run

from companion.flights.process import loop_cpu

PERIOD_S = 0.005


def echo(port_file: str) -> None:
    """The far side: answer each command with that period's two state frames."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    Path(port_file).write_text(str(sock.getsockname()[1]))
    codec = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    while True:
        data, peer = sock.recvfrom(2048)
        if data == b"stop":
            return
        for m in codec.parse_buffer(data) or []:
            t_ms = (m.time_usec + 5000) // 1000
            att = codec.attitude_encode(t_ms, 0.01, -0.02, 0.03, 0.0, 0.0, 0.0).pack(codec)
            pos = codec.local_position_ned_encode(t_ms, 1.0, 2.0, -0.5, 0.0, 0.0, 0.0)
            sock.sendto(att + pos.pack(codec), peer)


def ping_pong(exchanges: int, pinned: bool) -> float:
    """Exchanges per second of the bare pair."""
    with tempfile.TemporaryDirectory() as tmp:
        port_file = str(Path(tmp) / "port")
        far = subprocess.Popen([sys.executable, __file__, "--echo", port_file])
        cpu = loop_cpu() if pinned else None
        mine = os.sched_getaffinity(0)
        if cpu is not None:
            os.sched_setaffinity(far.pid, {cpu})
            os.sched_setaffinity(0, {cpu})
        try:
            while not Path(port_file).exists() or not Path(port_file).read_text():
                time.sleep(0.01)
            addr = ("127.0.0.1", int(Path(port_file).read_text()))
            sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            codec = mavlink.MAVLink(None, srcSystem=1, srcComponent=191)
            t0 = time.perf_counter()
            for k in range(exchanges):
                cmd = codec.servo_output_raw_encode(k * 5000, 0, *[1500] * 4, *[0] * 4)
                sock.sendto(cmd.pack(codec), addr)
                got = codec.parse_buffer(sock.recv(2048)) or []
                assert [m.get_type() for m in got] == ["ATTITUDE", "LOCAL_POSITION_NED"]
            rate = exchanges / (time.perf_counter() - t0)
            sock.sendto(b"stop", addr)
            far.wait(timeout=10)
        finally:
            os.sched_setaffinity(0, mine)
            if far.poll() is None:
                far.kill()
            far.wait(timeout=10)
    return rate


def measure(reps: int, exchanges: int = 10_000) -> dict[str, list[float]]:
    """The bare pair (one CPU, free) and ``qball-ftc run`` alternating, ``reps`` times:
    exchanges/s of the pair, and the run's speed-up and fixed cost (run_speed's way)."""
    out: dict[str, list[float]] = {"bare_one_cpu": [], "bare_free": [], "speed": [], "fixed_s": []}
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        files = {d: scenario_for(d, folder) for d in (LONG_S, SHORT_S)}
        for rep in range(reps):
            out["bare_one_cpu"].append(ping_pong(exchanges, True))
            out["bare_free"].append(ping_pong(exchanges, False))
            t = {d: timed_run(f, folder / f"o{rep}-{d:g}") for d, f in files.items()}
            speed = (LONG_S - SHORT_S) / (t[LONG_S] - t[SHORT_S])
            out["speed"].append(speed)
            out["fixed_s"].append(t[SHORT_S] - SHORT_S / speed)
    return out


def main() -> int:
    if len(sys.argv) == 3 and sys.argv[1] == "--echo":
        echo(sys.argv[2])
        return 0
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--reps", type=int, default=5, help="repetitions (default 5)")
    p.add_argument("--exchanges", type=int, default=10_000, help="per ping-pong (10000)")
    args = p.parse_args()
    m = measure(args.reps, args.exchanges)
    project = [x / PERIOD_S for x in m["speed"]]
    limit = max(statistics.median(m["bare_one_cpu"]), statistics.median(m["bare_free"]))
    ours = statistics.median(project)
    print(f"bare pymavlink ping-pong, {args.exchanges} exchanges x {args.reps}:")
    for key, label in (("bare_one_cpu", "one CPU"), ("bare_free", "free   ")):
        r = m[key]
        print(f"  {label}: median {statistics.median(r):7.0f} exchanges/s "
              f"[{min(r):.0f}, {max(r):.0f}]")  # fmt: skip
    print(
        f"qball-ftc run (paper-lab, ftc+replan, recording): median {ours:6.0f} periods/s "
        f"[{min(project):.0f}, {max(project):.0f}] = {ours * PERIOD_S:.1f}x real time"
    )
    print(f"project / wire limit (the faster placement of the bare pair): {ours / limit:.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
