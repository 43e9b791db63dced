"""Re-planning sweep (issue 9): fault onset across the move x motor x loss, two vehicles,
``ftc`` against ``ftc+replan``, in-process flights (plant and companion cores, no wire).

Per mode and vehicle: flights that reach the goal, flights whose damaged motor saturates
after t_r + 0.2 s, the saturated time after t_r, the mission time; and how often the
re-plan was made directly from the measured state. Cases where the damaged motor cannot
hold hover (``gamma u_max <= mg/4K``) are counted apart.

Run:  OPENBLAS_NUM_THREADS=1 python bench/replan_sweep.py [--out docs/img] [--workers 2]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from math import radians
from multiprocessing import Pool
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _inprocess import fly

from companion.model import ModelParams
from companion.planning.planner import plan_rest_to_rest
from companion.planning.quadrotor import Limits
from companion.state import IPS, IZ, POSITION
from sitl.faults import ScheduledFault

VEHICLES = {  # name: (mass, theta_max, rho)
    "1.4 kg, 30 deg, rho 0.9": (1.4, 30.0, 0.9),
    "1.6 kg, 15 deg, rho 1.0": (1.6, 15.0, 1.0),
}
ONSETS = ("hover", 0.0, 0.25, 0.5, 0.75)  # hover: 1 s before the move; else share of t_f
MOTORS = (1, 2, 3, 4)
LOSSES = (0.2, 0.3, 0.4)
# (label, mode, [companion] allocation): the third isolates what the allocation does
VARIANTS = (
    ("ftc", "ftc", None),
    ("ftc+replan", "ftc+replan", None),
    ("ftc+replan, paper allocation", "ftc+replan", "paper"),
)
MODES = tuple(v[0] for v in VARIANTS)
SHIFT_TOL = 1e-6  # a yaw shift smaller than this (effective PWM) is not counted as given up
START_AT_S, DURATION_S = 5.0, 20.0
START, GOAL = (0.0, 0.0, -0.5), (-1.5, 0.0, -0.5)
AFTER_TR_S = 0.2
GOAL_TOL_M = 0.05
PWM_LIMIT = 0.05 - 1e-9  # at the limit counts as saturated, clipped or not
GROUND_M = 0.02  # below this the vehicle touches the ground (the core's GROUND_CONTACT_M)


def scenario_text(
    mass: float,
    theta: float,
    rho: float,
    reserve: float | None,
    allocation: str | None = None,
    yaw_share: float | None = None,
) -> str:
    """The sweep's scenario; ``reserve``, ``allocation`` and ``yaw_share`` set
    ``[companion] pwm_reserve``, ``allocation`` and ``yaw_shift_share`` (None: defaults)."""
    companion = "[companion]\n"
    if reserve is not None:
        companion += f"pwm_reserve = {reserve}\n"
    if allocation is not None:
        companion += f'allocation = "{allocation}"\n'
    if yaw_share is not None:
        companion += f"yaw_shift_share = {yaw_share}\n"
    return (
        f"""name = "sweep"
duration_s = {DURATION_S}
seed = 1
[vehicle]
mass_kg = {mass}
[mission]
start_ned_m = {list(START)}
goal_ned_m = {list(GOAL)}
start_at_s = {START_AT_S}
theta_max_deg = {theta}
phi_max_deg = {theta}
rho = {rho}
"""
        + companion
    )


def nominal_tf(mass: float, theta: float, rho: float) -> float:
    p = ModelParams(mass_kg=mass)
    lim = Limits(radians(theta), radians(theta), rho)
    start, goal = np.array([0.0, 0.0, 0.5]), np.array([-1.5, 0.0, 0.5])
    return plan_rest_to_rest(p, start, goal, lim).certificate.t_f_s


def one(case: tuple[str, str, Any, int, float, float | None, float | None]) -> dict[str, Any]:
    vehicle, label, onset, motor, loss, reserve, yaw_share = case
    _, mode, allocation = next(v for v in VARIANTS if v[0] == label)
    mass, theta, rho = VEHICLES[vehicle]
    t_f = nominal_tf(mass, theta, rho)
    at_s = START_AT_S - 1.0 if onset == "hover" else START_AT_S + float(onset) * t_f
    with tempfile.NamedTemporaryFile("w", suffix=".toml", delete=False) as fh:
        fh.write(scenario_text(mass, theta, rho, reserve, allocation, yaw_share))
    goal = np.array([GOAL[0], -GOAL[1], -GOAL[2]])
    sat_after = 0.0
    upper_after = 0.0
    yaw_given_up = 0.0
    thrust_given_up = 0.0
    on_ground = 0.0
    yaw_peak = 0.0
    last_far = 0.0
    final: list[float] = []
    t_r: list[float] = []
    replans: list[str] = []

    def on_step(out: Any, x: np.ndarray, t: float) -> None:
        nonlocal sat_after, upper_after, yaw_given_up, thrust_given_up, on_ground, yaw_peak
        nonlocal last_far
        kinds = ("replan", "continue", "recover")
        replans.extend(e.text for e in out.events if e.kind.value in kinds)
        if out.gamma_hat is not None and not t_r:
            t_r.append(t)
        at_limit = out.saturated[motor - 1] or out.pwm_norm[motor - 1] >= PWM_LIMIT
        if t_r and t >= t_r[0] + AFTER_TR_S:
            sat_after += 0.005 * at_limit
            upper_after += 0.005 * (out.pwm_norm[motor - 1] >= PWM_LIMIT)
            yaw_given_up += 0.005 * (abs(out.yaw_shift) > SHIFT_TOL)
            thrust_given_up += 0.005 * (out.thrust_shift > 0.0)
        if t_r:
            yaw_peak = max(yaw_peak, abs(float(np.degrees(x[IPS]))))
            on_ground += 0.005 * (x[IZ] < GROUND_M)
        err = float(np.linalg.norm(x[POSITION] - goal))
        if err > GOAL_TOL_M:
            last_far = t
        if t >= DURATION_S - 0.25:
            final.append(err)

    fly(Path(fh.name), mode, 1, (ScheduledFault(motor, loss, at_s),), on_step=on_step)
    Path(fh.name).unlink()
    reached = bool(final) and float(np.mean(final)) <= GOAL_TOL_M and last_far < DURATION_S - 1.0
    hover_ok = (1.0 - loss) * 0.05 > ModelParams(mass_kg=mass).hover_pwm_norm
    return {
        "vehicle": vehicle,
        "mode": label,
        "onset": onset,
        "motor": motor,
        "loss": loss,
        "hover_possible": hover_ok,
        "t_r_s": t_r[0] if t_r else None,
        "saturated_after_tr_s": sat_after,
        "at_upper_limit_after_tr_s": upper_after,
        "yaw_given_up_after_tr_s": yaw_given_up,
        "thrust_given_up_after_tr_s": thrust_given_up,
        "yaw_peak_after_tr_deg": yaw_peak,
        "on_ground_after_tr_s": on_ground,
        "goal_reached": reached,
        "mission_time_s": last_far - START_AT_S if reached else None,
        "decisions": replans,
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--json", type=Path, default=None, help="write every flight's record")
    ap.add_argument("--from-json", type=Path, default=None, help="tabulate a earlier run's records")
    ap.add_argument("--plot", type=Path, default=None, help="draw the per-case grid (PNG)")
    ap.add_argument("--pwm-reserve", type=float, default=None, help="override the default")
    ap.add_argument("--yaw-shift-share", type=float, default=None, help="override the default")
    args = ap.parse_args()
    if args.from_json:
        rows = json.loads(args.from_json.read_text())
    else:
        cases = [
            (v, m, o, mo, lo, args.pwm_reserve, args.yaw_shift_share)
            for v in VEHICLES
            for m in MODES
            for o in ONSETS
            for mo in MOTORS
            for lo in LOSSES
        ]
        with Pool(args.workers) as pool:
            rows = pool.map(one, cases, chunksize=1)
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1) + "\n")
    print(table(rows))
    print()
    print(grid(rows))
    if args.plot:
        plot(rows, args.plot)
    return 0


def _find(rows: list[dict[str, Any]], **key: object) -> dict[str, Any]:
    return next(r for r in rows if all(r[k] == v for k, v in key.items()))


def grid(rows: list[dict[str, Any]]) -> str:
    """Per case: ``.`` goal reached and no saturation after t_r + 0.2 s, ``s`` saturated
    but goal reached, ``x`` goal missed without saturating, ``X`` goal missed and
    saturated, ``-`` the damaged motor cannot hold hover; and where ftc+replan
    is worse than ftc (more saturated time after t_r + 0.2 s, or a goal ftc reached)."""
    out = ["per case (motors 1-4, each: loss 0.2 0.3 0.4)"]
    worse = []
    for v in VEHICLES:
        for m in MODES:
            out.append(f"{v}  {m}")
            for o in ONSETS:
                cells = []
                for mo in MOTORS:
                    cell = ""
                    for lo in LOSSES:
                        r = _find(rows, vehicle=v, mode=m, onset=o, motor=mo, loss=lo)
                        sat = r["saturated_after_tr_s"] > 0.0
                        if not r["hover_possible"]:
                            cell += "-"
                        elif r["goal_reached"]:
                            cell += "s" if sat else "."
                        else:
                            cell += "X" if sat else "x"
                        if m == "ftc+replan" and r["hover_possible"]:
                            f = _find(rows, vehicle=v, mode="ftc", onset=o, motor=mo, loss=lo)
                            more = r["saturated_after_tr_s"] > f["saturated_after_tr_s"] + 0.01
                            if more or (f["goal_reached"] and not r["goal_reached"]):
                                worse.append(f"{v}, onset {o}, motor {mo}, loss {lo}")
                    cells.append(cell)
                out.append(f"  onset {o!s:<6} " + " ".join(cells))
    out.append(f"ftc+replan worse than ftc in {len(worse)} flights:")
    out.extend(f"  {w}" for w in worse)
    return "\n".join(out)


def plot(rows: list[dict[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(
        len(VEHICLES), len(MODES), figsize=(16, 6.5), constrained_layout=True, squeeze=False
    )
    for i, v in enumerate(VEHICLES):
        for j, m in enumerate(MODES):
            ax = axes[i][j]
            img = np.full((len(ONSETS), len(MOTORS) * len(LOSSES)), np.nan)
            for a, o in enumerate(ONSETS):
                for b, (mo, lo) in enumerate((mo, lo) for mo in MOTORS for lo in LOSSES):
                    r = _find(rows, vehicle=v, mode=m, onset=o, motor=mo, loss=lo)
                    if r["hover_possible"]:
                        img[a, b] = r["saturated_after_tr_s"]
            im = ax.imshow(img, cmap="magma_r", vmin=0.0, vmax=1.0, aspect="auto")
            ax.set_title(f"{v} - {m}", fontsize=9)
            ax.set_yticks(range(len(ONSETS)), [f"onset {o}" for o in ONSETS], fontsize=8)
            ax.set_xticks(
                range(len(MOTORS) * len(LOSSES)),
                [f"m{mo}\n{lo:.1f}" for mo in MOTORS for lo in LOSSES],
                fontsize=7,
            )
    fig.colorbar(
        im, ax=axes, label="damaged motor at its limit after t_r + 0.2 s [s] (white: cannot hover)"
    )
    fig.savefig(path, dpi=110)


def table(rows: list[dict[str, Any]]) -> str:
    lines = [
        f"{'vehicle':<24} {'mode':<28} {'flights':>7} {'goal':>5} {'sat>tr+0.2':>10} "
        f"{'of them at 2000 us':>18} "
        f"{'sat s (sum)':>11} {'mission s (median)':>18} {'direct':>6} {'paper':>5} "
        f"{'yaw given up s':>14} {'yaw peak deg (med/max)':>22} {'thrust given up s':>17} "
        f"{'levelled':>8} {'on the ground':>13}"
    ]
    for v in VEHICLES:
        for m in MODES:
            sel = [r for r in rows if r["vehicle"] == v and r["mode"] == m and r["hover_possible"]]
            sat = [r for r in sel if r["saturated_after_tr_s"] > 0.0]
            goal = [r for r in sel if r["goal_reached"]]
            times = [r["mission_time_s"] for r in goal]
            direct = sum("(direct)" in s for r in sel for s in r["decisions"])
            paper = sum("(paper)" in s for r in sel for s in r["decisions"])
            yaw = [r["yaw_peak_after_tr_deg"] for r in sel]
            lines.append(
                f"{v:<24} {m:<28} {len(sel):>7} {len(goal):>5} {len(sat):>10} "
                f"{sum(r.get('at_upper_limit_after_tr_s', 0.0) > 0.0 for r in sel):>18} "
                f"{sum(r['saturated_after_tr_s'] for r in sel):>11.2f} "
                f"{float(np.median(times)) if times else float('nan'):>18.2f} "
                f"{direct:>6} {paper:>5} "
                f"{sum(r['yaw_given_up_after_tr_s'] for r in sel):>14.2f} "
                f"{float(np.median(yaw)):>14.1f} / {max(yaw):>5.1f} "
                f"{sum(r.get('thrust_given_up_after_tr_s', 0.0) for r in sel):>17.2f} "
                f"{sum(any(s.startswith('recover') for s in r['decisions']) for r in sel):>8} "
                f"{sum(r.get('on_ground_after_tr_s', 0.0) > 0.0 for r in sel):>13}"
            )
    return "\n".join(lines)


if __name__ == "__main__":
    raise SystemExit(main())
