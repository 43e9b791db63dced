"""A campaign's report from its ``results.csv`` rows: ``DIR/campaign.png`` and
``DIR/summary.md``.

What a run's fault was comes from its ``fault_true`` (what the plant injected, SPEC 7.3),
not from the axes, so the report reads any campaign. Per run, of its first fault:

- detection delay: ``detected_at_s`` minus the onset;
- identification error: ``|loss_estimate - loss|`` when the diagnosed motor is the
  damaged one (a wrong motor is counted apart);
- a false alarm: a detection before any fault, or in a flight without one;
- the damaged motor's time at its limit from t_r on (``saturated_after_tr_s``).
"""

from __future__ import annotations

import json
import statistics
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

from companion.flights.results import Row

MODES = ("nominal", "passive", "ftc", "ftc+replan")
GRID_AXES = ("faults.0.at_s", "faults.0.motor", "faults.0.loss")


@dataclass(frozen=True)
class Flight:
    """What the report reads of one run."""

    mode: str
    ok: bool
    hover_possible: bool
    motor: int | None  # the first injected fault's; None: no fault flew
    loss: float | None
    onset_s: float | None
    detected_at_s: float | None
    diagnosed_motor: int | None
    loss_estimate: float | None
    goal_reached: bool
    crashed: bool
    mission_time_s: float | None
    saturated_after_tr_s: float  # the damaged motor's (0 without a fault or t_r)

    @property
    def delay_s(self) -> float | None:
        if self.onset_s is None or self.detected_at_s is None:
            return None
        return self.detected_at_s - self.onset_s if self.detected_at_s >= self.onset_s else None

    @property
    def false_alarm(self) -> bool:
        if self.detected_at_s is None:
            return False
        return self.onset_s is None or self.detected_at_s < self.onset_s

    @property
    def identified(self) -> bool:
        return self.motor is not None and self.diagnosed_motor == self.motor

    @property
    def ident_error(self) -> float | None:
        if not self.identified or self.loss is None or self.loss_estimate is None:
            return None
        return abs(self.loss_estimate - self.loss)


def _num(s: str | None) -> float | None:
    return float(s) if s not in (None, "") else None


def flight(r: Row) -> Flight:
    faults = json.loads(r.get("fault_true") or "[]")
    first = faults[0] if faults else None
    motor = int(first["motor"]) if first else None
    sat = _num(r.get(f"saturated_after_tr_s_{motor}")) if motor else None
    diag = _num(r.get("diagnosed_motor"))
    return Flight(
        mode=r["mode"],
        ok=r["status"] == "ok",
        hover_possible=r.get("hover_possible") != "False",
        motor=motor,
        loss=float(first["loss"]) if first else None,
        onset_s=float(first["at_s"]) if first else None,
        detected_at_s=_num(r.get("detected_at_s")),
        diagnosed_motor=int(diag) if diag is not None else None,
        loss_estimate=_num(r.get("loss_estimate")),
        goal_reached=r.get("goal_reached") == "True",
        crashed=r.get("crashed") == "True",
        mission_time_s=_num(r.get("mission_time_s")),
        saturated_after_tr_s=sat or 0.0,
    )


def _median(values: list[float]) -> str:
    return f"{statistics.median(values):.3f}" if values else "-"


def summary_table(rows: list[Row]) -> str:
    """Per mode: runs, failures, goals, crashes, detection, isolation, identification,
    false alarms, saturation of the damaged motor after t_r, mission time."""
    by_mode: dict[str, list[Flight]] = defaultdict(list)
    failed: dict[str, int] = defaultdict(int)
    for r in rows:
        if r["status"] == "ok":
            by_mode[r["mode"]].append(flight(r))
        else:
            failed[r["mode"]] += 1
    head = (
        "| mode | runs | failed | goal reached | crashed | detected | right motor "
        "| detection delay s (median) | \\|ŵ−w\\| (median) | false alarms "
        "| damaged motor saturated after t_r | saturated s after t_r (sum) "
        "| mission s (median) |"
    )
    lines = [head, "|" + " --- |" * 13]
    for mode in sorted(set(by_mode) | set(failed), key=mode_order):
        fs = by_mode.get(mode, [])
        faulty = [f for f in fs if f.motor is not None]
        lines.append(
            f"| {mode} | {len(fs) + failed[mode]} | {failed[mode]} "
            f"| {sum(f.goal_reached for f in fs)} | {sum(f.crashed for f in fs)} "
            f"| {sum(f.delay_s is not None for f in faulty)}/{len(faulty)} "
            f"| {sum(f.identified for f in faulty)}/{len(faulty)} "
            f"| {_median([d for f in faulty if (d := f.delay_s) is not None])} "
            f"| {_median([e for f in faulty if (e := f.ident_error) is not None])} "
            f"| {sum(f.false_alarm for f in fs)} "
            f"| {sum(f.saturated_after_tr_s > 0 for f in faulty)}/{len(faulty)} "
            f"| {sum(f.saturated_after_tr_s for f in faulty):.2f} "
            f"| {_median([t for f in fs if (t := f.mission_time_s) is not None])} |"
        )
    return "\n".join(lines)


def mode_order(mode: str) -> tuple[int, str]:
    return (MODES.index(mode) if mode in MODES else len(MODES), mode)


def grid(rows: list[Row]) -> str | None:
    """Per mode, onset by (motor, loss): ``.`` the damaged motor never at its limit after
    t_r, ``s`` at its limit but the goal reached, ``X`` goal missed, ``-`` hover
    impossible, ``!`` the run failed. None unless the campaign sweeps the three fault
    axes with one run per cell (no other axis but the mode)."""
    if not rows or not all(a in rows[0] for a in GRID_AXES):
        return None
    cells: dict[tuple[str, ...], str] = {}
    for r in rows:
        key = (r["mode"], *(r[a] for a in GRID_AXES))
        if key in cells:
            return None  # several runs per cell (seeds, other axes): the table says it all
        if r["status"] != "ok":
            cells[key] = "!"
        elif r.get("hover_possible") == "False":
            cells[key] = "-"
        else:
            f = flight(r)
            cells[key] = "." if f.saturated_after_tr_s == 0 else "s" if f.goal_reached else "X"
    onsets, motors, losses = (
        sorted({r[a] for r in rows}, key=float) for a in GRID_AXES
    )  # fmt: skip
    out = [f"cells: motor {' '.join(motors)}, each for loss {' '.join(losses)}"]
    for mode in sorted({r["mode"] for r in rows}, key=mode_order):
        out.append(mode)
        for at in onsets:
            line = " ".join(
                "".join(cells.get((mode, at, m, w), " ") for w in losses) for m in motors
            )
            out.append(f"  onset {float(at):6.3f} s  {line}")
    return "\n".join(out)


def markdown(
    name: str,
    rows: list[Row],
    hover_limit: float | None,
    plan_limit: float | None = None,
    base: Path | None = None,
) -> str:
    """``summary.md``: the table, the limits of the vehicle, and the per-case grid."""
    on = f" on `{base}`" if base is not None else ""
    parts = [f"# Campaign {name}", "", f"{len(rows)} runs{on}.", "", summary_table(rows), ""]
    if hover_limit is not None:
        parts += [
            f"Hover is impossible once one motor loses more than w = {hover_limit:.3f} of its "
            "effectiveness on this vehicle (its whole range is less than hover needs).",
            "",
        ]
    if plan_limit is not None and hover_limit is not None and plan_limit < hover_limit:
        parts += [
            f"Beyond w = {plan_limit:.3f} the post-fault bounds (30) with the mission's rho "
            "leave the damaged motor less than hover needs: ftc+replan then plans with "
            "rho = 1 on that motor's bound.",
            "",
        ]
    g = grid(rows)
    if g is not None:
        parts += ["```", g, "```", ""]
    return "\n".join(parts)
