"""The plant's MAVLink parameters (PARAM_* protocol), named as ArduPilot's SITL names them.

``SIM_ENGINE_FAIL`` is a motor bitmask (bit 0 = motor 1) and ``SIM_ENGINE_MUL`` the
thrust fraction those motors keep; ``SIM_MOTn_LOSS`` sets motor n's loss of
effectiveness independently; ``SIM_TRUTH`` switches ground-truth publishing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class ParamSpec:
    name: str
    default: float
    minimum: float
    maximum: float
    integer: bool = False


SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("SIM_ENGINE_FAIL", 0, 0, 15, integer=True),
    ParamSpec("SIM_ENGINE_MUL", 1.0, 0.0, 1.0),
    ParamSpec("SIM_MOT1_LOSS", 0.0, 0.0, 1.0),
    ParamSpec("SIM_MOT2_LOSS", 0.0, 0.0, 1.0),
    ParamSpec("SIM_MOT3_LOSS", 0.0, 0.0, 1.0),
    ParamSpec("SIM_MOT4_LOSS", 0.0, 0.0, 1.0),
    ParamSpec("SIM_TRUTH", 1, 0, 1, integer=True),
)


class ParamTable:
    """Ordered name -> value store with range checking; indices follow :data:`SPECS`."""

    def __init__(self, overrides: dict[str, float] | None = None) -> None:
        self._specs = {s.name: s for s in SPECS}
        self._values = {s.name: float(s.default) for s in SPECS}
        for name, value in (overrides or {}).items():
            self._values[name] = float(value)

    def __len__(self) -> int:
        return len(SPECS)

    def names(self) -> list[str]:
        return [s.name for s in SPECS]

    def index_of(self, name: str) -> int:
        return self.names().index(name)

    def name_at(self, index: int) -> str | None:
        return SPECS[index].name if 0 <= index < len(SPECS) else None

    def is_integer(self, name: str) -> bool:
        return self._specs[name].integer

    def get(self, name: str) -> float | None:
        return self._values.get(name)

    def set(self, name: str, value: float) -> str | None:
        """Set a parameter; returns ``None`` on success or the reason it was refused."""
        spec = self._specs.get(name)
        if spec is None:
            return f"unknown parameter {name}"
        if not math.isfinite(value) or not spec.minimum <= value <= spec.maximum:
            return f"{name}={value:g} out of range [{spec.minimum:g}, {spec.maximum:g}]"
        self._values[name] = float(round(value)) if spec.integer else float(value)
        return None

    def motor_losses(self) -> list[float]:
        return [self._values[f"SIM_MOT{i}_LOSS"] for i in range(1, 5)]
