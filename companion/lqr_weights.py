"""The baseline controller's LQR weights (``[companion.lqr]``, SPEC 3.2), apart from the
design: reading a scenario needs them, not python-control or the planner."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from companion.errors import ConfigError
from companion.state import N_STATES

N_INTEGRATORS = 4


@dataclass(frozen=True)
class LqrWeights:
    """Diagonal LQR weights: state (12, paper order), integrators (z, x, y, psi), wrench (4).

    The defaults put the pitch/roll loop near 10 rad/s, inside the 15 rad/s motor lag that
    the design model (38) leaves out, and stiff enough that a 30 % loss on one motor
    costs a few degrees of attitude rather than a dozen (docs/FDD.md has the tuning runs).
    """

    q_state: tuple[float, ...] = (8.0, 4.0, 8.0, 4.0, 40.0, 10.0, 8.0, 0.4, 8.0, 0.4, 2.0, 0.2)
    q_integral: tuple[float, ...] = (20.0, 2.0, 2.0, 0.5)
    r_wrench: tuple[float, ...] = (0.1, 10.0, 10.0, 200.0)

    @classmethod
    def from_table(cls, table: dict[str, Any]) -> LqrWeights:
        out = {}
        for name, size in (("q_state", N_STATES), ("q_integral", N_INTEGRATORS), ("r_wrench", 4)):
            if name not in table:
                continue
            v = table[name]
            if (
                not isinstance(v, list)
                or len(v) != size
                or not all(
                    isinstance(x, int | float) and not isinstance(x, bool) and x >= 0 for x in v
                )
            ):
                raise ConfigError(f"[companion.lqr] {name} must be {size} non-negative numbers")
            out[name] = tuple(float(x) for x in v)
        unknown = set(table) - {"q_state", "q_integral", "r_wrench"}
        if unknown:
            raise ConfigError(f"[companion.lqr] unknown field '{sorted(unknown)[0]}'")
        weights = cls(**out)
        if min(weights.r_wrench) <= 0:
            raise ConfigError("[companion.lqr] r_wrench must be positive")
        return weights
