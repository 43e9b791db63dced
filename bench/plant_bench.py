"""Plant cost per step and lockstep exchange rate against a minimal client.

Run:  OPENBLAS_NUM_THREADS=1 python bench/plant_bench.py
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _stats import sample_us, summary

from sitl import dynamics
from sitl.endpoint import PlantEndpoint, TimeMode
from sitl.mav import new_codec, parse_datagram
from sitl.params import VehicleParams
from sitl.plant import Plant
from sitl.scenario import PlantScenario, SitlOptions

N = 20000


def physics() -> None:
    p = VehicleParams()
    s = dynamics.hover_state(p, 0.0, 0.0, 0.5)
    u = (0.0290, 0.0285, 0.0287, 0.0286)
    g = (1.0, 0.7, 1.0, 1.0)
    print(
        "RK4 step, 16 states (float tuples):         ",
        summary(sample_us(lambda: dynamics.rk4_step(s, u, g, p, 0.005), N)),
    )


def endpoint_side_by_side(truth: bool) -> None:
    """Per-step CPU of each side of one lockstep exchange, in one process, interleaved."""
    sc = PlantScenario(options=SitlOptions(publish_truth=truth))
    ep = PlantEndpoint(Plant(sc, np.random.default_rng(1)), TimeMode.LOCKSTEP, sc.options)
    client = new_codec(1, 191)
    addr = ("127.0.0.1", 1)
    ep.peers[addr] = 0.0
    state = {"t": 0, "answer": b""}
    plant_us: list[float] = []
    client_us: list[float] = []
    for k in range(N + 500):
        t0 = time.perf_counter_ns()
        frame = client.servo_output_raw_encode(
            state["t"], 0, 1572, 1572, 1572, 1572, 0, 0, 0, 0
        ).pack(client)
        state["t"] += 5000
        if state["answer"]:
            parse_datagram(client, state["answer"])
        t1 = time.perf_counter_ns()
        out = ep.on_datagram(frame, addr, 0.0)
        t2 = time.perf_counter_ns()
        state["answer"] = out[0][0]
        if k >= 500:
            client_us.append((t1 - t0) / 1000.0)
            plant_us.append((t2 - t1) / 1000.0)
    label = "on " if truth else "off"
    print(f"plant: decode + step + encode (truth {label}):", summary(plant_us))
    print(f"minimal client: encode + decode (truth {label}):", summary(client_us))


def lockstep_rate(steps: int = 20000, pinned: bool = False) -> None:
    """Two processes over loopback: steps per wall second with a plain-socket client."""
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    proc = subprocess.Popen(
        [sys.executable, "-m", "sitl", "--listen", "udpin:127.0.0.1:0"],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
        env=env,
    )
    assert proc.stdout is not None
    port = int(proc.stdout.readline().split("udpin:127.0.0.1:")[1].split()[0])
    if pinned:  # plant and this client on one CPU, as campaign workers side by side place them
        cpu = {sorted(os.sched_getaffinity(0))[-1]}
        os.sched_setaffinity(proc.pid, cpu)
        os.sched_setaffinity(0, cpu)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.settimeout(1.0)
    codec = new_codec(1, 191)
    rtt: list[float] = []
    t_start = time.perf_counter()
    for k in range(steps):
        t0 = time.perf_counter_ns()
        sock.sendto(
            codec.servo_output_raw_encode(k * 5000, 0, 1572, 1572, 1572, 1572, 0, 0, 0, 0).pack(
                codec
            ),
            ("127.0.0.1", port),
        )
        expected_ms = 5 * (k + 1)
        while not any(  # this step's state, not an earlier heartbeat or answer
            m.get_type() == "ATTITUDE" and m.time_boot_ms == expected_ms
            for m in parse_datagram(codec, sock.recvfrom(65535)[0])[0]
        ):
            pass
        rtt.append((time.perf_counter_ns() - t0) / 1000.0)
    wall = time.perf_counter() - t_start
    proc.terminate()
    proc.wait()
    if pinned:
        os.sched_setaffinity(0, set(range(os.cpu_count() or 1)))
    where = "one CPU" if pinned else "free   "
    print(
        f"lockstep, 2 processes, {where}: {steps / wall:6.0f} steps/s = "
        f"{steps * 0.005 / wall:5.1f} x real time"
    )
    print("  round trip per step:                     ", summary(rtt[500:]))


if __name__ == "__main__":
    physics()
    endpoint_side_by_side(truth=True)
    endpoint_side_by_side(truth=False)
    lockstep_rate(pinned=True)
    lockstep_rate(pinned=False)
