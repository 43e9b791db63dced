"""Real time with plans made after a fault: the intervals between the commands the
companion sends around each plan (read back from the log).

    OPENBLAS_NUM_THREADS=1 python bench/realtime_plans.py [--route | --move] [--probe]
        [--baseline CHECKOUT]

paper-lab in ftc+replan, 20 s: after its fault (t_r ~6.4 s) the plans count the tilt's
thrust and search on exact extrema, so a plan costs 6-50 ms. Three goals from a ground
station (``SET_POSITION_TARGET_LOCAL_NED``, as MAVProxy's ``position`` sends) at 9, 10 and
13 s of the flight (the second while the first is flown), then a landing (``NAV_LAND``)
at 16.5 s. With ``--route``, no requests but a route of three waypoints after the
mission's goal (a leg planned as the last one is reached); with ``--move``, saturating
(its fault at 4 s, its move at 5 s, so planned under (30)) and no requests. For each
plan (goal, landing, the mission's move, a leg), the longest interval between commands
from when it was asked (a move: the period that took its plan) to 0.5 s later; each gap
over 10 ms, and with ``--probe`` (as ``bench/realtime_jitter.py``'s) which were the
machine's. ``--baseline`` flies another checkout first, then this one.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
from _processes import checkouts
from _stall_probe import Probes
from pymavlink import mavutil
from realtime_jitter import SERVO_OUTPUT_RAW, stalls

from companion import scenario as scenario_mod
from companion.log.reader import messages

GOALS = ((9.0, (-1.0, 0.5, -0.5)), (10.0, (-0.5, -0.5, -0.6)), (13.0, (-1.5, 0.0, -0.5)))
LAND_AT_S = 16.5  # after the goals, a landing (MAVProxy's "land": COMMAND_LONG NAV_LAND)
ROUTE = "waypoints_ned_m = [[-1.5, 0.8, -0.7], [-0.5, 0.8, -0.5], [-0.5, -0.5, -0.6]]\n"
WINDOW_S = 0.5
IGNORE_POS = 0b110111111000  # SET_POSITION_TARGET_LOCAL_NED: position only


def fly(
    folder: Path, checkout: Path | None, case: str = "requests", probe: bool = False
) -> list[str]:
    sc = folder / "plans.toml"
    text = re.sub(
        r"duration_s = [0-9.]+",
        "duration_s = 20.0",
        scenario_mod.find("saturating" if case == "move" else "paper-lab").read_text(),
    )
    if case == "route":
        text = text.replace("[mission]\n", "[mission]\n" + ROUTE)
    sc.write_text(text)
    env = dict(os.environ, PYTHONUNBUFFERED="1", OPENBLAS_NUM_THREADS="1")
    if checkout is not None:
        env["PYTHONPATH"] = str(checkout)
    log = folder / f"{'base' if checkout else 'this'}.mcap"
    probes = Probes(folder) if probe else None
    with probes or contextlib.nullcontext():
        _requests(folder, sc, log, env, checkout, case == "requests")
    machine = {cpu: s for cpu, (_, s) in probes.stalls().items()} if probes else None
    return _intervals(log, machine)


def _requests(
    folder: Path, sc: Path, log: Path, env: dict[str, str], checkout: Path | None, asks: bool
) -> None:
    """Plant and companion in real time, and the ground station's requests."""
    plant = subprocess.Popen(
        [sys.executable, "-m", "sitl", "--listen", "udpin:127.0.0.1:0", "--realtime",
         "--scenario", str(sc)],
        stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, env=env, cwd=checkout,
    )  # fmt: skip
    assert plant.stdout is not None
    port = int(plant.stdout.readline().split("udpin:127.0.0.1:")[1].split()[0])
    comp = subprocess.Popen(
        [sys.executable, "-m", "companion.cli.companion", "--plant", f"udpout:127.0.0.1:{port}",
         "--gcs", "udpin:127.0.0.1:0", "--realtime", "--scenario", str(sc), "--record",
         str(log), "--result", str(folder / "result.json")],
        stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, env=env, cwd=checkout,
    )  # fmt: skip
    assert comp.stdout is not None
    gcs_port = int(comp.stdout.readline().rsplit(":", 1)[1])
    gcs = mavutil.mavlink_connection(f"udpout:127.0.0.1:{gcs_port}", source_system=255)
    mav = mavutil.mavlink
    gcs.mav.heartbeat_send(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    t0 = time.monotonic()
    for at_s, (n, e, d) in GOALS if asks else ():
        while time.monotonic() - t0 < at_s:
            gcs.recv_match(blocking=True, timeout=0.05)  # keep the port's traffic read
        frame, mask = mav.MAV_FRAME_LOCAL_NED, IGNORE_POS
        gcs.mav.set_position_target_local_ned_send(0, 1, 1, frame, mask, n, e, d, *[0] * 8)
    while asks and time.monotonic() - t0 < LAND_AT_S:
        gcs.recv_match(blocking=True, timeout=0.05)
    if asks:
        gcs.mav.command_long_send(1, 1, mav.MAV_CMD_NAV_LAND, 0, *[0] * 7)
    comp.communicate(timeout=120)
    plant.terminate()
    plant.wait()
    gcs.close()


def _intervals(log: Path, machine: dict[int, Any] | None) -> list[str]:
    """The longest interval near each plan, and each gap over 10 ms (with the probes'
    ``machine`` stalls, which of them were the machine's)."""
    sent = [  # (wall ns at sending, the command's time_usec) of every SERVO_OUTPUT_RAW
        (m.log_ns, int.from_bytes(m.data[10:14], "little"))  # time_usec: a uint32
        for m in messages(log, ("/mavlink/companion_to_plant",))
        if int.from_bytes(m.data[7:10], "little") == SERVO_OUTPUT_RAW
    ]
    wall = np.array([w for w, _ in sent], dtype=np.int64)
    sim_s = np.array([t for _, t in sent]) / 1e6
    gaps_ms = np.diff(wall) / 1e6
    lines = []
    for m in messages(log, ("/companion/decision",)):
        d = m.json()
        planned = d["kind"] == "goal_request" or d["text"].startswith("plan (mission")
        landing = d["kind"] == "gcs_request" and d["text"].startswith("landing at")
        if not (planned or landing):
            continue
        found = re.search(r"asked at (\d+\.\d+)s\]$", d["text"])
        asked_s = float(found.group(1)) if found else float(d["t_s"])
        near = (sim_s[1:] >= asked_s) & (sim_s[1:] <= asked_s + WINDOW_S)
        worst = float(gaps_ms[near].max()) if near.any() else float("nan")
        lines.append(f"{asked_s:6.3f} s: longest interval {worst:5.2f} ms ({d['text'][:60]})")
    gaps, machines = stalls(log, wall, machine)
    lines += [f"gap at {line}" for line in gaps]
    theirs = f", {machines} of them the machine's" if machine is not None else ""
    lines.append(f"flight: max {gaps_ms.max():.2f} ms, {len(gaps)} gaps > 10 ms{theirs}")
    return lines


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--baseline", type=Path, default=None, metavar="CHECKOUT")
    case = p.add_mutually_exclusive_group()
    case.add_argument("--route", action="store_true", help="a route's legs, no requests")
    case.add_argument("--move", action="store_true", help="saturating's move after its fault")
    p.add_argument("--probe", action="store_true", help="the machine's stalls beside the flight")
    args = p.parse_args()
    case_of = "route" if args.route else "move" if args.move else "requests"
    with tempfile.TemporaryDirectory() as tmp:
        for label, checkout in checkouts(args.baseline).items():
            for line in fly(Path(tmp), checkout, case_of, args.probe):
                print(f"  {label:<8}: {line}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
