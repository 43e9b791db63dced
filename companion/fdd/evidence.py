"""When the estimates are evidence: samples on a poor link are not (issue 11).

The UKF's one-step model (52) predicts the next sample from this one, one control period
ahead. On a lossy or late link some periods bring no sample, and a residual computed
across a gap would read as a weak motor. Two rules, both on the measured time stamps only:

* a sample that does not follow the previous one by one period is not an update (the
  estimator restarts its one-step model from it: :meth:`FaultEstimator.step`);
* while fewer than ``min_share`` of the last ``window_s`` of periods brought a sample, the
  decision rule starts no new detection (the link is too poor to diagnose) until more
  than ``good_share`` do again, and the companion says so when that changes.
"""

from __future__ import annotations

from collections import deque

LINK_WINDOW_S = 1.0
LINK_MIN_SHARE = 0.6  # of the periods in the window that brought a sample
LINK_GOOD_SHARE = 0.7  # and back above this to diagnose again (no chatter at the edge)


class LinkQuality:
    """The share of control periods that brought a sample, over the last ``window_s``."""

    def __init__(self, period_s: float, window_s: float = LINK_WINDOW_S) -> None:
        self.period_s = period_s
        self.window_s = window_s
        self._times: deque[float] = deque()
        self._first_s: float | None = None

    def sample(self, t_s: float) -> float:
        """Note a sample at ``t_s``; returns the share of periods with a sample so far."""
        if self._first_s is None:
            self._first_s = t_s
        times = self._times
        times.append(t_s)
        while times and times[0] <= t_s - self.window_s:
            times.popleft()
        span = min(self.window_s, t_s - self._first_s + self.period_s)
        return min(len(times) * self.period_s / span, 1.0)
