"""The companion's view of a scenario TOML file (SPEC 7.2), validated into dataclasses.

The companion owns ``[model]`` (defaulting to ``[vehicle]``), ``[mission]`` and
``[companion]``; the plant validates its own tables. Errors name the field, in one line.
"""

from __future__ import annotations

import enum
import math
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from companion.errors import ConfigError
from companion.fdd.config import UkfConfig
from companion.fdd.diagnosis import DiagnosisConfig
from companion.lqr_weights import LqrWeights
from companion.model import ModelParams
from companion.replan_config import AllocationKind, ReplanConfig, StopKind, Strategy
from companion.safety import CrashRule

TOP_LEVEL = {
    "name", "duration_s", "seed", "vehicle", "model", "mission", "faults", "sensors",
    "companion", "sitl",
}  # fmt: skip


class Mode(enum.Enum):
    """The four ways to fly a scenario (SPEC 3.6)."""

    NOMINAL = "nominal"  # no fault injected
    PASSIVE = "passive"  # fault, nominal law, nominal reference (Fig. 5)
    FTC = "ftc"  # fault, compensation (31)-(34), nominal reference (Fig. 7)
    FTC_REPLAN = "ftc+replan"  # fault, compensation and re-planning (Fig. 8)


@dataclass(frozen=True)
class MissionSpec:
    """Where to fly (NED metres) and under which bounds."""

    start_ned_m: tuple[float, float, float] = (0.0, 0.0, -0.5)
    goal_ned_m: tuple[float, float, float] = (-1.5, 0.0, -0.5)
    start_at_s: float = 5.0
    theta_max_deg: float = 15.0
    phi_max_deg: float = 15.0
    rho: float = 1.0
    # The geofence for goals from a ground station: (min, max) per NED axis, metres.
    fence_ned_m: tuple[tuple[float, float], ...] = ((-100.0, 100.0), (-100.0, 100.0), (-100.0, 0.0))
    # Flown one after another once the goal is reached (a mission, SPEC 4).
    waypoints_ned_m: tuple[tuple[float, float, float], ...] = ()
    # Where the local NED origin (on the ground) is on Earth: latitude, longitude (deg),
    # altitude AMSL (m). Default: Concordia University, Montreal, the paper's lab.
    origin_lla: tuple[float, float, float] = (45.4953, -73.5779, 40.0)


@dataclass(frozen=True)
class CompanionScenario:
    name: str = "default"
    duration_s: float = 20.0
    seed: int = 1
    model: ModelParams = field(default_factory=ModelParams)
    mission: MissionSpec = field(default_factory=MissionSpec)
    mode: Mode = Mode.NOMINAL
    lqr: LqrWeights = field(default_factory=LqrWeights)
    ukf: UkfConfig = field(default_factory=UkfConfig)
    diagnosis: DiagnosisConfig = field(default_factory=DiagnosisConfig)
    replan: ReplanConfig = field(default_factory=ReplanConfig)
    ftc_delay_s: float = 0.0  # t_r - t_d (the paper waited 100 samples, 0.5 s)
    bumpless: bool = True  # hand over to the compensated law without a jump at t_r
    crash: CrashRule = field(default_factory=CrashRule)


SHIPPED = resources.files("companion") / "scenarios"  # package data: in the wheel too


def shipped_names() -> tuple[str, ...]:
    """The scenarios that come with the package (``paper-fig8``, ...)."""
    return tuple(
        sorted(p.name[: -len(".toml")] for p in SHIPPED.iterdir() if p.name.endswith(".toml"))
    )


def find(name_or_path: str | Path) -> Path:
    """A scenario file: a path as given, or a shipped scenario by name (``paper-lab``)."""
    path = Path(name_or_path)
    if path.exists() or path.suffix == ".toml" or len(path.parts) > 1:
        return path  # a file the user named (load reports if it cannot be read)
    if str(name_or_path) in shipped_names():
        return Path(str(SHIPPED / f"{name_or_path}.toml"))
    raise ConfigError(
        f"scenario {name_or_path}: no such file, nor a shipped scenario "
        f"({', '.join(shipped_names())})"
    )


def load(path: str | Path) -> CompanionScenario:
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


def parse(data: dict[str, Any]) -> CompanionScenario:
    _known(data, TOP_LEVEL, "unknown top-level field")
    name = data.get("name", "default")
    if not isinstance(name, str):
        raise ConfigError(f"name must be a string, got {name!r}")
    duration = _number(data, "duration_s", "duration_s", 20.0)
    if duration <= 0.0:
        raise ConfigError(f"duration_s must be > 0, got {duration}")
    seed = data.get("seed", 1)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError(f"seed must be a non-negative integer, got {seed!r}")
    model_table = data.get("model", data.get("vehicle", {}))
    where = "model" if "model" in data else "vehicle"
    model = ModelParams.from_table(_table(model_table, where), where)
    comp = _table(data.get("companion", {}), "companion")
    _known(comp, COMPANION_FIELDS, "[companion] unknown field")
    ukf, diagnosis = _fdd(_table(comp.get("fdd", {}), "companion.fdd"))
    delay = _number(comp, "ftc_delay_s", "[companion] ftc_delay_s", 0.0)
    bumpless = comp.get("bumpless", True)
    if not isinstance(bumpless, bool):
        raise ConfigError(f"[companion] bumpless must be true or false, got {bumpless!r}")
    if delay < 0:
        raise ConfigError(f"[companion] ftc_delay_s must be >= 0, got {delay}")
    return CompanionScenario(
        name=name,
        duration_s=duration,
        seed=seed,
        model=model,
        mission=_mission(_table(data.get("mission", {}), "mission")),
        mode=_choice(Mode, comp, "mode", "nominal"),
        lqr=LqrWeights.from_table(_table(comp.get("lqr", {}), "companion.lqr")),
        ukf=ukf,
        diagnosis=diagnosis,
        replan=_replan(comp),
        ftc_delay_s=delay,
        bumpless=bumpless,
        crash=_positive_fields(
            CrashRule, _table(comp.get("crash", {}), "companion.crash"), "companion.crash"
        ),
    )


COMPANION_FIELDS = (
    "mode",
    "lqr",
    "fdd",
    "replan",
    "stop_omega_radps",
    "replan_hold_s",
    "ftc_delay_s",
    "bumpless",
    "pwm_reserve",
    "stop",
    "allocation",
    "yaw_shift_share",
    "yaw_limit_deg",
    "crash",
)


def _known(table: dict[str, Any], known: Any, what: str) -> None:
    """Refuse the first field of ``table`` that is not in ``known``, naming the known ones."""
    for key in table:
        if key not in known:
            raise ConfigError(f"{what} '{key}' (known: {', '.join(sorted(known))})")


def _fdd(table: dict[str, Any]) -> tuple[UkfConfig, DiagnosisConfig]:
    """``[companion.fdd]``: the estimator's and the decision rule's fields, in one table."""
    ukf_fields = set(UkfConfig.__dataclass_fields__)
    diag_fields = set(DiagnosisConfig.__dataclass_fields__)
    _known(table, ukf_fields | diag_fields, "[companion.fdd] unknown field")
    ukf = _positive_fields(
        UkfConfig, {k: v for k, v in table.items() if k in ukf_fields}, "companion.fdd"
    )
    diag = _positive_fields(
        DiagnosisConfig, {k: v for k, v in table.items() if k in diag_fields}, "companion.fdd"
    )
    return ukf, diag


def _replan(comp: dict[str, Any]) -> ReplanConfig:
    """The decision module's fields of ``[companion]``."""
    strategy = _choice(Strategy, comp, "replan", "auto")
    omega = _number(comp, "stop_omega_radps", "[companion] stop_omega_radps", 1.0)
    hold = _number(comp, "replan_hold_s", "[companion] replan_hold_s", 2.0)
    reserve = _number(comp, "pwm_reserve", "[companion] pwm_reserve", ReplanConfig.pwm_reserve)
    if not 0.0 <= reserve < 1.0:
        raise ConfigError(f"[companion] pwm_reserve must be in [0, 1), got {reserve}")
    stop = _choice(StopKind, comp, "stop", StopKind.LEAST_SNAP.value)
    if omega <= 0 or hold < 0:
        raise ConfigError("[companion] stop_omega_radps must be > 0, replan_hold_s >= 0")
    allocation = _choice(AllocationKind, comp, "allocation", AllocationKind.YAW_LAST.value)
    share = _number(
        comp, "yaw_shift_share", "[companion] yaw_shift_share", ReplanConfig.yaw_shift_share
    )
    if not 0.0 <= share < 1.0:
        raise ConfigError(f"[companion] yaw_shift_share must be in [0, 1), got {share}")
    yaw_limit = _number(
        comp, "yaw_limit_deg", "[companion] yaw_limit_deg", ReplanConfig.yaw_limit_deg
    )
    if not 0.0 <= yaw_limit <= 180.0:
        raise ConfigError(f"[companion] yaw_limit_deg must be in [0, 180], got {yaw_limit}")
    return ReplanConfig(strategy, omega, hold, reserve, stop, allocation, share, yaw_limit)


def _positive_fields(cls: Any, values: dict[str, Any], where: str) -> Any:
    """A config dataclass from a table of positive numbers (integers where the default is)."""
    _known(values, cls.__dataclass_fields__, f"[{where}] unknown field")
    out = {}
    for key, v in values.items():
        default = cls.__dataclass_fields__[key].default
        kind = int if isinstance(default, int) else float
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or v <= 0:
            raise ConfigError(f"[{where}] {key} must be a positive number, got {v!r}")
        if kind is int and v != int(v):
            raise ConfigError(f"[{where}] {key} must be an integer, got {v!r}")
        out[key] = kind(v)
    return cls(**out)


def _mission(t: dict[str, Any]) -> MissionSpec:
    known = set(MissionSpec.__dataclass_fields__)
    for key in t:
        if key not in known:
            raise ConfigError(
                f"[mission] unknown field '{key}' (known: {', '.join(sorted(known))})"
            )
    d = MissionSpec()
    start = _vec3(t.get("start_ned_m", list(d.start_ned_m)), "start_ned_m")
    goal = _vec3(t.get("goal_ned_m", list(d.goal_ned_m)), "goal_ned_m")
    start_at = _number(t, "start_at_s", "[mission] start_at_s", d.start_at_s)
    theta = _number(t, "theta_max_deg", "[mission] theta_max_deg", d.theta_max_deg)
    phi = _number(t, "phi_max_deg", "[mission] phi_max_deg", d.phi_max_deg)
    rho = _number(t, "rho", "[mission] rho", d.rho)
    if start_at < 0.0:
        raise ConfigError(f"[mission] start_at_s must be >= 0, got {start_at}")
    for key, v in (("theta_max_deg", theta), ("phi_max_deg", phi)):
        if not 0.0 < v < 90.0:
            raise ConfigError(f"[mission] {key} must be in (0, 90), got {v}")
    if not 0.0 < rho <= 1.0:
        raise ConfigError(f"[mission] rho must be in (0, 1], got {rho}")
    fence = _fence(t.get("fence_ned_m", [list(axis) for axis in d.fence_ned_m]))
    waypoints = t.get("waypoints_ned_m", [])
    if not isinstance(waypoints, list):
        raise ConfigError(
            f"[mission] waypoints_ned_m must be a list of [n, e, d], got {waypoints!r}"
        )
    route = tuple(_vec3(w, f"waypoints_ned_m[{k}]") for k, w in enumerate(waypoints))
    origin = t.get("origin_lla", list(d.origin_lla))
    if not (
        isinstance(origin, list)
        and len(origin) == 3
        and all(isinstance(v, int | float) and not isinstance(v, bool) for v in origin)
        and all(math.isfinite(v) for v in origin)
        and -89.0 <= origin[0] <= 89.0
        and -180.0 <= origin[1] <= 180.0
    ):
        raise ConfigError(
            "[mission] origin_lla must be [latitude deg (-89..89), longitude deg (-180..180), "
            f"altitude m], got {origin!r}"
        )
    lla = (float(origin[0]), float(origin[1]), float(origin[2]))
    return MissionSpec(start, goal, start_at, theta, phi, rho, fence, route, lla)


def _fence(v: Any) -> tuple[tuple[float, float], ...]:
    """``[mission] fence_ned_m``: three [min, max] pairs of finite numbers, min < max."""
    ok = isinstance(v, list) and len(v) == 3
    pairs = []
    for axis in v if ok else []:
        if not (
            isinstance(axis, list)
            and len(axis) == 2
            and all(isinstance(x, int | float) and not isinstance(x, bool) for x in axis)
            and all(math.isfinite(x) for x in axis)
            and axis[0] < axis[1]
        ):
            ok = False
            break
        pairs.append((float(axis[0]), float(axis[1])))
    if not ok:
        raise ConfigError(
            "[mission] fence_ned_m must be three [min, max] pairs (north, east, down), "
            f"min < max, got {v!r}"
        )
    return tuple(pairs)


def _choice(cls: Any, table: dict[str, Any], key: str, default: str) -> Any:
    """An Enum member named by ``[companion] key``, or an error listing the choices."""
    try:
        return cls(table.get(key, default))
    except ValueError:
        names = ", ".join(m.value for m in cls)
        raise ConfigError(f"[companion] {key} must be one of {names}, got {table[key]!r}") from None


def _table(value: Any, where: str) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise ConfigError(f"[{where}] must be a table")
    return value


def _number(t: dict[str, Any], key: str, where: str, default: float) -> float:
    v = t.get(key, default)
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise ConfigError(f"{where} must be a finite number, got {v!r}")
    return float(v)


def _vec3(v: Any, key: str) -> tuple[float, float, float]:
    if (
        not isinstance(v, list)
        or len(v) != 3
        or not all(
            isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x) for x in v
        )
    ):
        raise ConfigError(f"[mission] {key} must be three finite numbers, got {v!r}")
    if v[2] > 0.0:
        raise ConfigError(f"[mission] {key} down must be <= 0 (above ground), got {v[2]}")
    return (float(v[0]), float(v[1]), float(v[2]))
