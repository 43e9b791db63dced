"""MAVLink 2 signing at the plant (SPEC 4): commands must be signed with the key, fresh;
a rejected command is counted and changes nothing."""

from __future__ import annotations

import hashlib
from typing import Any

import numpy as np

from companion.link import codec as companion_codec
from companion.pwm import pwm_norm_to_us
from sitl.endpoint import PlantEndpoint, TimeMode
from sitl.mav import enable_signing, mavlink, new_codec
from sitl.plant import Plant
from sitl.scenario import PlantScenario

KEY = hashlib.sha256(b"qball test key").digest()
ADDR = ("127.0.0.1", 50000)


def plant() -> PlantEndpoint:
    sc = PlantScenario()
    return PlantEndpoint(Plant(sc, np.random.default_rng(1)), TimeMode.LOCKSTEP, sc.options, KEY)


def companion(key: bytes | None = KEY) -> Any:
    """The companion's codec (system 1, component 191), signing with ``key`` if given."""
    c = companion_codec.new_codec()
    if key is not None:
        companion_codec.enable_signing(c, key, 1, lambda msg_id: False)
    return c


def servo(c: Any, t_us: int, us: int) -> bytes:
    frame: bytes = c.servo_output_raw_encode(t_us, 0, *([us] * 4), 0, 0, 0, 0).pack(c)
    return frame


def decoded(c: Any, out: list[tuple[bytes, Any]]) -> list[Any]:
    return [m for data, _ in out for m in c.parse_buffer(data) or []]


def hover_us(ep: PlantEndpoint) -> int:
    return pwm_norm_to_us(np.array([ep.plant.params.hover_pwm_norm]), 0.05)[0]


def test_a_signed_command_steps_and_the_answer_is_signed_with_the_key() -> None:
    ep, c = plant(), companion()
    out = ep.on_datagram(servo(c, 0, hover_us(ep)), ADDR, 0.0)
    assert ep.steps == 1 and ep.counters.bad_signature == 0
    msgs = decoded(c, out)
    kinds = {m.get_type() for m in msgs}
    assert {"ATTITUDE", "LOCAL_POSITION_NED"} <= kinds and "BAD_DATA" not in kinds
    assert c.signing.goodsig_count == len(msgs)


def test_unsigned_or_wrongly_signed_commands_are_refused_and_change_nothing() -> None:
    ep = plant()
    before = ep.command
    for c in (companion(None), companion(hashlib.sha256(b"another key").digest())):
        assert ep.on_datagram(servo(c, 0, 2000), ADDR, 0.0) == []
    assert ep.steps == 0 and ep.command == before
    assert ep.counters.bad_signature == 2


def test_unsigned_parameter_writes_and_commands_are_refused() -> None:
    ep, c = plant(), companion(None)
    ps = c.param_set_encode(1, 1, b"SIM_ENGINE_MUL", 0.5, mavlink.MAV_PARAM_TYPE_REAL32).pack(c)
    inject = c.command_long_encode(
        1, 1, mavlink.MAV_CMD_INJECT_FAILURE, 0, 101, 1, 2, 0, 0, 0, 0
    ).pack(c)
    assert ep.on_datagram(ps, ADDR, 0.0) == [] and ep.on_datagram(inject, ADDR, 0.0) == []
    assert ep.counters.bad_signature == 2
    assert ep.params.get("SIM_ENGINE_MUL") != 0.5 and ep.plant.gamma() == (1.0, 1.0, 1.0, 1.0)
    signed = companion()
    ps = signed.param_set_encode(1, 1, b"SIM_ENGINE_MUL", 0.5, mavlink.MAV_PARAM_TYPE_REAL32).pack(
        signed
    )
    assert any(m.get_type() == "PARAM_VALUE" for m in decoded(signed, ep.on_datagram(ps, ADDR, 0)))
    assert ep.params.get("SIM_ENGINE_MUL") == 0.5


def test_a_captured_command_replayed_later_is_refused() -> None:
    ep, c = plant(), companion()
    h = hover_us(ep)
    captured = servo(c, 0, 2000)
    ep.on_datagram(captured, ADDR, 0.0)
    ep.on_datagram(servo(c, 5000, h), ADDR, 0.0)
    assert ep.steps == 2
    assert ep.on_datagram(captured, ADDR, 0.0) == []  # its time stamp is not newer
    assert ep.steps == 2 and ep.counters.bad_signature == 1


def test_a_resent_command_is_answered_with_frames_signed_afresh() -> None:
    """Lockstep resend: the plant answers the same state again, not as a replay."""
    ep, c = plant(), companion()
    msg = c.servo_output_raw_encode(0, 0, *([hover_us(ep)] * 4), 0, 0, 0, 0)
    first = decoded(c, ep.on_datagram(msg.pack(c), ADDR, 0.0))
    again = decoded(c, ep.on_datagram(msg.pack(c), ADDR, 0.0))  # packed afresh: new stamp
    assert ep.steps == 1 and ep.counters.duplicate_cmd == 1
    assert "BAD_DATA" not in {m.get_type() for m in again}
    after = decoded(
        c, ep.on_datagram(c.servo_output_raw_encode(5000, 0, *([1500] * 8)).pack(c), ADDR, 0)
    )
    assert after and "BAD_DATA" not in {m.get_type() for m in after}  # and what follows too
    strip = [m.to_dict() for m in first if m.get_type() != "HEARTBEAT"]
    assert strip == [m.to_dict() for m in again if m.get_type() != "HEARTBEAT"]


def test_a_forged_frame_from_the_future_does_not_lock_the_stream_out() -> None:
    """pymavlink records a time stamp before checking the signature; this code does not."""
    ep, c = plant(), companion()
    forger = companion_codec.new_codec()
    companion_codec.enable_signing(forger, hashlib.sha256(b"wrong").digest(), 1, lambda i: False)
    forger.signing.timestamp = c.signing.timestamp + 10**12  # far ahead of the real stream
    assert ep.on_datagram(servo(forger, 0, 2000), ADDR, 0.0) == []
    ep.on_datagram(servo(c, 0, hover_us(ep)), ADDR, 0.0)
    assert ep.steps == 1


def test_signing_on_the_plant_side_of_the_codec_too() -> None:
    """The plant's own codec, used the other way round, accepts what the companion signs."""
    plant_codec = new_codec()
    enable_signing(plant_codec, KEY, 0, lambda msg_id: False)
    (m,) = plant_codec.parse_buffer(servo(companion(), 0, 1500))
    assert m.get_type() == "SERVO_OUTPUT_RAW" and plant_codec.signing.goodsig_count == 1


def test_a_peer_that_joins_late_accepts_the_stream() -> None:
    """The stamps follow the wall clock, not only the frame count: a ground station that
    starts listening long after the plant still takes its frames as a new, current stream."""
    ep = plant()
    ep.codec.signing._timestamp -= 100 * 60 * 100_000  # as if set 100 minutes ago
    late = companion()
    (m,) = decoded(late, [(ep._answer(), ADDR)])[:1]
    assert m.get_type() != "BAD_DATA"
