"""``qball-ftc report``: the paper's Figs. 4-8 from a log alone, as PNG, and its summary."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from companion import scenario as scenario_mod
from companion.errors import ConfigError
from companion.log.reader import message_counts, messages_as_written, metadata
from companion.log.series import SERIES_TOPICS, FigureSeries, load_figure_series

FIGURE_DPI = 90
# Fixed margins (what tight_layout chose, with room for wider tick labels and the two-line
# title): tight_layout measured every label by drawing the figure once more, a third of
# the report's time for a short flight.
LAYOUT = {"left": 0.11, "right": 0.983, "bottom": 0.045, "top": 0.935, "hspace": 0.21}
PANELS = ("Height", "Pitch", "Position north", "Motor PWM", "Loss of effectiveness")
# The decisions drawn as vertical marks: their colour and their words in the title's key
# (which lists the marks a figure has, the fault's onset first, in this order).
MARKS = {
    "fault_detected": ("tab:orange", "orange: detected"),
    "fault_diagnosed": ("tab:red", "red dotted: diagnosed"),
    "recover": ("tab:brown", "brown: level first"),
    "replan": ("tab:purple", "purple: re-plan"),
    "crash": ("k", "black: crash, motors cut"),
}
FAULT_KEY = "red dashed: fault"


def _series(log: Path) -> dict[str, Any]:
    """The figure's series, in bounded memory however long the flight
    (:mod:`companion.log.series`); a damaged message is one line, not a traceback."""
    series = FigureSeries(message_counts(log))
    try:
        for m in messages_as_written(log, SERIES_TOPICS):
            series.add(m.topic, m.json())
    except (ValueError, KeyError, TypeError, IndexError) as exc:
        raise ConfigError(
            f"{log}: a message that is not the log's own ({type(exc).__name__}: {exc}); "
            "the log is damaged"
        ) from None
    return series.arrays()


def import_pyplot() -> Any:
    """pyplot on the Agg backend (0.4 s to import: ``run`` starts it beside the flight)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def report(
    log: str | Path, out_dir: str | Path, series: str | Path | None = None
) -> dict[str, Any]:
    """Draw the figure and write the summary; returns what was written, the title's key to
    the vertical marks and, per panel, each drawn line's label, number of points and range
    (what the figure shows). ``series``: what the log's writer saved of the figure's
    series (:class:`companion.log.series.FigureTap`), the same as reading the log back;
    where there is none, the log is read."""
    plt = import_pyplot()

    log, out = Path(log), Path(out_dir)
    meta = metadata(log)  # the whole log is read before anything is written
    scenario = tomllib.loads(meta.get("scenario", {}).get("toml", "") or "")
    saved = None if series is None else load_figure_series(series)
    s = saved if saved is not None else _series(log)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"--out {out}: cannot create ({exc.strerror})") from None
    fig, axes = plt.subplots(len(PANELS), 1, figsize=(9, 13), sharex=True)
    _draw_state(axes[:3], s, _theta_bound_deg(scenario))
    _draw_pwm(axes[3], s["ctrl"], scenario_mod.parse(scenario).model.pwm_max_norm)
    _draw_loss(axes[4], s["fdd"], s["truth"])
    key = _mark_events(axes, s)
    mode = meta.get("versions", {}).get("mode", "?")
    fig.suptitle(f"{scenario.get('name', log.stem)} - {mode}\n{key}", fontsize=10)
    fig.subplots_adjust(**LAYOUT)
    png = out / f"{log.stem}.png"
    fig.savefig(png, dpi=FIGURE_DPI)
    drawn = {title: _lines(ax) for ax, title in zip(axes, PANELS, strict=True)}
    plt.close(fig)
    summary = json.loads(meta.get("summary", {}).get("json", "null") or "null")
    summary_path = out / f"{log.stem}.summary.json"
    summary_path.write_text(json.dumps(summary, indent=2) + "\n")
    return {
        "png": str(png),
        "summary": str(summary_path),
        "panels": drawn,
        "key": key,
        "steps": s["steps"],
        "finite": s["finite"],
    }


def _theta_bound_deg(scenario: dict[str, Any]) -> float:
    """The pitch bound the mission planned to, rho * theta_max (SPEC 7.2 defaults)."""
    mission = scenario.get("mission", {})
    return float(mission.get("theta_max_deg", 15.0)) * float(mission.get("rho", 1.0))


def _draw_state(axes: Any, s: dict[str, Any], theta_max_deg: float) -> None:
    """Height, pitch (and yaw) and north position against the reference (the paper's
    Figs. 4-6)."""
    st, rf = s["state"], s["ref"]
    ax = axes[0]
    ax.plot(st[:, 0], -st[:, 3], label="height")
    ax.plot(rf[:, 0], -rf[:, 3], "--", label="reference")
    ax.set_ylabel("m")
    ax = axes[1]
    ax.plot(st[:, 0], np.degrees(st[:, 4]), label="pitch")
    ax.plot(rf[:, 0], np.degrees(rf[:, 4]), "--", label="reference")
    # The yaw, which the yaw-last allocation gives up while a motor has no room (SPEC 3.5).
    ax.plot(st[:, 0], np.degrees(st[:, 5]), lw=0.8, color="tab:gray", label="yaw")
    for sign in (1, -1):
        ax.axhline(
            sign * theta_max_deg, color="k", lw=0.8, ls=":", label="bound" if sign > 0 else None
        )
    ax.set_ylabel("deg (MAVLink pitch, yaw)")
    ax = axes[2]
    ax.plot(st[:, 0], st[:, 1], label="north")
    ax.plot(rf[:, 0], rf[:, 1], "--", label="reference")
    ax.set_ylabel("m")


def _draw_pwm(ax: Any, ct: np.ndarray, pwm_max_norm: float) -> None:
    """The commanded PWM per motor and the saturation level (the paper's Figs. 5, 7, 8)."""
    for i in range(4):
        ax.plot(ct[:, 0], ct[:, 1 + i], lw=0.9, label=f"motor {i + 1}")
    ax.axhline(pwm_max_norm, color="k", lw=0.8, ls=":", label="saturation")
    ax.set_ylabel("normalised PWM")


def _draw_loss(ax: Any, fd: np.ndarray, truth: dict[int, list[tuple[float, float]]]) -> None:
    """The estimated loss per motor and, where the log has it, the true one."""
    for i in range(4):
        (line,) = ax.plot(fd[:, 0], fd[:, 1 + i], lw=0.9, label=f"ŵ{i + 1}")
        if i + 1 in truth:
            tw = np.array(truth[i + 1])
            ax.step(
                tw[:, 0],
                tw[:, 1],
                where="post",
                color=line.get_color(),
                ls="--",
                lw=0.8,
                label=f"w{i + 1} true",
            )
    ax.set_ylabel("w")
    ax.set_xlabel("simulation time [s]")


def _mark_events(axes: Any, s: dict[str, Any]) -> str:
    """Titles, the fault's onset and the companion's decisions on every panel; returns the
    key to the marks drawn ("no fault" if none)."""
    onsets = [t for series in s["truth"].values() for t, w in series if w > 1e-6][:1]
    for ax, title in zip(axes, PANELS, strict=True):
        ax.set_title(title, loc="left", fontsize=10)
        for t in onsets:
            ax.axvline(t, color="tab:red", ls="--", lw=0.8, label="_fault")
        for d in s["decisions"]:
            if d["kind"] in MARKS:
                ax.axvline(
                    d["t_s"], color=MARKS[d["kind"]][0], ls=":", lw=1.0, label=f"_{d['kind']}"
                )
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="best", ncol=3)
    kinds = {d["kind"] for d in s["decisions"]}
    key = [FAULT_KEY] * bool(onsets) + [text for k, (_, text) in MARKS.items() if k in kinds]
    return "; ".join(key) or "no fault"


def _lines(ax: Any) -> dict[str, list[float]]:
    """Each drawn line of a panel: label -> [points, min y, max y, x of the first point]
    (event marks are labelled ``_kind``; matplotlib keeps them out of the legend)."""
    drawn: dict[str, list[float]] = {}
    for line in ax.get_lines():
        x, y = np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float)
        key = line.get_label()
        while key in drawn:  # the two bound lines, several marks of one kind
            key += "'"
        drawn[key] = [float(len(y)), float(np.min(y)), float(np.max(y)), float(x[0])]
    return drawn
