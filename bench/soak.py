"""Nothing lost under load: one long flight of the two real processes, every frame counted.

    python bench/soak.py --duration-s 600 --realtime      # 10 minutes on the wall clock
    python bench/soak.py --duration-s 600                 # the same in lockstep

Flies ``saturating`` in ``ftc+replan`` with a ground station attached (a UDP socket that
reads everything) and the MCAP log on. Reports frames per second on each link; frames
sent, received and recorded per link (they must match, or differ by exactly the counted
drops); and the resident memory of the plant, the companion and its log writer near the
start and at the end (from /proc). The numbers go to docs/RELIABILITY.md.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from companion.log.reader import messages, metadata  # noqa: E402

SCENARIO = ROOT / "scenarios" / "saturating.toml"


def rss_kib(pid: int) -> int:
    """Resident set size of a process (VmRSS), KiB."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    return 0


def children(pid: int) -> list[int]:
    path = Path(f"/proc/{pid}/task/{pid}/children")
    return [int(p) for p in path.read_text().split()] if path.exists() else []


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration-s", type=float, default=600.0)
    ap.add_argument("--realtime", action="store_true")
    args = ap.parse_args()
    clock = ["--realtime"] if args.realtime else []
    tmp = Path(tempfile.mkdtemp())
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    plant = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "sitl",
            "--listen",
            "udpin:127.0.0.1:0",
            "--scenario",
            str(SCENARIO),
            *clock,
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        cwd=ROOT,
    )
    assert plant.stdout is not None
    port = int(plant.stdout.readline().split("udpin:127.0.0.1:")[1].split()[0])
    gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    gcs.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 8 << 20)
    gcs.bind(("127.0.0.1", 0))
    gcs.settimeout(0.5)
    got_gcs = Counter[str]()
    stop = threading.Event()

    def read_gcs() -> None:
        while not stop.is_set():
            try:
                data = gcs.recv(65535)
            except TimeoutError:
                continue
            got_gcs["datagrams"] += 1
            got_gcs["bytes"] += len(data)

    reader = threading.Thread(target=read_gcs, daemon=True)
    reader.start()
    log, result = tmp / "soak.mcap", tmp / "soak.json"
    wall0 = time.monotonic()
    comp = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "companion.cli.companion",
            "--plant",
            f"udpout:127.0.0.1:{port}",
            "--gcs",
            f"udpout:127.0.0.1:{gcs.getsockname()[1]}",
            "--scenario",
            str(SCENARIO),
            "--mode",
            "ftc+replan",
            "--duration-s",
            str(args.duration_s),
            "--quiet",
            "--record",
            str(log),
            "--result",
            str(result),
            *clock,
        ],
        env=env,
        cwd=ROOT,
    )
    time.sleep(10.0 if args.realtime else 5.0)
    writer = children(comp.pid)
    start = {
        "plant": rss_kib(plant.pid),
        "companion": rss_kib(comp.pid),
        "writer": sum(rss_kib(p) for p in writer),
    }
    end = dict(start)
    while comp.poll() is None:
        end = {
            "plant": rss_kib(plant.pid),
            "companion": rss_kib(comp.pid),
            "writer": sum(rss_kib(p) for p in writer),
        }
        time.sleep(1.0)
    wall = time.monotonic() - wall0
    time.sleep(1.0)
    stop.set()
    plant.terminate()
    _, plant_err = plant.communicate(timeout=30)
    r = json.loads(result.read_text())
    recorded = Counter(m.topic for m in messages(log))
    rec_meta = metadata(log).get("recorder", {})
    sim = r["steps"] * 0.005
    rows = [
        ("companion -> plant", r["frames_to_plant"], recorded["/mavlink/companion_to_plant"]),
        ("plant -> companion", r["frames_from_plant"], recorded["/mavlink/plant_to_companion"]),
    ]
    print(
        f"flight: {sim:.0f} s simulated in {wall:.0f} s wall ({' '.join(clock) or 'lockstep'}), "
        f"{r['steps']} steps, resends {r['resends']}, bad frames {r['bad_frames']}, "
        f"recorder dropped {r['recorder_dropped']} (writer: {rec_meta.get('dropped_records')})"
    )
    print(f"{'link':<22}{'frames':>10}{'recorded':>10}{'per s (wall)':>14}")
    for name, sent, rec in rows:
        print(f"{name:<22}{sent:>10}{rec:>10}{sent / wall:>14.0f}")
    print(
        f"{'ground station (rx)':<22}{got_gcs['datagrams']:>10}{recorded['/mavlink/gcs']:>10}"
        f"{got_gcs['datagrams'] / wall:>14.0f}"
    )
    print(f"plant: {plant_err.strip().splitlines()[-1]}")
    print(f"{'RSS KiB':<12}{'start':>10}{'end':>10}")
    for k in start:
        print(f"{k:<12}{start[k]:>10}{end[k]:>10}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
