"""A lossy, late link between the real processes: false alarms, detection delay, goal.

    python bench/link_faults.py [--loss 0 0.05 0.2 0.4] [--jitter-ms 0 10 30] [--seed 1]

Real time, paper-fig8 in ftc+replan, through the impairing relay of the integration tests
(datagrams lost, and delayed uniformly up to the jitter, both ways, from a seed). Per
cell two flights of 16 s: without faults (a detection is a false alarm) and with the
scenario's 30 % loss on motor 2 at 6 s (detection delay, diagnosed loss). Each row also
says whether the goal was reached and how often the link was too poor to diagnose.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from _processes import start_plant  # noqa: E402

from tests.integration.relay import Impairment, Relay  # noqa: E402

SCENARIO = ROOT / "scenarios" / "paper-fig8.toml"
FAULT_AT_S = 6.0


def flight(imp: Impairment, faults: bool, result: Path) -> tuple[dict[str, Any], str]:
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    plant, port = start_plant(
        "--realtime", "--scenario", str(SCENARIO), *([] if faults else ["--no-faults"])
    )
    relay = Relay(port, impairment=imp)
    comp = subprocess.run(
        [
            *(sys.executable, "-m", "companion.cli.companion", "--plant"),
            *(f"udpout:127.0.0.1:{relay.port}", "--scenario", str(SCENARIO), "--realtime"),
            *("--mode", "ftc+replan", "--duration-s", "16", "--result", str(result)),
        ],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )
    relay.close()
    plant.terminate()
    plant.communicate()
    return json.loads(result.read_text()), comp.stdout


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--loss", type=float, nargs="+", default=[0.0, 0.05, 0.2, 0.4])
    ap.add_argument("--jitter-ms", type=float, nargs="+", default=[0.0, 10.0, 30.0])
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp())
    print(
        f"{'loss':>5} {'jitter ms':>9} | {'false alarm':>11} {'goal':>5} {'too poor':>8} | "
        f"{'detect s':>8} {'w est':>6} {'goal':>5} {'too poor':>8}"
    )
    for loss in args.loss:
        for jitter in args.jitter_ms:
            imp = Impairment(loss=loss, jitter_s=jitter / 1000.0, seed=args.seed)
            clean, out_c = flight(imp, False, tmp / "clean.json")
            fault, out_f = flight(imp, True, tmp / "fault.json")
            delay = (
                f"{fault['detected_at_s'] - FAULT_AT_S:8.3f}"
                if fault["detected_at_s"] is not None
                else f"{'-':>8}"
            )
            w = fault["loss_estimate"]
            print(
                f"{loss:5.2f} {jitter:9.0f} | "
                f"{'yes' if clean['detected_at_s'] is not None else 'no':>11} "
                f"{'yes' if clean['goal_reached'] else 'no':>5} "
                f"{out_c.count('link too poor'):>8} | {delay} "
                f"{(f'{w:.3f}' if w is not None else '-'):>6} "
                f"{'yes' if fault['goal_reached'] else 'no':>5} {out_f.count('link too poor'):>8}",
                flush=True,
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
