"""Fly qball-sitl from a plain pymavlink client: hover, break motor 2, watch it tip over.

Any MAVLink client can drive the plant; this one uses ``mavutil`` as a user script
would. It starts the plant in lockstep on a free port, holds hover PWM for 1 s,
sets a 30 % loss on motor 2 with ArduPilot's ``SIM_ENGINE_FAIL``/``SIM_ENGINE_MUL``
and flies on open loop for 1 s more, printing what the plant reports.

    python examples/scripted_flight.py
"""

from __future__ import annotations

import os
import subprocess
import sys

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil

HOVER_US = 1572  # mg/(4K) = 0.02861 normalised -> 1000 + 0.02861/0.05 * 1000 us


def main() -> int:
    plant = subprocess.Popen(
        [sys.executable, "-m", "sitl", "--listen", "udpin:127.0.0.1:0"],
        stdout=subprocess.PIPE,
        text=True,
    )
    assert plant.stdout is not None
    banner = plant.stdout.readline()
    print(banner.strip())
    port = int(banner.split("udpin:127.0.0.1:")[1].split()[0])
    link = mavutil.mavlink_connection(
        f"udpout:127.0.0.1:{port}", source_system=1, source_component=191
    )
    print(f"{'t [s]':>6} {'down [m]':>9} {'pitch [deg]':>12} {'roll [deg]':>11} {'W_TRUE2':>8}")
    w2 = 0.0
    try:
        for k in range(400):
            if k == 200:
                link.mav.param_set_send(1, 1, b"SIM_ENGINE_MUL", 0.7, 9)
                link.mav.param_set_send(1, 1, b"SIM_ENGINE_FAIL", 2, 6)  # bit 1 = motor 2
            link.mav.servo_output_raw_send(k * 5000, 0, *(HOVER_US,) * 4, 0, 0, 0, 0)
            att = pos = None
            while att is None or pos is None:
                m = link.recv_match(blocking=True, timeout=5)
                if m is None:
                    raise RuntimeError("plant stopped answering")
                if m.get_type() == "ATTITUDE" and m.time_boot_ms == 5 * (k + 1):
                    att = m
                elif m.get_type() == "LOCAL_POSITION_NED" and m.time_boot_ms == 5 * (k + 1):
                    pos = m
                elif m.get_type() == "NAMED_VALUE_FLOAT" and m.name == "W_TRUE2":
                    w2 = m.value
            if (k + 1) % 40 == 0:
                print(
                    f"{(k + 1) * 0.005:6.2f} {pos.z:9.3f} {att.pitch * 57.2958:12.2f} "
                    f"{att.roll * 57.2958:11.2f} {w2:8.2f}"
                )
    finally:
        plant.terminate()
        plant.wait()
    return 0


if __name__ == "__main__":
    sys.exit(main())
