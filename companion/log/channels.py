"""The log's channels (SPEC 7.4) and the decoded views built from one period's numbers.

The control loop sends a flat list of floats per period (:func:`step_values`); the
recorder process turns it into the JSON views here, so building them costs the loop
nothing. The layout is the one place both sides agree on.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from companion.core import StepOutput
from companion.frames import paper_to_mav_euler, xyz_to_ned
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


def _quaternion(roll: float, pitch: float, yaw: float) -> dict[str, float]:
    cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
    cp, sp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
    cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
    return {
        "w": cr * cp * cy + sr * sp * sy,
        "x": sr * cp * cy - cr * sp * sy,
        "y": cr * sp * cy + sr * cp * sy,
        "z": cr * cp * sy - sr * sp * cy,
    }


def _pose(
    pub_ns: int, pos: tuple[float, float, float], rpy: tuple[float, float, float]
) -> dict[str, Any]:
    return {
        "timestamp": {"sec": pub_ns // 1_000_000_000, "nsec": pub_ns % 1_000_000_000},
        "frame_id": "ned",
        "pose": {"position": dict(zip("xyz", pos, strict=True)), "orientation": _quaternion(*rpy)},
    }


def build_views(log_ns: int, pub_ns: int, v: list[float]) -> list[tuple[str, dict[str, Any]]]:
    """The decoded JSON views of one period (NED/FRD, as MAVLink tools show them)."""
    t = v[0]
    x = _get(v, "x")
    pos = xyz_to_ned(x[IX], x[IY], x[IZ])
    rpy = paper_to_mav_euler(x[ITH], x[IPH], x[IPS])
    ref = _get(v, "ref")
    ref_pos = xyz_to_ned(*ref[0:3])
    theta_ref, phi_ref = _get(v, "att_ref")
    ref_rpy = paper_to_mav_euler(theta_ref, phi_ref, 0.0)
    gamma = _get(v, "gamma")
    return [
        (
            "vehicle_state",
            {
                "t_s": t,
                "pos_ned_m": pos,
                "vel_ned_mps": xyz_to_ned(x[IVX], x[IVY], x[IVZ]),
                "rpy_rad": rpy,
                "rates_frd_radps": paper_to_mav_euler(x[IDTH], x[IDPH], x[IDPS]),
            },
        ),
        ("vehicle_pose", _pose(pub_ns, pos, rpy)),
        (
            "reference",
            {
                "t_s": t,
                "pos_ned_m": ref_pos,
                "vel_ned_mps": xyz_to_ned(*ref[3:6]),
                "acc_ned_mps2": xyz_to_ned(*ref[6:9]),
                "pitch_rad": ref_rpy[1],
                "roll_rad": ref_rpy[0],
            },
        ),
        ("reference_pose", _pose(pub_ns, ref_pos, ref_rpy)),
        (
            "fdd",
            {
                "t_s": t,
                "w_hat": _get(v, "w_hat"),
                "w_std": _get(v, "w_std"),
                "nis": v[LAYOUT["nis"][0]],
                "gamma_hat": None if math.isnan(gamma[0]) else gamma,
            },
        ),
        (
            "control",
            {
                "t_s": t,
                "pwm_nom": _get(v, "pwm_nom"),
                "pwm_add": _get(v, "pwm_add"),
                "pwm_cmd": _get(v, "pwm_cmd"),
                "saturated": [bool(s) for s in _get(v, "saturated")],
                "wrench_ff": _get(v, "wrench_ff"),
                "wrench_fb": _get(v, "wrench_fb"),
                "integrator": _get(v, "integrator"),
                "yaw_shift": v[LAYOUT["yaw_shift"][0]],
                "thrust_shift": v[LAYOUT["thrust_shift"][0]],
            },
        ),
    ]
