"""The crash rule (SPEC 4): a vehicle that has lost control gets its motors cut.

Real autopilots stop commanding a vehicle that has crashed (ArduPilot's crash check, PX4's
land and flip detectors): a controller still fighting for the reference spins the motors
of a vehicle lying on the ground, which hops back up and tumbles. Loss of control is
declared when one of these holds for its whole hold time, measured on the companion's
own estimate of the state (never the plant's truth):

* **tilt**: pitch or roll beyond ``tilt_deg`` (60 deg, twice the largest bound a shipped
  scenario plans to), for ``tilt_hold_s``;
* **on the ground**: measured height below ``ground_m`` while the reference is at least
  ``airborne_m`` up, for ``ground_hold_s``;
* **height**: measured height more than ``height_error_m`` from the reference, for
  ``height_hold_s``.

From then on every command is zero PWM; the event says which condition fired.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from companion.state import IPH, ITH, IZ


@dataclass(frozen=True)
class CrashRule:
    tilt_deg: float = 60.0
    tilt_hold_s: float = 0.2
    ground_m: float = 0.02
    airborne_m: float = 0.1
    ground_hold_s: float = 0.5
    height_error_m: float = 1.0
    height_hold_s: float = 1.0


class CrashDetector:
    """Runs the rule once per period; ``reason`` is set (for good) when it fires."""

    def __init__(self, rule: CrashRule) -> None:
        self.rule = rule
        self.reason: str | None = None
        self._since: dict[str, float] = {}  # condition -> when it started to hold
        self._tilt_rad = math.radians(rule.tilt_deg)

    def update(self, t_s: float, x: np.ndarray, x_ref: np.ndarray) -> str | None:
        """Feed one period's measured and reference state; the reason when the rule fires
        at this period, else None."""
        if self.reason is not None:
            return None
        r = self.rule
        tilt = max(abs(float(x[ITH])), abs(float(x[IPH])))
        height, ref = float(x[IZ]), float(x_ref[IZ])
        checks = (
            ("tilt", tilt > self._tilt_rad, r.tilt_hold_s),
            ("ground", height < r.ground_m and ref >= r.airborne_m, r.ground_hold_s),
            ("height", abs(height - ref) > r.height_error_m, r.height_hold_s),
        )
        for name, holds, hold_s in checks:
            if not holds:
                self._since.pop(name, None)
                continue
            since = self._since.setdefault(name, t_s)
            if t_s - since >= hold_s - 1e-9:
                self.reason = f"{self._describe(name, tilt, height, ref)} for {hold_s:.1f} s"
                return self.reason
        return None

    def _describe(self, name: str, tilt_rad: float, height_m: float, ref_m: float) -> str:
        if name == "tilt":
            return f"tilt {math.degrees(tilt_rad):.0f} deg beyond {self.rule.tilt_deg:.0f}"
        if name == "ground":
            return f"on the ground ({height_m * 100:.0f} cm) with the reference {ref_m:.2f} m up"
        return f"height {height_m:.2f} m, {abs(height_m - ref_m):.2f} m from the reference"
