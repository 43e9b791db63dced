"""The JSON text of a period's views, written from templates, byte for byte what
``json`` makes of :func:`~companion.log.channels.build_views`.

The recorder writes six views a period; ``json`` spent ~60 us on them, two thirds of
the recorder's work, on the CPU the plant steps on (a lone lockstep flight's). The text
of each view has a fixed shape, so a template takes the numbers' ``repr`` (what ``json``
writes for a finite float) and the structure costs nothing; a period with a number that
is not finite (``json`` writes ``NaN``, ``Infinity``) takes ``json`` itself.
tests/companion/log/test_view_text.py holds the two to each other over random, special
and flown values.
"""

from __future__ import annotations

import json
import math
import struct
from collections.abc import Iterator
from itertools import chain, repeat

from companion.log.channels import LAYOUT, PeriodViews, build_views, period_views, quaternion

# json.dumps(p, separators=(",", ":")) builds this encoder anew for every message: made
# once, the same text.
compact_json = json.JSONEncoder(separators=(",", ":")).encode

_R = float.__repr__  # json's text of a finite float
_TRUE_FALSE = ("false", "true")
_GAMMA = LAYOUT["gamma"]
# The reference's numbers in the period's vector: its position, velocity, acceleration
# and attitude (43), side by side.
_REF0, _REF1 = LAYOUT["ref"][0], LAYOUT["att_ref"][1]
assert LAYOUT["ref"][1] == LAYOUT["att_ref"][0]
_REFERENCE_BITS = struct.Struct(f"<{_REF1 - _REF0}d")

_STATE = (
    '{"t_s":%s,"pos_ned_m":[%s,%s,%s],"vel_ned_mps":[%s,%s,%s],"rpy_rad":[%s,%s,%s],'
    '"rates_frd_radps":[%s,%s,%s]}'
)
_POSE = (
    '{"timestamp":{"sec":%d,"nsec":%d},"frame_id":"ned","pose":{"position":'
    '{"x":%s,"y":%s,"z":%s},"orientation":{"w":%s,"x":%s,"y":%s,"z":%s}}}'
)
_REFERENCE = (
    '{"t_s":%s,"pos_ned_m":[%s,%s,%s],"vel_ned_mps":[%s,%s,%s],"acc_ned_mps2":[%s,%s,%s],'
    '"pitch_rad":%s,"roll_rad":%s}'
)
_FDD = '{"t_s":%s,"w_hat":[%s,%s,%s,%s],"w_std":[%s,%s,%s,%s],"nis":%s,"gamma_hat":%s}'
_CONTROL = (
    '{"t_s":%s,"pwm_nom":[%s,%s,%s,%s],"pwm_add":[%s,%s,%s,%s],"pwm_cmd":[%s,%s,%s,%s],'
    '"saturated":[%s,%s,%s,%s],"wrench_ff":[%s,%s,%s,%s],"wrench_fb":[%s,%s,%s,%s],'
    '"integrator":[%s,%s,%s,%s],"yaw_shift":%s,"thrust_shift":%s}'
)


class PeriodText:
    """Writes each period's views. A reference that has not moved since the last period
    (nine periods in ten of paper-lab's: at rest before and after the move) reuses its
    numbers' text: its key is their bits (``0.0`` is not ``-0.0`` in the text)."""

    def __init__(self) -> None:
        self._reference: tuple[bytes, tuple[str, ...]] | None = None

    def texts(self, pub_ns: int, v: list[float]) -> tuple[PeriodViews, Iterator[tuple[str, bytes]]]:
        """One period's views (:func:`~companion.log.channels.period_views` of its vector
        ``v``) and each view's key and JSON text, as ``compact_json`` writes
        :func:`~companion.log.channels.build_views`; the texts one by one, as they are
        asked for (the writer yields its CPU between them)."""
        p = period_views(v)
        g0, g1 = _GAMMA
        plain = all(map(isinstance, v, repeat(float)))  # as step_values makes them
        finite = plain and all(map(math.isfinite, chain(v[:g0], v[g1:])))
        if finite and (p.gamma_hat is None or all(map(math.isfinite, p.gamma_hat))):
            return p, self._texts(pub_ns, p, v)
        views = build_views(0, pub_ns, v)
        return p, ((k, compact_json(view).encode()) for k, view in views)

    def _texts(self, pub_ns: int, p: PeriodViews, v: list[float]) -> Iterator[tuple[str, bytes]]:
        t = _R(p.t_s)
        pos = tuple(map(_R, p.pos_ned_m))
        sec, nsec = divmod(pub_ns, 1_000_000_000)
        numbers = chain(p.vel_ned_mps, p.rpy_rad, p.rates_frd_radps)
        yield "vehicle_state", (_STATE % (t, *pos, *map(_R, numbers))).encode()
        quat = map(_R, quaternion(*p.rpy_rad))
        yield "vehicle_pose", (_POSE % (sec, nsec, *pos, *quat)).encode()
        ref = self._reference_text(p, v)  # position (3), the rest (8), the orientation (4)
        yield "reference", (_REFERENCE % (t, *ref[:11])).encode()
        yield "reference_pose", (_POSE % (sec, nsec, *ref[:3], *ref[11:])).encode()
        gamma = "null" if p.gamma_hat is None else f"[{','.join(map(_R, p.gamma_hat))}]"
        numbers = chain(p.w_hat, p.w_std, (p.nis,))
        yield "fdd", (_FDD % (t, *map(_R, numbers), gamma)).encode()
        head = map(_R, chain(p.pwm_nom, p.pwm_add, p.pwm_cmd))
        flags = (_TRUE_FALSE[s] for s in p.saturated)
        numbers = chain(p.wrench_ff, p.wrench_fb, p.integrator, (p.yaw_shift, p.thrust_shift))
        yield "control", (_CONTROL % (t, *head, *flags, *map(_R, numbers))).encode()

    def _reference_text(self, p: PeriodViews, v: list[float]) -> tuple[str, ...]:
        key = _REFERENCE_BITS.pack(*v[_REF0:_REF1])
        if self._reference is not None and self._reference[0] == key:
            return self._reference[1]
        numbers = chain(
            p.ref_pos_ned_m,
            p.ref_vel_ned_mps,
            p.ref_acc_ned_mps2,
            p.ref_rpy_rad[1::-1],  # pitch, roll
            quaternion(*p.ref_rpy_rad),
        )
        text = tuple(map(_R, numbers))
        self._reference = (key, text)
        return text
