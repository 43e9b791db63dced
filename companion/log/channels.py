"""The log's channels (SPEC 7.4) and the decoded views built from one period's numbers.

The control loop sends a flat list of floats per period (:func:`step_values`); the
recorder process turns it into the JSON views here, so building them costs the loop
nothing. The layout is the one place both sides agree on.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from companion.core import StepOutput
from companion.frames import Vec3, paper_to_mav_euler, xyz_to_ned
from companion.state import IDPH, IDPS, IDTH, IPH, IPS, ITH, IVX, IVY, IVZ, IX, IY, IZ, N_STATES

DIALECT = {"dialect": "common", "protocol": "mavlink2"}
_NUMBERS = {"type": "array", "items": {"type": "number"}}
_VEC3 = {"type": "object", "properties": {k: {"type": "number"} for k in "xyz"}}
_QUAT = {"type": "object", "properties": {k: {"type": "number"} for k in "xyzw"}}
POSE_IN_FRAME = {
    "title": "foxglove.PoseInFrame",
    "type": "object",
    "properties": {
        "timestamp": {
            "type": "object",
            "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}},
        },
        "frame_id": {"type": "string"},
        "pose": {"type": "object", "properties": {"position": _VEC3, "orientation": _QUAT}},
    },
}


def _schema(title: str, **props: Any) -> dict[str, Any]:
    return {"title": title, "type": "object", "properties": {"t_s": {"type": "number"}, **props}}


# key -> (topic, message encoding, JSON schema or None for raw frames, channel metadata)
CHANNELS: dict[str, tuple[str, str, dict[str, Any] | None, dict[str, str]]] = {
    "plant_rx": (
        "/mavlink/plant_to_companion",
        "mavlink",
        None,
        {**DIALECT, "direction": "plant_to_companion"},
    ),
    "plant_tx": (
        "/mavlink/companion_to_plant",
        "mavlink",
        None,
        {**DIALECT, "direction": "companion_to_plant"},
    ),
    "gcs_rx": ("/mavlink/gcs", "mavlink", None, {**DIALECT, "direction": "gcs_to_companion"}),
    "gcs_tx": ("/mavlink/gcs", "mavlink", None, {**DIALECT, "direction": "companion_to_gcs"}),
    "vehicle_state": (
        "/vehicle/state",
        "json",
        _schema(
            "qball.VehicleState",
            pos_ned_m=_NUMBERS,
            vel_ned_mps=_NUMBERS,
            rpy_rad=_NUMBERS,
            rates_frd_radps=_NUMBERS,
        ),
        {},
    ),
    "vehicle_pose": ("/vehicle/pose", "json", POSE_IN_FRAME, {}),
    "reference": (
        "/companion/reference",
        "json",
        _schema(
            "qball.Reference",
            pos_ned_m=_NUMBERS,
            vel_ned_mps=_NUMBERS,
            acc_ned_mps2=_NUMBERS,
            pitch_rad={"type": "number"},
            roll_rad={"type": "number"},
        ),
        {},
    ),
    "reference_pose": ("/companion/reference_pose", "json", POSE_IN_FRAME, {}),
    "fdd": (
        "/companion/fdd",
        "json",
        _schema(
            "qball.Fdd",
            w_hat=_NUMBERS,
            w_std=_NUMBERS,
            nis={"type": "number"},
            gamma_hat={"type": ["array", "null"]},
        ),
        {},
    ),
    "control": (
        "/companion/control",
        "json",
        _schema(
            "qball.Control",
            pwm_nom=_NUMBERS,
            pwm_add=_NUMBERS,
            pwm_cmd=_NUMBERS,
            saturated={"type": "array", "items": {"type": "boolean"}},
            wrench_ff=_NUMBERS,
            wrench_fb=_NUMBERS,
            integrator=_NUMBERS,
            yaw_shift={"type": "number"},
            thrust_shift={"type": "number"},
        ),
        {},
    ),
    "decision": (
        "/companion/decision",
        "json",
        _schema(
            "qball.Decision",
            kind={"type": "string"},
            text={"type": "string"},
            certificate={"type": ["object", "null"]},
            goal_ned_m={"type": ["array", "null"]},
        ),
        {},
    ),
    "truth_fault": (
        "/truth/fault",
        "json",
        _schema("qball.TruthFault", motor={"type": "integer"}, w={"type": "number"}),
        {},
    ),
}

_NO_GAMMA = (math.nan,) * 4  # no Γ̂ in force yet

# The per-period vector, in order: name and length (what :func:`step_values` packs, and
# the offsets the views read: LAYOUT).
_FIELDS: tuple[tuple[str, int], ...] = (
    ("t", 1),
    ("x", N_STATES),
    ("ref", 9),  # position, velocity, acceleration of the reference
    ("att_ref", 2),  # theta, phi of (43)
    ("w_hat", 4),
    ("w_std", 4),
    ("nis", 1),
    ("gamma", 4),
    ("pwm_nom", 4),
    ("pwm_add", 4),
    ("pwm_cmd", 4),
    ("saturated", 4),
    ("wrench_ff", 4),
    ("wrench_fb", 4),
    ("integrator", 4),
    ("yaw_shift", 1),
    ("thrust_shift", 1),
)
LAYOUT: dict[str, tuple[int, int]] = {}
_offset = 0
for _name, _n in _FIELDS:
    LAYOUT[_name] = (_offset, _offset + _n)
    _offset += _n
SIZE = _offset


def step_values(out: StepOutput, x: np.ndarray) -> list[float]:
    """Pack one period into the flat vector of :data:`_FIELDS`, as plain floats (one
    ``tolist`` an array: 2.2 us, where one ``np.concatenate`` of the parts took 5.9)."""
    est, terms, x_ref = out.estimate, out.terms, out.x_ref
    gamma = out.gamma_hat if out.gamma_hat is not None else _NO_GAMMA
    return [
        float(out.t_s),
        *x.tolist(),
        *out.reference[:3].ravel().tolist(),
        float(x_ref[ITH]),
        float(x_ref[IPH]),
        *est.w_hat.tolist(),
        *est.w_std.tolist(),
        float(est.nis),
        *map(float, gamma),
        *terms.pwm_nom.tolist(),
        *out.pwm_add.tolist(),
        *out.pwm_norm.tolist(),
        *[1.0 if s else 0.0 for s in out.saturated.tolist()],
        *terms.wrench_ff.tolist(),
        *terms.wrench_fb.tolist(),
        *terms.integrator.tolist(),
        float(out.yaw_shift),
        float(out.thrust_shift),
    ]


def _get(v: list[float], name: str) -> list[float]:
    a, b = LAYOUT[name]
    return v[a:b]


class PeriodViews(NamedTuple):
    """One period's numbers as its views show them (NED/FRD, as MAVLink tools do): what
    :func:`build_views` puts in its JSON views, converted once from :func:`step_values`'
    vector (:func:`period_views`)."""

    t_s: float
    pos_ned_m: Vec3
    vel_ned_mps: Vec3
    rpy_rad: Vec3
    rates_frd_radps: Vec3
    ref_pos_ned_m: Vec3
    ref_vel_ned_mps: Vec3
    ref_acc_ned_mps2: Vec3
    ref_rpy_rad: Vec3  # the reference's (43) attitude, yaw zero
    w_hat: list[float]
    w_std: list[float]
    nis: float
    gamma_hat: list[float] | None  # None: no Γ̂ in force yet
    pwm_nom: list[float]
    pwm_add: list[float]
    pwm_cmd: list[float]
    saturated: list[bool]
    wrench_ff: list[float]
    wrench_fb: list[float]
    integrator: list[float]
    yaw_shift: float
    thrust_shift: float


def period_views(v: list[float]) -> PeriodViews:
    """The numbers of one period's views from its vector ``v`` (:func:`step_values`)."""
    x = _get(v, "x")
    ref = _get(v, "ref")
    theta_ref, phi_ref = _get(v, "att_ref")
    gamma = _get(v, "gamma")
    return PeriodViews(
        v[0],
        xyz_to_ned(x[IX], x[IY], x[IZ]),
        xyz_to_ned(x[IVX], x[IVY], x[IVZ]),
        paper_to_mav_euler(x[ITH], x[IPH], x[IPS]),
        paper_to_mav_euler(x[IDTH], x[IDPH], x[IDPS]),
        xyz_to_ned(*ref[0:3]),
        xyz_to_ned(*ref[3:6]),
        xyz_to_ned(*ref[6:9]),
        paper_to_mav_euler(theta_ref, phi_ref, 0.0),
        _get(v, "w_hat"),
        _get(v, "w_std"),
        v[LAYOUT["nis"][0]],
        None if math.isnan(gamma[0]) else gamma,
        _get(v, "pwm_nom"),
        _get(v, "pwm_add"),
        _get(v, "pwm_cmd"),
        [bool(s) for s in _get(v, "saturated")],
        _get(v, "wrench_ff"),
        _get(v, "wrench_fb"),
        _get(v, "integrator"),
        v[LAYOUT["yaw_shift"][0]],
        v[LAYOUT["thrust_shift"][0]],
    )


def quaternion(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """(w, x, y, z) of the attitude (roll, pitch, yaw), ZYX."""
    cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
    cp, sp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
    cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


def _pose(pub_ns: int, pos: Vec3, rpy: Vec3) -> dict[str, Any]:
    return {
        "timestamp": {"sec": pub_ns // 1_000_000_000, "nsec": pub_ns % 1_000_000_000},
        "frame_id": "ned",
        "pose": {
            "position": dict(zip("xyz", pos, strict=True)),
            "orientation": dict(zip("wxyz", quaternion(*rpy), strict=True)),
        },
    }


def build_views(log_ns: int, pub_ns: int, v: list[float]) -> list[tuple[str, dict[str, Any]]]:
    """The decoded JSON views of one period (NED/FRD, as MAVLink tools show them);
    :mod:`companion.log.view_text` writes their text without building them."""
    p = period_views(v)
    return [
        (
            "vehicle_state",
            {
                "t_s": p.t_s,
                "pos_ned_m": p.pos_ned_m,
                "vel_ned_mps": p.vel_ned_mps,
                "rpy_rad": p.rpy_rad,
                "rates_frd_radps": p.rates_frd_radps,
            },
        ),
        ("vehicle_pose", _pose(pub_ns, p.pos_ned_m, p.rpy_rad)),
        (
            "reference",
            {
                "t_s": p.t_s,
                "pos_ned_m": p.ref_pos_ned_m,
                "vel_ned_mps": p.ref_vel_ned_mps,
                "acc_ned_mps2": p.ref_acc_ned_mps2,
                "pitch_rad": p.ref_rpy_rad[1],
                "roll_rad": p.ref_rpy_rad[0],
            },
        ),
        ("reference_pose", _pose(pub_ns, p.ref_pos_ned_m, p.ref_rpy_rad)),
        (
            "fdd",
            {
                "t_s": p.t_s,
                "w_hat": p.w_hat,
                "w_std": p.w_std,
                "nis": p.nis,
                "gamma_hat": p.gamma_hat,
            },
        ),
        (
            "control",
            {
                "t_s": p.t_s,
                "pwm_nom": p.pwm_nom,
                "pwm_add": p.pwm_add,
                "pwm_cmd": p.pwm_cmd,
                "saturated": p.saturated,
                "wrench_ff": p.wrench_ff,
                "wrench_fb": p.wrench_fb,
                "integrator": p.integrator,
                "yaw_shift": p.yaw_shift,
                "thrust_shift": p.thrust_shift,
            },
        ),
    ]
