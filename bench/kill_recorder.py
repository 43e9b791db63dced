"""How much a ``kill -9`` of the companion (and its log writer) loses from the log.

    python bench/kill_recorder.py --kills 8

Real time, saturating.toml, the MCAP log on; the companion's process group is killed at
evenly spread times between 2 and 6 s after start, the log is recovered with
``companion.log.reader.recover``, and the gap between the kill and the last recovered
record (log time is the wall clock in real time) is reported: median, max.
"""

from __future__ import annotations

import argparse
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from _processes import start_plant  # noqa: E402

from companion.log.reader import recover  # noqa: E402

SCENARIO = ROOT / "scenarios" / "saturating.toml"


def one(kill_after_s: float, tmp: Path) -> float:
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    plant, port = start_plant("--realtime", "--scenario", str(SCENARIO))
    log = tmp / f"kill{kill_after_s:.2f}.mcap"
    comp = subprocess.Popen(
        [
            *(
                sys.executable,
                "-m",
                "companion.cli.companion",
                "--plant",
                f"udpout:127.0.0.1:{port}",
            ),
            *("--scenario", str(SCENARIO), "--realtime", "--quiet", "--record", str(log)),
        ],
        env=env,
        start_new_session=True,
    )
    time.sleep(kill_after_s)
    killed_ns = time.time_ns()
    os.killpg(comp.pid, signal.SIGKILL)
    comp.wait()
    plant.terminate()
    plant.communicate()
    info = recover(log, tmp / "fixed.mcap")
    return (killed_ns - info.last_log_ns) / 1e9


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kills", type=int, default=8)
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp())
    times = [2.0 + 4.0 * k / max(args.kills - 1, 1) for k in range(args.kills)]
    lost = [one(t, tmp) for t in times]
    for t, gap in zip(times, lost, strict=True):
        print(f"killed after {t:.2f} s: last recovered record {gap * 1000:.0f} ms before")
    print(
        f"lost: median {statistics.median(lost) * 1000:.0f} ms, max {max(lost) * 1000:.0f} ms "
        f"over {len(lost)} kills"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
