"""FDD: cost per step against filterpy's one-call-per-sigma-point use; detection delays over
every motor, loss and onset; false alarms over many fault-free flights; the decision
rule's threshold/persistence trade-off.

Run:  OPENBLAS_NUM_THREADS=1 python bench/fdd_bench.py [--seeds N]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _inprocess import ROOT, fly
from _stats import summary

from companion.fdd.diagnosis import Diagnoser, DiagnosisConfig, Phase
from companion.fdd.ukf import FaultEstimator, UkfConfig
from companion.model import ModelParams
from sitl.faults import ScheduledFault

PAPER = ROOT / "scenarios" / "paper-fig8.toml"


def recorded_flight(seed: int, faults: tuple[ScheduledFault, ...], duration_s: float):
    """States and sent PWM of a passive flight (the FDD never changes a passive flight)."""
    xs, us, ws = [], [], []
    fly(
        PAPER,
        "passive",
        seed,
        faults,
        duration_s,
        on_step=lambda out, x, t: (
            xs.append(x),
            us.append(out.pwm_norm),
            ws.append((t, out.estimate.w_hat)),
        ),
    )
    return xs, us, ws


def cost_samples(rounds: int = 3) -> tuple[dict[bool, list[float]], float]:
    """Per-step times of the vectorised (True) and the plain filterpy (False) estimator on
    one recorded flight, flown ``rounds`` times by a fresh pair, the two stepped in turn
    on each sample (side by side: a busy moment slows both), and the largest difference
    of their estimates."""
    xs, us, _ = recorded_flight(1, (ScheduledFault(2, 0.3, 6.0),), 12.0)
    p = ModelParams()
    times: dict[bool, list[float]] = {True: [], False: []}
    diff = 0.0
    for _ in range(rounds):
        pair = {v: FaultEstimator(p, UkfConfig(), vectorized=v) for v in (True, False)}
        for x, u in zip(xs, us, strict=True):
            w = {}
            for vectorized, est in pair.items():
                t0 = time.perf_counter_ns()
                e = est.step(x)
                est.commanded(u)
                times[vectorized].append((time.perf_counter_ns() - t0) / 1000.0)
                w[vectorized] = e.w_hat
            diff = max(diff, float(np.max(np.abs(w[True] - w[False]))))
    return times, diff


def cost() -> None:
    times, diff = cost_samples()
    print("FDD step, sigma points vectorised:        ", summary(times[True]))
    print("FDD step, filterpy one call per sigma pt: ", summary(times[False]))
    ratio = statistics.median(times[False]) / statistics.median(times[True])
    print(f"  ratio of medians {ratio:.1f}x; largest estimate difference {diff:.2e}")


def delays() -> None:
    print("detection delay / diagnosis delay [s] and |loss error| (passive flights, seed 1)")
    print("motor  loss  onset   detect  diagnose  |w err|")
    worst = 0.0
    for motor in (1, 2, 3, 4):
        for loss in (0.15, 0.3, 0.4):
            for onset, at in (("hover", 3.0), ("move", 6.0)):
                core = fly(PAPER, "passive", 1, (ScheduledFault(motor, loss, at),), at + 2.5)
                d = core.diagnoser.diagnosis
                if d is None:
                    print(f"  {motor}    {loss:.2f}  {onset:<6}  none")
                    continue
                worst = max(worst, d.t_detect_s - at)
                ok = "" if d.motors[0] == motor else f"  WRONG motor {d.motors[0]}"
                print(
                    f"  {motor}    {loss:.2f}  {onset:<6}  {d.t_detect_s - at:6.3f}  "
                    f"{d.t_diagnose_s - at:8.3f}  {abs(d.losses[0] - loss):7.3f}{ok}"
                )
    print(f"  worst detection delay {worst:.3f} s")


def false_alarms(seeds: int) -> None:
    """Fault-free ŵ traces over many seeds; every candidate rule evaluated on them offline."""
    traces = []
    for seed in range(seeds):
        _, _, ws = recorded_flight(100 + seed, (), 40.0)
        traces.append(ws)
    faulty = [recorded_flight(7, (ScheduledFault(m, 0.15, 6.0),), 8.5)[2] for m in (1, 2, 3, 4)]
    seconds = sum(len(t) for t in traces) * 0.005
    print(
        f"false alarms over {seeds} fault-free flights of 40 s (hover, the paper move, hold): "
        f"{seconds:.0f} flight-seconds"
    )
    print("threshold persistence  alarms  max w_hat  mean delay 15% loss [s]")
    for thr in (0.03, 0.05, 0.08, 0.12):
        for pers in (1, 5, 10, 20):
            cfg = DiagnosisConfig(threshold=thr, persistence_steps=pers)
            alarms = sum(_first_detection(t, cfg) is not None for t in traces)
            dets = [_first_detection(t, cfg) for t in faulty]
            mean = (
                statistics.mean(d - 6.0 for d in dets if d is not None)
                if all(dets)
                else float("nan")
            )
            peak = max(float(np.max(w)) for tr in traces for _, w in tr)
            mark = "  <- default" if cfg == DiagnosisConfig() else ""
            print(f"  {thr:.2f}      {pers:3d}      {alarms:4d}     {peak:.4f}    {mean:.3f}{mark}")


def _first_detection(trace: list[tuple[float, np.ndarray]], cfg: DiagnosisConfig) -> float | None:
    d = Diagnoser(cfg)
    for t, w in trace:
        if d.update(t, w) is Phase.DETECTED:
            return t
    return None


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=50)
    args = ap.parse_args()
    cost()
    delays()
    false_alarms(args.seeds)
