"""The decision rule on the estimates: detect, isolate, identify (Section 4.5).

A threshold with persistence, then a settling test (docs/FDD.md has the measured
false-alarm and detection-delay figures behind the defaults):

* **detect** when some ŵ_i stays above ``threshold`` for ``persistence_steps`` samples;
* **isolate** the motor(s) above the threshold at that moment, the largest first;
* **identify** when the isolated estimate has settled (the means of the two halves of
  the last ``settle_steps`` samples differ by less than ``settle_tol``), or
  ``max_identify_steps`` after detection at the latest; the loss is the window's mean.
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
        self._above = np.zeros(4, dtype=int)
        self._window: deque[np.ndarray] = deque(maxlen=cfg.settle_steps)
        self.t_detect_s: float | None = None
        self.motors: tuple[int, ...] = ()
        self._since_detect = 0
        self.diagnosis: Diagnosis | None = None

    def update(self, t_s: float, w_hat: np.ndarray) -> Phase | None:
        """Feed one estimate; returns the new phase when it changes, else None."""
        self._window.append(np.array(w_hat, copy=True))
        self._above = np.where(w_hat > self.cfg.threshold, self._above + 1, 0)
        if self.phase is Phase.HEALTHY:
            if np.any(self._above >= self.cfg.persistence_steps):
                self.phase = Phase.DETECTED
                self.t_detect_s = t_s
                order = np.argsort(-w_hat)
                self.motors = tuple(int(i) + 1 for i in order if w_hat[i] > self.cfg.threshold)
                self._since_detect = 0
                return Phase.DETECTED
            return None
        if self.phase is Phase.DETECTED:
            self._since_detect += 1
            window = np.array(self._window)
            idx = [m - 1 for m in self.motors]
            half = len(window) // 2
            drift = float(
                np.max(np.abs(window[half:, idx].mean(axis=0) - window[:half, idx].mean(axis=0)))
            )
            settled = len(self._window) == self.cfg.settle_steps and drift < self.cfg.settle_tol
            if settled or self._since_detect >= self.cfg.max_identify_steps:
                losses = np.clip(window[:, idx].mean(axis=0), 0.0, MAX_LOSS)
                assert self.t_detect_s is not None
                self.diagnosis = Diagnosis(
                    self.t_detect_s, t_s, self.motors, tuple(float(w) for w in losses)
                )
                self.phase = Phase.DIAGNOSED
                return Phase.DIAGNOSED
        return None
