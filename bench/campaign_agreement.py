"""The shipped campaign over the wire against bench/replan_sweep.py in-process: case by case.

``campaigns/replan-sweep.toml`` flies the cases of the sweep's first vehicle (1.4 kg, 30 deg,
rho 0.9) as real flights; this compares, for the cases both have, whether the goal was
reached, t_r, and the mission time, and tabulates where they differ.

    qball-ftc campaign campaigns/replan-sweep.toml --out out/replan-sweep
    python bench/campaign_agreement.py out/replan-sweep/results.csv [docs/replan_sweep.json]
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path
from typing import Any

VEHICLE = "1.4 kg, 30 deg, rho 0.9"
T_F_S, START_AT_S = 1.7438380472368638, 5.0


def onset_at_s(onset: Any) -> float:
    return START_AT_S - 1.0 if onset == "hover" else START_AT_S + float(onset) * T_F_S


def _num(s: str) -> float | None:
    return float(s) if s else None


def compare(rows: list[dict[str, str]], sweep: list[dict[str, Any]]) -> dict[str, Any]:
    wire = {
        (r["mode"], round(float(r["faults.0.at_s"]), 3), int(r["faults.0.motor"]),
         float(r["faults.0.loss"])): r
        for r in rows
        if r["status"] == "ok"
    }  # fmt: skip
    same = {"goal_reached": 0, "t_r_s": 0, "mission_time_s": 0}
    differ: list[str] = []
    cases = 0
    for s in sweep:
        if s["vehicle"] != VEHICLE:
            continue
        key = (s["mode"], round(onset_at_s(s["onset"]), 3), s["motor"], s["loss"])
        r = wire.get(key)
        if r is None:
            continue
        cases += 1
        got = {
            "goal_reached": r["goal_reached"] == "True",
            "t_r_s": _num(r["t_r_s"]),
            "mission_time_s": _num(r["mission_time_s"]),
        }
        want = {k: s[k] for k in same}
        for k in same:
            a, b = got[k], want[k]
            ok = a == b if isinstance(a, bool) or a is None or b is None else abs(a - b) < 1e-9
            same[k] += ok
            if not ok:
                differ.append(f"{key}: {k} wire {a} in-process {b}")
    return {"cases": cases, "same": same, "differ": differ}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("results", type=Path)
    p.add_argument("sweep", type=Path, nargs="?", default=Path("docs/replan_sweep.json"))
    args = p.parse_args()
    with args.results.open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    out = compare(rows, json.loads(args.sweep.read_text()))
    print(f"{out['cases']} cases in both")
    for k, n in out["same"].items():
        print(f"  {k:<15} same in {n}/{out['cases']}")
    for line in out["differ"]:
        print("  differs:", line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
