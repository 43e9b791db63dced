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
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from companion.log.reader import messages, metadata  # noqa: E402

SCENARIO = ROOT / "scenarios" / "saturating.toml"


def rss_kib(pid: int) -> int:
    """Resident set size of a process (VmRSS), KiB."""
    path = Path(f"/proc/{pid}/status")
    if not path.exists():
        return 0  # gone (the writer may end before the companion does)
    for line in path.read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    return 0


def children(pid: int) -> list[int]:
    path = Path(f"/proc/{pid}/task/{pid}/children")
    return [int(p) for p in path.read_text().split()] if path.exists() else []


class GroundStationReader:
    """A UDP socket that reads everything the companion's ground-station port sends."""

    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 8 << 20)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.5)
        self.port: int = self.sock.getsockname()[1]
        self.datagrams = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self) -> None:
        while not self._stop.is_set():
            try:
                self.sock.recv(65535)
            except TimeoutError:
                continue
            self.datagrams += 1

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        self.sock.close()


def start(args: list[str], env: dict[str, str], **kw: Any) -> subprocess.Popen[str]:
    return subprocess.Popen([sys.executable, "-m", *args], text=True, env=env, cwd=ROOT, **kw)


def memory(plant: int, comp: int, writer: list[int]) -> dict[str, int]:
    return {
        "plant": rss_kib(plant),
        "companion": rss_kib(comp),
        "writer": sum(rss_kib(p) for p in writer),
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration-s", type=float, default=600.0)
    ap.add_argument("--realtime", action="store_true")
    args = ap.parse_args()
    clock = ["--realtime"] if args.realtime else []
    tmp = Path(tempfile.mkdtemp())
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    listen = ["--listen", "udpin:127.0.0.1:0", "--scenario", str(SCENARIO), *clock]
    plant = start(["sitl", *listen], env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert plant.stdout is not None
    port = int(plant.stdout.readline().split("udpin:127.0.0.1:")[1].split()[0])
    gcs = GroundStationReader()
    log, result = tmp / "soak.mcap", tmp / "soak.json"
    wall0 = time.monotonic()
    comp = start(
        [
            *("companion.cli.companion", "--plant", f"udpout:127.0.0.1:{port}"),
            *("--gcs", f"udpout:127.0.0.1:{gcs.port}", "--scenario", str(SCENARIO)),
            *("--mode", "ftc+replan", "--duration-s", str(args.duration_s), "--quiet"),
            *("--record", str(log), "--result", str(result), *clock),
        ],
        env,
    )
    time.sleep(10.0 if args.realtime else 5.0)
    writer = children(comp.pid)
    first = end = memory(plant.pid, comp.pid, writer)
    while comp.poll() is None:
        now = memory(plant.pid, comp.pid, writer)
        if all(now.values()):  # the last sample with every process still there
            end = now
        time.sleep(1.0)
    wall = time.monotonic() - wall0
    time.sleep(1.0)
    gcs.close()
    plant.terminate()
    _, plant_err = plant.communicate(timeout=30)
    report(json.loads(result.read_text()), log, wall, clock, gcs.datagrams, plant_err)
    print(f"{'RSS KiB':<12}{'start':>10}{'end':>10}")
    for k in first:
        print(f"{k:<12}{first[k]:>10}{end[k]:>10}")
    return 0


def report(
    r: dict[str, Any], log: Path, wall: float, clock: list[str], gcs_rx: int, plant_err: str
) -> None:
    """Frames per link: sent or received against recorded, and their rate."""
    recorded = Counter(m.topic for m in messages(log))
    rec_meta = metadata(log).get("recorder", {})
    steps = int(r["steps"])
    print(
        f"flight: {steps * 0.005:.0f} s simulated in {wall:.0f} s wall "
        f"({' '.join(clock) or 'lockstep'}), {steps} steps, resends {r['resends']}, "
        f"bad frames {r['bad_frames']}, recorder dropped {r['recorder_dropped']} "
        f"(writer: {rec_meta.get('dropped_records')})"
    )
    rows = [
        ("companion -> plant", r["frames_to_plant"], recorded["/mavlink/companion_to_plant"]),
        ("plant -> companion", r["frames_from_plant"], recorded["/mavlink/plant_to_companion"]),
        ("ground station (rx)", gcs_rx, recorded["/mavlink/gcs"]),
    ]
    print(f"{'link':<22}{'frames':>10}{'recorded':>10}{'per s (wall)':>14}")
    for name, sent, rec in rows:
        n = int(sent)
        print(f"{name:<22}{n:>10}{rec:>10}{n / wall:>14.0f}")
    print(f"plant: {plant_err.strip().splitlines()[-1]}")


if __name__ == "__main__":
    sys.exit(main())
