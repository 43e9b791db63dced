"""``DIR/campaign.png``: a campaign at a glance, six panels from the result rows.

Top: the FDD (detection delay and identification error against the loss, per motor;
false alarms and wrong isolations per mode). Bottom: the FTC (goal reached and crashes
per mode; the damaged motor's time at its limit after t_r per mode; the mission time of
``ftc+replan`` against ``ftc`` for the same case).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only; never a window
import matplotlib.pyplot as plt
from matplotlib.axes import Axes

from companion.flights.campaign import MODE_AXIS
from companion.flights.campaign_report import Flight, flight, mode_order
from companion.flights.results import Row

MOTOR_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red")


def plot(
    rows: list[Row], axes: tuple[str, ...], path: Path, hover_limit: float | None = None
) -> Path:
    """Draw the six panels to ``path``; ``hover_limit`` (the loss beyond which the vehicle
    cannot hover) is marked on the panels against the loss."""
    ok = [r for r in rows if r["status"] == "ok"]
    flights = [flight(r) for r in ok]
    modes = sorted({f.mode for f in flights}, key=mode_order)
    fig, ax = plt.subplots(2, 3, figsize=(15, 8.5), constrained_layout=True)
    faulty = [f for f in flights if f.motor is not None and f.mode != "nominal"]
    _per_motor(ax[0][0], faulty, "delay_s", "detection delay [s]", hover_limit)
    _per_motor(ax[0][1], faulty, "ident_error", "identification error |ŵ − w|", hover_limit)
    _false_alarms(ax[0][2], flights, modes)
    _goals(ax[1][0], faulty, modes, hover_limit)
    _saturation(ax[1][1], flights, modes)
    _mission_pairs(ax[1][2], ok, axes)
    fig.suptitle(f"{len(rows)} runs ({len(rows) - len(ok)} failed)")
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def _legend(ax: Axes) -> None:
    if ax.get_legend_handles_labels()[0]:  # nothing drawn (every run failed): no legend
        ax.legend(fontsize=8)


def _hover_limit(ax: Axes, hover_limit: float | None) -> None:
    if hover_limit is not None:
        ax.axvline(hover_limit, color="grey", ls=":", lw=1.2, label="hover impossible beyond")


def _per_motor(
    ax: Axes, flights: list[Flight], attr: str, label: str, hover_limit: float | None
) -> None:
    for m in range(1, 5):
        pts = [
            (f.loss, v)
            for f in flights
            if f.motor == m and f.loss is not None and (v := getattr(f, attr)) is not None
        ]
        if pts:
            x = [p[0] + 0.004 * (m - 2.5) for p in pts]  # side by side, not on top
            ax.plot(x, [p[1] for p in pts], "o", ms=4, alpha=0.7, color=MOTOR_COLOURS[m - 1],
                    label=f"motor {m}")  # fmt: skip
    _hover_limit(ax, hover_limit)
    ax.set_xlabel("loss of effectiveness w")
    ax.set_ylabel(label)
    ax.set_title(f"{label} (runs with a fault, every mode)", fontsize=9)
    ax.grid(alpha=0.3)
    _legend(ax)


def _bars(ax: Axes, modes: list[str], series: dict[str, list[int]], ylabel: str) -> None:
    """Grouped bars, each with its count on top (zero is a result too)."""
    width = 0.8 / max(len(series), 1)
    for k, (name, values) in enumerate(series.items()):
        x = [i + (k - (len(series) - 1) / 2) * width for i in range(len(modes))]
        bars = ax.bar(x, values, width, label=name)
        ax.bar_label(bars, fontsize=8)
    ax.set_ylim(0, max([1, *(v for vs in series.values() for v in vs)]) * 1.15)
    ax.set_xticks(range(len(modes)), modes)
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3, axis="y")
    _legend(ax)


def _false_alarms(ax: Axes, flights: list[Flight], modes: list[str]) -> None:
    per = {m: [f for f in flights if f.mode == m] for m in modes}
    _bars(ax, modes, {
        "false alarms": [sum(f.false_alarm for f in per[m]) for m in modes],
        "wrong motor isolated": [
            sum(f.motor is not None and f.diagnosed_motor not in (None, f.motor) for f in per[m])
            for m in modes
        ],
        "fault never detected": [
            sum(f.motor is not None and f.delay_s is None for f in per[m]) for m in modes
        ],
    }, "runs")  # fmt: skip
    ax.set_title("FDD: false alarms, wrong isolations, misses", fontsize=9)


def _goals(ax: Axes, flights: list[Flight], modes: list[str], hover_limit: float | None) -> None:
    """Share of the runs with a fault that reach the goal (solid) and crash (dashed), by
    loss, per mode: where the method stops working."""
    for k, mode in enumerate(modes):
        mine = [f for f in flights if f.mode == mode and f.loss is not None]
        losses = sorted({f.loss for f in mine if f.loss is not None})
        at = [[f for f in mine if f.loss == w] for w in losses]
        colour = f"C{k}"
        ax.plot(losses, [sum(f.goal_reached for f in g) / len(g) for g in at], "o-",
                color=colour, label=f"{mode}: goal reached")  # fmt: skip
        ax.plot(losses, [sum(f.crashed for f in g) / len(g) for g in at], "x--",
                color=colour, label=f"{mode}: crashed")  # fmt: skip
    _hover_limit(ax, hover_limit)
    ax.set_ylim(-0.03, 1.03)
    ax.set_xlabel("loss of effectiveness w")
    ax.set_ylabel("share of the runs")
    ax.set_title("goal reached and crashes against the loss, per mode", fontsize=9)
    ax.grid(alpha=0.3)
    _legend(ax)


def _saturation(ax: Axes, flights: list[Flight], modes: list[str]) -> None:
    data = [[f.saturated_after_tr_s for f in flights if f.mode == m and f.motor] for m in modes]
    shown = [(m, d) for m, d in zip(modes, data, strict=True) if d]
    if shown:
        labels = [f"{m}\n{sum(v > 0 for v in d)}/{len(d)} saturate" for m, d in shown]
        ax.boxplot([d for _, d in shown], tick_labels=labels, showfliers=True)
    ax.set_ylabel("damaged motor at its limit after t_r [s]")
    ax.set_title("time saturated after the compensation took over (runs with a fault)",
                 fontsize=9)  # fmt: skip
    ax.grid(alpha=0.3, axis="y")


def _mission_pairs(ax: Axes, rows: list[Row], axes: tuple[str, ...]) -> None:
    """``ftc+replan`` against ``ftc`` on the same case (every axis but the mode equal)."""
    others = [a for a in axes if a != MODE_AXIS]
    by_case: dict[tuple[str, ...], dict[str, Flight]] = {}
    for r in rows:
        by_case.setdefault(tuple(r.get(a, "") for a in others), {})[r["mode"]] = flight(r)
    pairs = [c for c in by_case.values() if "ftc" in c and "ftc+replan" in c]
    both = [(c["ftc"].mission_time_s, c["ftc+replan"].mission_time_s) for c in pairs]
    shown = [(a, b) for a, b in both if a is not None and b is not None]
    if shown:
        ax.plot([a for a, _ in shown], [b for _, b in shown], "o", ms=4, alpha=0.7)
        lo = min(min(p) for p in shown)
        hi = max(max(p) for p in shown)
        ax.plot([lo, hi], [lo, hi], "k--", lw=0.8, label="equal")
        _legend(ax)
    only_ftc = sum(a is not None and b is None for a, b in both)
    only_rep = sum(a is None and b is not None for a, b in both)
    ax.set_xlabel("mission time, ftc [s]")
    ax.set_ylabel("mission time, ftc+replan [s]")
    ax.set_title(f"{len(pairs)} cases: goal only with ftc {only_ftc}, only with "
                 f"ftc+replan {only_rep}", fontsize=9)  # fmt: skip
    ax.grid(alpha=0.3)
