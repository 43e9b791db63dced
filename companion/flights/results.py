"""A campaign's results: one row per run in ``DIR/results.csv``, rewritten whole after
every run (write and rename: a campaign stopped at any point leaves a readable file).

A row holds the run's id, its axis values, the mode, whether hover is possible, its
status and error, its wall time, and every ``summary.json`` field (SPEC 7.3): lists of
four numbers as ``name_1`` .. ``name_4``, other structures as JSON, null as empty.
"""

from __future__ import annotations

import csv
import json
import math
import os
from pathlib import Path
from typing import Any

from companion.flights.campaign import Run
from companion.flights.execute import Outcome

RESULTS = "results.csv"
OLD = "results.old.csv"  # rows of runs the campaign no longer has: kept, and resumed from
FIXED = ("run_id", "mode", "hover_possible", "status", "error", "run_wall_s")
Row = dict[str, str]


def row(run: Run, outcome: Outcome) -> Row:
    """The run's row, every value as the CSV holds it."""
    assert outcome.run_id == run.run_id, (outcome.run_id, run.run_id)
    fields: dict[str, Any] = {
        "run_id": run.run_id,
        **run.values,
        "mode": run.mode,
        "hover_possible": run.hover_possible,
        "status": "ok" if outcome.ok else "failed",
        "error": outcome.error,
        "run_wall_s": round(outcome.wall_s, 3),
    }
    for key, value in (outcome.summary or {}).items():
        if isinstance(value, list) and len(value) == 4 and all(_is_number(v) for v in value):
            fields.update({f"{key}_{i}": v for i, v in enumerate(value, start=1)})
        else:
            fields[key] = value
    return {k: _cell(v) for k, v in fields.items()}


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _cell(v: Any) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return ""
    if isinstance(v, list | dict):
        return json.dumps(v, separators=(",", ":"))
    return str(v)


def read(folder: Path, name: str = RESULTS) -> dict[str, Row]:
    """The rows already in ``folder/name`` by run id (none: a new campaign)."""
    path = folder / name
    if not path.exists():
        return {}
    with path.open(newline="", encoding="utf-8") as fh:
        return {r["run_id"]: r for r in csv.DictReader(fh) if r.get("run_id")}


def write(folder: Path, rows: list[Row], axes: tuple[str, ...], name: str = RESULTS) -> Path:
    """All rows, columns in a fixed order: id, axes, the run's fields, the summary's."""
    columns = [FIXED[0], *axes, *FIXED[1:]]
    for r in rows:
        columns += [k for k in r if k not in columns]
    path = folder / name
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("w", newline="", encoding="utf-8") as fh:
        writer = csv.DictWriter(fh, columns, restval="")
        writer.writeheader()
        writer.writerows(rows)
    os.replace(tmp, path)
    return path
