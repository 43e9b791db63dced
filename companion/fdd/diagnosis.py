"""The decision rule on the estimates: detect, isolate, identify (Section 4.5).

A threshold with persistence, then a settling test (docs/FDD.md has the measured
false-alarm and detection-delay figures behind the defaults):

* **detect** when some ŵ_i stays above ``threshold`` for ``persistence_steps`` samples;
* **isolate** the motor(s) above the threshold at that moment, the largest first;
* **identify** when the isolated estimate has settled (the means of the two halves of
  the last ``settle_steps`` samples differ by less than ``settle_tol``), or
  ``max_identify_steps`` after detection at the latest; the loss is the window's mean.

After a diagnosis the rule keeps watching, with the diagnosed losses as the new
baseline: an estimate that moves more than ``threshold`` away from it for
``persistence_steps`` samples (a second motor failing, a loss that grows, a fault that
goes away) is detected, isolated and identified again the same way. A new diagnosis
carries every motor involved (the ones that moved and the ones diagnosed before), each
with its window mean; a motor identified below ``threshold / 2`` counts as healthy.
"""

from __future__ import annotations

import enum
from collections import deque
from dataclasses import dataclass

import numpy as np

MAX_LOSS = 0.95


@dataclass(frozen=True)
class DiagnosisConfig:
    threshold: float = 0.08
    persistence_steps: int = 10
    settle_steps: int = 40
    settle_tol: float = 0.01
    max_identify_steps: int = 100


class Phase(enum.Enum):
    HEALTHY = "healthy"
    DETECTED = "detected"
    DIAGNOSED = "diagnosed"


@dataclass(frozen=True)
class Diagnosis:
    t_detect_s: float
    t_diagnose_s: float
    motors: tuple[int, ...]  # 1-based, largest loss first
    losses: tuple[float, ...]

    @property
    def gamma(self) -> tuple[float, float, float, float]:
        g = [1.0, 1.0, 1.0, 1.0]
        for motor, w in zip(self.motors, self.losses, strict=True):
            g[motor - 1] = 1.0 - w
        return (g[0], g[1], g[2], g[3])


class Diagnoser:
    def __init__(self, cfg: DiagnosisConfig) -> None:
        self.cfg = cfg
        self.phase = Phase.HEALTHY
        self._above = [0, 0, 0, 0]  # consecutive samples each motor's w moved past the threshold
        self._window: deque[np.ndarray] = deque(maxlen=cfg.settle_steps)
        self._t_detect_s: float | None = None
        self.motors: tuple[int, ...] = ()  # isolated at the latest detection
        self._since_detect = 0
        self.history: list[Diagnosis] = []  # every diagnosis, oldest first
        self._baseline = np.zeros(4)  # the losses in force, per motor: what a change is from

    @property
    def diagnosis(self) -> Diagnosis | None:
        """The diagnosis in force (the latest), or None before the first."""
        return self.history[-1] if self.history else None

    @property
    def t_detect_s(self) -> float | None:
        """When the first fault was detected."""
        return self.history[0].t_detect_s if self.history else self._t_detect_s

    def configure(self, cfg: DiagnosisConfig) -> None:
        """New thresholds from now on; the settling window keeps its latest samples."""
        self.cfg = cfg
        self._window = deque(list(self._window)[-cfg.settle_steps :], maxlen=cfg.settle_steps)

    def update(self, t_s: float, w_hat: np.ndarray, trusted: bool = True) -> Phase | None:
        """Feed one estimate; returns the phase entered at this sample, else None.

        ``trusted = False`` (the estimator's model does not hold, e.g. on the ground)
        starts no new detection; an identification under way goes on.
        """
        self._window.append(np.array(w_hat, copy=True))
        if self.phase is Phase.DETECTED:
            return self._identify(t_s)
        if not trusted:
            self._above = [0, 0, 0, 0]
            return None
        # Plain floats: 4 values a sample, numpy's per-call cost would be the whole of it.
        moved = [abs(w - b) for w, b in zip(w_hat.tolist(), self._baseline.tolist(), strict=True)]
        self._above = [
            n + 1 if m > self.cfg.threshold else 0 for n, m in zip(self._above, moved, strict=True)
        ]
        if max(self._above) < self.cfg.persistence_steps:
            return None
        self.phase = Phase.DETECTED
        self._t_detect_s = t_s
        order = np.argsort(-np.array(moved))
        self.motors = tuple(int(i) + 1 for i in order if moved[i] > self.cfg.threshold)
        self._since_detect = 0
        return Phase.DETECTED

    def _identify(self, t_s: float) -> Phase | None:
        self._since_detect += 1
        window = np.array(self._window)
        idx = [m - 1 for m in self.motors]
        half = len(window) // 2
        drift = float(
            np.max(np.abs(window[half:, idx].mean(axis=0) - window[:half, idx].mean(axis=0)))
        )
        settled = len(self._window) == self.cfg.settle_steps and drift < self.cfg.settle_tol
        if not (settled or self._since_detect >= self.cfg.max_identify_steps):
            return None
        before = self.diagnosis.motors if self.diagnosis is not None else ()
        involved = self.motors + tuple(m for m in before if m not in self.motors)
        means = np.clip(window.mean(axis=0), 0.0, MAX_LOSS)
        if before:  # a change: drop motors that recovered, largest loss first
            kept = sorted(
                (m for m in involved if means[m - 1] >= self.cfg.threshold / 2),
                key=lambda m: -means[m - 1],
            )
        else:  # the first fault: the motors isolated at detection, in that order
            kept = list(self.motors)
        assert self._t_detect_s is not None
        self.history.append(
            Diagnosis(self._t_detect_s, t_s, tuple(kept), tuple(float(means[m - 1]) for m in kept))
        )
        self.phase = Phase.DIAGNOSED
        self._above = [0, 0, 0, 0]
        self._baseline = np.zeros(4)
        for motor in kept:
            self._baseline[motor - 1] = means[motor - 1]
        return Phase.DIAGNOSED
