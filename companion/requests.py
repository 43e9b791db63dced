"""What a ground station may ask of the companion, as typed requests (SPEC 4).

The link turns MAVLink (position targets, commands, parameters, missions) into these;
the core answers each with an :class:`~companion.events.Event`. A request is logged as
it arrived (``/companion/decision``, kind ``goal_request`` or ``gcs_request``) so that a
replay applies it at the same period.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from companion.errors import ConfigError

Ned = tuple[float, float, float]


@dataclass(frozen=True)
class GoTo:
    """Fly to a NED position (metres from the local origin)."""

    goal_ned_m: Ned


@dataclass(frozen=True)
class SetParam:
    """Set one of the companion's tunables (``companion/tunables.py``) by its short name."""

    name: str
    value: float


@dataclass(frozen=True)
class Land:
    """Land where the vehicle is (MAV_CMD_NAV_LAND), then stop the motors."""


@dataclass(frozen=True)
class Terminate:
    """Cut the motors now (MAV_CMD_DO_FLIGHTTERMINATION)."""


@dataclass(frozen=True)
class Waypoint:
    """One mission item: where to go, how close counts as there, how long to stay."""

    seq: int
    goal_ned_m: Ned
    radius_m: float = 0.1
    hold_s: float = 0.0


@dataclass(frozen=True)
class UploadRoute:
    """A new mission (replaces the stored one; flown on :class:`StartRoute`)."""

    waypoints: tuple[Waypoint, ...]


@dataclass(frozen=True)
class StartRoute:
    """Fly the stored mission from item ``first`` (MAV_CMD_MISSION_START)."""

    first: int = 0


Request = GoTo | SetParam | Land | Terminate | UploadRoute | StartRoute
KINDS: dict[str, type] = {
    "goto": GoTo,
    "param_set": SetParam,
    "land": Land,
    "terminate": Terminate,
    "upload_route": UploadRoute,
    "start_route": StartRoute,
}


def to_record(request: Request) -> dict[str, Any]:
    """The request as the log keeps it (JSON)."""
    kind = next(k for k, cls in KINDS.items() if isinstance(request, cls))
    out: dict[str, Any] = {"type": kind}
    if isinstance(request, GoTo):
        out["goal_ned_m"] = list(request.goal_ned_m)
    elif isinstance(request, SetParam):
        out.update(name=request.name, value=request.value)
    elif isinstance(request, UploadRoute):
        out["waypoints"] = [
            {"seq": w.seq, "goal_ned_m": list(w.goal_ned_m), "radius_m": w.radius_m,
             "hold_s": w.hold_s}
            for w in request.waypoints
        ]  # fmt: skip
    elif isinstance(request, StartRoute):
        out["first"] = request.first
    return out


def from_record(d: dict[str, Any]) -> Request:
    """Inverse of :func:`to_record`; a record it cannot read is a one-line ConfigError."""
    try:
        kind = d["type"]
        if kind == "goto":
            return GoTo(_ned(d["goal_ned_m"]))
        if kind == "param_set":
            return SetParam(str(d["name"]), float(d["value"]))
        if kind == "land":
            return Land()
        if kind == "terminate":
            return Terminate()
        if kind == "upload_route":
            return UploadRoute(
                tuple(
                    Waypoint(
                        int(w["seq"]),
                        _ned(w["goal_ned_m"]),
                        float(w["radius_m"]),
                        float(w["hold_s"]),
                    )
                    for w in d["waypoints"]
                )
            )
        if kind == "start_route":
            return StartRoute(int(d["first"]))
    except (KeyError, TypeError, ValueError) as exc:
        raise ConfigError(f"ground-station request {d!r}: unreadable ({exc})") from None
    raise ConfigError(f"ground-station request of unknown type {d.get('type')!r}")


def _ned(v: Any) -> Ned:
    return (float(v[0]), float(v[1]), float(v[2]))
