"""A campaign file: a base scenario and the axes to sweep; every combination is one run.

```toml
base = "../scenarios/paper-fig8.toml"   # relative to the campaign file, or absolute
keep_logs = false                      # keep each run's MCAP in DIR/logs/
[axes]                                 # dotted paths into the scenario -> lists of values
"faults.0.motor" = [1, 2, 3, 4]
"companion.mode" = ["ftc", "ftc+replan"]
seed = [1, 2, 3]
```

Expansion is pure: each run is the base with its axis values set, checked as the
companion reads a scenario (SPEC 7.2) and written back as TOML; its id is a hash of the
scenario's content, so a run is found again (and skipped) whatever order the axes come
in, and a changed base or value makes a new run.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import itertools
import json
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import tomli_w

from companion import scenario as scenario_mod
from companion.errors import ConfigError
from companion.model import ModelParams

FIELDS = ("name", "base", "keep_logs", "axes")
MODE_AXIS = "companion.mode"
NOMINAL = scenario_mod.Mode.NOMINAL.value  # flown without the faults


@dataclass(frozen=True)
class Axis:
    path: str  # "faults.0.loss": table keys and array indices, dot-separated
    values: tuple[Any, ...]


@dataclass(frozen=True)
class Campaign:
    name: str
    base_path: Path
    base: dict[str, Any]  # the base scenario as read
    axes: tuple[Axis, ...]
    keep_logs: bool = False
    runs: tuple[Run, ...] = ()  # every combination, checked (expand)


@dataclass(frozen=True)
class Run:
    """One combination of axis values: a scenario to fly in one mode."""

    run_id: str
    values: dict[str, Any]  # axis path -> value
    scenario_toml: str
    mode: str
    hover_possible: bool  # every motor the flight damages can still hold hover


def load(path: str | Path) -> Campaign:
    """Read and validate a campaign file; every problem is a one-line :class:`ConfigError`."""
    path = Path(path)
    data = read_toml(path, "campaign")
    try:
        return parse(data, path.parent, path.stem)
    except ConfigError as exc:
        raise ConfigError(f"campaign {path}: {exc}") from None


def read_toml(path: Path, what: str) -> dict[str, Any]:
    """A TOML file's tables, or a one-line :class:`ConfigError` naming ``what`` it is."""
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ConfigError(f"{what} {path}: cannot read ({exc.strerror})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{what} {path}: not valid TOML ({exc})") from None


def parse(data: dict[str, Any], folder: Path, default_name: str = "campaign") -> Campaign:
    for key in data:
        if key not in FIELDS:
            raise ConfigError(f"unknown field '{key}' (known: {', '.join(FIELDS)})")
    if not isinstance(data.get("base"), str):
        raise ConfigError("base must name the base scenario file")
    base_path = Path(data["base"])
    base_path = base_path if base_path.is_absolute() else folder / base_path
    base = read_toml(base_path, "base")
    keep_logs = data.get("keep_logs", False)
    if not isinstance(keep_logs, bool):
        raise ConfigError(f"keep_logs must be true or false, got {keep_logs!r}")
    table = data.get("axes", {})
    if not isinstance(table, dict):
        raise ConfigError("[axes] must be a table of dotted paths -> lists of values")
    axes = []
    for name, values in table.items():
        if not isinstance(values, list) or not values:
            raise ConfigError(f"axes.'{name}' must be a non-empty list of values")
        twice = [v for k, v in enumerate(values) if v in values[:k]]
        if twice:
            raise ConfigError(f"axes.'{name}' lists {twice[0]!r} twice")
        set_path(copy.deepcopy(base), name, values[0])  # a bad path stops here, not mid-run
        axes.append(Axis(name, tuple(values)))
    name = data.get("name", default_name)
    if not isinstance(name, str):
        raise ConfigError(f"name must be a string, got {name!r}")
    campaign = Campaign(name, base_path, base, tuple(axes), keep_logs)
    return dataclasses.replace(campaign, runs=tuple(expand(campaign)))


def set_path(scenario: dict[str, Any], path: str, value: Any) -> None:
    """Set ``scenario[a][b][0]...`` for ``path`` ``"a.b.0"``; tables that are missing are
    made, arrays are only indexed (``faults.1`` needs a second ``[[faults]]``)."""
    parts = path.split(".")
    node: Any = scenario
    for k, part in enumerate(parts):
        last = k == len(parts) - 1
        where = ".".join(parts[: k + 1])
        if isinstance(node, list):
            if not part.isdigit() or int(part) >= len(node):
                raise ConfigError(f"axes.'{path}': the base has no {where} ({len(node)} entries)")
            if last:
                node[int(part)] = value
            else:
                node = node[int(part)]
        elif isinstance(node, dict):
            if last:
                node[part] = value
            elif part not in node and parts[k + 1].isdigit():
                raise ConfigError(f"axes.'{path}': the base has no {where} array")
            else:
                node = node.setdefault(part, {})
        else:
            raise ConfigError(f"axes.'{path}': {'.'.join(parts[:k])} is a value, not a table")


def expand(campaign: Campaign) -> list[Run]:
    """Every combination of the axes, in the order of the file (the last axis varies
    fastest). A combination the companion would refuse stops the whole campaign here, in
    one line naming it; what only the plant checks (the faults) fails in its run."""
    names = [a.path for a in campaign.axes]
    runs: list[Run] = []
    seen: dict[str, dict[str, Any]] = {}
    for combo in itertools.product(*(a.values for a in campaign.axes)):
        scenario = copy.deepcopy(campaign.base)
        values = dict(zip(names, combo, strict=True))
        for name, value in values.items():
            set_path(scenario, name, value)
        try:
            mode = scenario_mod.parse(scenario).mode.value
        except ConfigError as exc:
            raise ConfigError(f"the run {_label(values)}: {exc}") from None
        canonical = json.dumps([mode, scenario], sort_keys=True, default=str)
        run_id = hashlib.sha256(canonical.encode()).hexdigest()[:12]
        if run_id in seen:
            raise ConfigError(
                f"the runs {_label(seen[run_id])} and {_label(values)} are the same flight"
            )
        seen[run_id] = values
        possible = mode == NOMINAL or hover_possible(scenario)
        runs.append(Run(run_id, values, tomli_w.dumps(scenario), mode, possible))
    return runs


def _label(values: dict[str, Any]) -> str:
    return ", ".join(f"{k}={v!r}" for k, v in values.items()) or "(the base)"


def hover_possible(scenario: dict[str, Any]) -> bool:
    """Whether every motor the faults damage keeps more range than hover needs:
    ``(1 - w) * pwm_max > mg / 4K`` on the true vehicle (SPEC 2.1, 2.4)."""
    try:
        vehicle = ModelParams.from_table(scenario.get("vehicle", {}), "vehicle")
        losses: dict[int, float] = {}
        for fault in scenario.get("faults", []):
            motor, loss = int(fault["motor"]), float(fault["loss"])
            losses[motor] = max(losses.get(motor, 0.0), loss)
    except (ConfigError, KeyError, TypeError, ValueError, AttributeError):
        return True  # the flight itself will say what is wrong with it
    return all((1.0 - w) * vehicle.pwm_max_norm > vehicle.hover_pwm_norm for w in losses.values())


def hover_limit_loss(scenario: dict[str, Any], rho: float = 1.0) -> float:
    """The loss of one motor beyond which ``rho`` of its range is less than hover needs:
    ``1 - (mg/4K)/(rho pwm_max)``; with ``rho`` 1 the vehicle cannot hover at all, with the
    mission's rho of Section 3.4 the post-fault bounds (30) leave no plan."""
    vehicle = ModelParams.from_table(scenario.get("vehicle", {}), "vehicle")
    return 1.0 - vehicle.hover_pwm_norm / (rho * vehicle.pwm_max_norm)


def limits(campaign: Campaign) -> tuple[float | None, float | None]:
    """The vehicle's two limit losses (hover at all; hover within the mission's rho), or
    None where an axis changes the vehicle or rho (then there is no one limit)."""
    swept = any(a.path.startswith("vehicle.") or a.path == "mission.rho" for a in campaign.axes)
    try:
        rho = scenario_mod.parse(campaign.base).mission.rho
        if swept:
            return None, None
        return hover_limit_loss(campaign.base), hover_limit_loss(campaign.base, rho)
    except ConfigError:
        return None, None  # a base the companion refuses; expand has said so
