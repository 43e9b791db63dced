"""The companion's tunables under short MAVLink parameter names (SPEC 4).

Each is a field of the scenario (``[companion]``, ``[companion.fdd]``, ``[mission]``), read
and written here so that ``param show`` / ``param set`` on a ground station and the
scenario file speak of the same numbers. Choices (the re-plan strategy, the stop) are
their index in the list the description gives. A value outside its range is refused.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

from companion.replan_config import StopKind, Strategy
from companion.scenario import CompanionScenario

STRATEGIES = tuple(Strategy)
STOPS = tuple(StopKind)


@dataclass(frozen=True)
class Tunable:
    name: str  # at most 16 characters (PARAM_VALUE param_id)
    what: str
    lo: float
    hi: float
    integer: bool
    get: Callable[[CompanionScenario], float]
    put: Callable[[CompanionScenario, float], CompanionScenario]

    def check(self, value: float) -> str | None:
        """Why ``value`` cannot be set, or None."""
        if not self.lo <= value <= self.hi:
            return f"{self.name} {value:g} is outside [{self.lo:g}, {self.hi:g}]"
        if self.integer and value != int(value):
            return f"{self.name} must be a whole number, got {value:g}"
        return None


def _one(field: str, value: Any) -> dict[str, Any]:
    return {field: value}


def _fdd(field: str) -> Callable[[CompanionScenario, float], CompanionScenario]:
    def put(s: CompanionScenario, v: float) -> CompanionScenario:
        kind = type(getattr(s.diagnosis, field))
        return replace(s, diagnosis=replace(s.diagnosis, **_one(field, kind(v))))

    return put


def _replan(
    field: str, convert: Callable[[float], object] = float
) -> Callable[..., CompanionScenario]:
    def put(s: CompanionScenario, v: float) -> CompanionScenario:
        return replace(s, replan=replace(s.replan, **_one(field, convert(v))))

    return put


def _mission(field: str) -> Callable[[CompanionScenario, float], CompanionScenario]:
    def put(s: CompanionScenario, v: float) -> CompanionScenario:
        return replace(s, mission=replace(s.mission, **_one(field, float(v))))

    return put


TUNABLES: tuple[Tunable, ...] = (
    Tunable("FDD_THRESH", "loss estimate that counts as a fault ([companion.fdd] threshold)",
            0.01, 0.9, False, lambda s: s.diagnosis.threshold, _fdd("threshold")),
    Tunable("FDD_PERSIST", "periods above the threshold before detection (persistence_steps)",
            1, 1000, True, lambda s: s.diagnosis.persistence_steps, _fdd("persistence_steps")),
    Tunable("FDD_SETTLE", "periods the estimate must be steady to diagnose (settle_steps)",
            1, 1000, True, lambda s: s.diagnosis.settle_steps, _fdd("settle_steps")),
    Tunable("FDD_SETTLE_TOL", "how steady is steady (settle_tol)",
            1e-4, 0.5, False, lambda s: s.diagnosis.settle_tol, _fdd("settle_tol")),
    Tunable("FTC_DELAY_S", "t_r - t_d: wait after the diagnosis before compensating, s",
            0.0, 10.0, False, lambda s: s.ftc_delay_s,
            lambda s, v: replace(s, ftc_delay_s=float(v))),
    Tunable("FTC_BUMPLESS", "hand over to the compensated law without a jump (0/1)",
            0, 1, True, lambda s: float(s.bumpless), lambda s, v: replace(s, bumpless=bool(v))),
    Tunable("RPL_STRATEGY", "re-plan strategy: 0 auto, 1 paper, 2 direct",
            0, len(STRATEGIES) - 1, True, lambda s: STRATEGIES.index(s.replan.strategy),
            _replan("strategy", lambda v: STRATEGIES[int(v)])),
    Tunable("RPL_STOP", "stop before the paper's re-plan: 0 least-snap, 1 damped",
            0, len(STOPS) - 1, True, lambda s: STOPS.index(s.replan.stop),
            _replan("stop", lambda v: STOPS[int(v)])),
    Tunable("RPL_STOP_OMEGA", "the damped stop's natural frequency, rad/s",
            0.1, 20.0, False, lambda s: s.replan.stop_omega_radps, _replan("stop_omega_radps")),
    Tunable("RPL_HOLD_S", "time at rest before the paper's new plan, s",
            0.0, 60.0, False, lambda s: s.replan.hold_s, _replan("hold_s")),
    Tunable("RPL_RESERVE", "share of each motor's post-fault range kept for the feedback",
            0.0, 0.5, False, lambda s: s.replan.pwm_reserve, _replan("pwm_reserve")),
    Tunable("MIS_THETA_MAX", "pitch bound of new plans, deg", 1.0, 60.0, False,
            lambda s: s.mission.theta_max_deg, _mission("theta_max_deg")),
    Tunable("MIS_PHI_MAX", "roll bound of new plans, deg", 1.0, 60.0, False,
            lambda s: s.mission.phi_max_deg, _mission("phi_max_deg")),
    Tunable("MIS_RHO", "safety factor rho of Section 3.4 on new plans", 0.1, 1.0, False,
            lambda s: s.mission.rho, _mission("rho")),
)  # fmt: skip
BY_NAME = {t.name: t for t in TUNABLES}
