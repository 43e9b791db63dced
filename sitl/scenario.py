"""The plant's view of a scenario TOML file (SPEC 7.2), validated into dataclasses.

The plant reads ``seed``, ``[vehicle]``, ``[[faults]]``, ``[sensors]``,
``[mission].start_ned_m`` and its own ``[sitl]`` table; the companion validates
the tables it owns. Unknown top-level keys are rejected here so a typo is caught
whichever process reads the file first.
"""

from __future__ import annotations

import enum
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sitl.errors import ConfigError
from sitl.faults import ScheduledFault
from sitl.params import VehicleParams
from sitl.sensors import SensorNoise

TOP_LEVEL = {
    "name",
    "duration_s",
    "seed",
    "vehicle",
    "model",
    "mission",
    "faults",
    "sensors",
    "companion",
    "sitl",
}


class Failsafe(enum.Enum):
    """What the plant does in real time when commands stop arriving."""

    HOLD = "hold"  # keep the last command (pure zero-order hold)
    HOVER = "hover"  # open-loop hover PWM on every motor
    CUT = "cut"  # motors off: the vehicle falls


@dataclass(frozen=True)
class SitlOptions:
    """The ``[sitl]`` table: plant behaviour that is not physics."""

    publish_truth: bool = True
    link_timeout_s: float = 0.5
    failsafe: Failsafe = Failsafe.HOVER
    report_period_s: float = 10.0  # bad-input STATUSTEXT period (wall seconds)


@dataclass(frozen=True)
class PlantScenario:
    name: str = "default"
    seed: int = 1
    vehicle: VehicleParams = field(default_factory=VehicleParams)
    faults: tuple[ScheduledFault, ...] = ()
    sensors: SensorNoise = field(default_factory=SensorNoise)
    start_ned_m: tuple[float, float, float] = (0.0, 0.0, -0.5)
    options: SitlOptions = field(default_factory=SitlOptions)


def load(path: str | Path) -> PlantScenario:
    """Read and validate a scenario file; every problem is a one-line :class:`ConfigError`."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"scenario {path}: cannot read ({exc.strerror})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"scenario {path}: not valid TOML ({exc})") from None
    try:
        return parse(data)
    except ConfigError as exc:
        raise ConfigError(f"scenario {path}: {exc}") from None


def parse(data: dict[str, Any]) -> PlantScenario:
    """Validate an already-decoded scenario mapping."""
    for key in data:
        if key not in TOP_LEVEL:
            raise ConfigError(
                f"unknown top-level field '{key}' (known: {', '.join(sorted(TOP_LEVEL))})"
            )
    name = data.get("name", "default")
    if not isinstance(name, str):
        raise ConfigError(f"name must be a string, got {name!r}")
    seed = data.get("seed", 1)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError(f"seed must be a non-negative integer, got {seed!r}")
    faults_raw = data.get("faults", [])
    if not isinstance(faults_raw, list):
        raise ConfigError("faults must be an array of tables ([[faults]])")
    faults = tuple(
        ScheduledFault.from_table(_table(f, f"faults[{i}]"), f"faults[{i}]")
        for i, f in enumerate(faults_raw)
    )
    mission = _table(data.get("mission", {}), "mission")
    return PlantScenario(
        name=name,
        seed=seed,
        vehicle=VehicleParams.from_table(_table(data.get("vehicle", {}), "vehicle")),
        faults=faults,
        sensors=SensorNoise.from_table(_table(data.get("sensors", {}), "sensors")),
        start_ned_m=_start(mission.get("start_ned_m", [0.0, 0.0, -0.5])),
        options=_options(_table(data.get("sitl", {}), "sitl")),
    )


def _table(value: Any, where: str) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise ConfigError(f"[{where}] must be a table")
    return value


def _start(value: Any) -> tuple[float, float, float]:
    if (
        not isinstance(value, list)
        or len(value) != 3
        or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)
        or not all(math.isfinite(v) for v in value)
    ):
        raise ConfigError(f"[mission] start_ned_m must be three finite numbers, got {value!r}")
    if value[2] > 0.0:
        raise ConfigError(f"[mission] start_ned_m down must be <= 0 (above ground), got {value[2]}")
    return (float(value[0]), float(value[1]), float(value[2]))


def _options(table: dict[str, Any]) -> SitlOptions:
    known = set(SitlOptions.__dataclass_fields__)
    for key in table:
        if key not in known:
            raise ConfigError(f"[sitl] unknown field '{key}' (known: {', '.join(sorted(known))})")
    truth = table.get("publish_truth", True)
    if not isinstance(truth, bool):
        raise ConfigError(f"[sitl] publish_truth must be true or false, got {truth!r}")
    timeout = table.get("link_timeout_s", 0.5)
    if isinstance(timeout, bool) or not isinstance(timeout, int | float) or timeout <= 0:
        raise ConfigError(f"[sitl] link_timeout_s must be a positive number, got {timeout!r}")
    report = table.get("report_period_s", 10.0)
    if isinstance(report, bool) or not isinstance(report, int | float) or report <= 0:
        raise ConfigError(f"[sitl] report_period_s must be a positive number, got {report!r}")
    try:
        failsafe = Failsafe(table.get("failsafe", "hover"))
    except ValueError:
        names = ", ".join(f.value for f in Failsafe)
        raise ConfigError(
            f"[sitl] failsafe must be one of {names}, got {table['failsafe']!r}"
        ) from None
    return SitlOptions(truth, float(timeout), failsafe, float(report))
