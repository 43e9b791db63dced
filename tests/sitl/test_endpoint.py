"""The plant's MAVLink endpoint in-process: wire signs, lockstep rules, faults, bad input."""

from typing import Any

import numpy as np
import pytest

from companion.pwm import pwm_norm_to_us
from sitl.endpoint import PlantEndpoint, TimeMode
from sitl.mav import mavlink, new_codec
from sitl.plant import Plant
from sitl.scenario import PlantScenario, SitlOptions

ADDR = ("127.0.0.1", 50000)


def make(mode: TimeMode = TimeMode.LOCKSTEP, **kw: Any) -> PlantEndpoint:
    sc = PlantScenario(**kw)
    return PlantEndpoint(Plant(sc, np.random.default_rng(sc.seed)), mode, sc.options)


class Client:
    """A companion-side codec (system 1, component 191) feeding the endpoint directly."""

    def __init__(self, ep: PlantEndpoint, system: int = 1, component: int = 191) -> None:
        self.ep = ep
        self.codec = new_codec(system, component)
        self.rx = new_codec(255, 0)
        self.t_us = 0

    def send(self, frame: bytes, now_s: float = 0.0) -> list[Any]:
        out = self.ep.on_datagram(frame, ADDR, now_s)
        return [m for data, _ in out for m in self.rx.parse_buffer(data) or []]

    def servo(self, pwm_us: tuple[int, ...], time_usec: int | None = None) -> list[Any]:
        t = self.t_us if time_usec is None else time_usec
        frame = self.codec.servo_output_raw_encode(t, 0, *pwm_us, 0, 0, 0, 0).pack(self.codec)
        self.t_us += 5000
        return self.send(frame)


def hover_us(ep: PlantEndpoint) -> int:
    return pwm_norm_to_us(np.array([ep.plant.params.hover_pwm_norm]), 0.05)[0]


def fly(ep: PlantEndpoint, pwm_us: tuple[int, ...], steps: int) -> tuple[Any, Any]:
    c = Client(ep)
    att = pos = None
    for _ in range(steps):
        for m in c.servo(pwm_us):
            if m.get_type() == "ATTITUDE":
                att = m
            elif m.get_type() == "LOCAL_POSITION_NED":
                pos = m
    return att, pos


def quiet() -> dict[str, Any]:
    from sitl.sensors import SensorNoise

    return {"sensors": SensorNoise(0.0, 0.0, 0.0, 0.0)}


def test_motor1_over_2_pitches_nose_down_and_accelerates_north() -> None:
    ep = make(**quiet())
    h = hover_us(ep)
    att, pos = fly(ep, (h + 20, h - 20, h, h), 60)
    assert att.pitch < -0.01
    assert pos.vx > 0.0
    assert abs(att.roll) < 1e-9 and abs(pos.vy) < 1e-9


def test_motor3_over_4_rolls_right_and_accelerates_east() -> None:
    ep = make(**quiet())
    h = hover_us(ep)
    att, pos = fly(ep, (h, h, h + 20, h - 20), 60)
    assert att.roll > 0.01
    assert pos.vy > 0.0
    assert abs(att.pitch) < 1e-9 and abs(pos.vx) < 1e-9


def test_motors12_over_34_yaw_counter_clockwise_from_above() -> None:
    ep = make(**quiet())
    h = hover_us(ep)
    att, _ = fly(ep, (h + 10, h + 10, h - 10, h - 10), 60)
    assert att.yawspeed < 0.0  # NED yaw is clockwise-positive seen from above
    assert att.yaw < 0.0


def test_lockstep_steps_once_per_command_and_not_on_duplicate() -> None:
    ep = make()
    c = Client(ep)
    h = hover_us(ep)
    first = c.servo((h,) * 4, time_usec=0)
    assert ep.steps == 1
    again = c.servo((h,) * 4, time_usec=0)
    assert ep.steps == 1 and ep.counters.duplicate_cmd == 1
    assert [m.get_msgbuf() for m in again] == [m.get_msgbuf() for m in first]
    c.servo((h,) * 4, time_usec=5000)
    assert ep.steps == 2
    att = next(m for m in c.servo((h,) * 4, time_usec=10000) if m.get_type() == "ATTITUDE")
    assert att.time_boot_ms == 15


def test_duplicate_detection_across_the_32_bit_wrap() -> None:
    ep = make()
    c = Client(ep)
    h = hover_us(ep)
    c.servo((h,) * 4, time_usec=(1 << 32) - 5000)
    c.servo((h,) * 4, time_usec=0)  # wrapped: a new command
    c.servo((h,) * 4, time_usec=0)  # duplicate
    assert ep.steps == 2


def test_pwm_out_of_range_is_clamped_and_counted() -> None:
    ep = make(**quiet())
    c = Client(ep)
    c.servo((900, 2500, 1000, 2000))
    assert ep.counters.pwm_clamped == 2
    assert ep.command == (0.0, 0.05, 0.0, 0.05)


def test_bad_frames_never_step() -> None:
    ep = make()
    c = Client(ep)
    h = hover_us(ep)
    good = c.codec.servo_output_raw_encode(0, 0, h, h, h, h, 0, 0, 0, 0).pack(c.codec)
    bad_crc = bytearray(good)
    bad_crc[-1] ^= 0xFF
    c.send(bytes(bad_crc))
    c.send(b"\x00\x01garbage\xfd")
    unknown = bytearray(good)
    unknown[7:10] = b"\xee\xee\x00"
    c.send(bytes(unknown))
    foreign = new_codec(2, 191)
    c.send(foreign.servo_output_raw_encode(0, 0, h, h, h, h, 0, 0, 0, 0).pack(foreign))
    other_comp = new_codec(1, 50)
    c.send(other_comp.servo_output_raw_encode(0, 0, h, h, h, h, 0, 0, 0, 0).pack(other_comp))
    assert ep.steps == 0
    k = ep.counters
    assert (k.bad_crc, k.unknown_id, k.foreign) == (1, 1, 2)
    assert k.garbage >= 1
    c.send(good)
    assert ep.steps == 1


def test_param_protocol_and_engine_fail() -> None:
    ep = make()
    gcs = Client(ep, system=255, component=190)
    values = gcs.send(gcs.codec.param_request_list_encode(1, 1).pack(gcs.codec))
    names = [m.param_id for m in values]
    assert names[:2] == ["SIM_ENGINE_FAIL", "SIM_ENGINE_MUL"] and len(names) == 7
    assert all(m.param_count == 7 for m in values)
    gcs.send(gcs.codec.param_set_encode(1, 1, b"SIM_ENGINE_MUL", 0.7, 9).pack(gcs.codec))
    reply = gcs.send(gcs.codec.param_set_encode(1, 1, b"SIM_ENGINE_FAIL", 2, 6).pack(gcs.codec))
    assert reply[0].param_id == "SIM_ENGINE_FAIL" and reply[0].param_value == 2
    assert ep.plant.true_loss() == pytest.approx((0.0, 0.3, 0.0, 0.0))
    read = gcs.send(gcs.codec.param_request_read_encode(1, 1, b"", 1).pack(gcs.codec))
    assert read[0].param_id == "SIM_ENGINE_MUL" and read[0].param_value == pytest.approx(0.7)
    refused = gcs.send(gcs.codec.param_set_encode(1, 1, b"SIM_MOT3_LOSS", 4.0, 9).pack(gcs.codec))
    assert refused[0].get_type() == "STATUSTEXT" and "out of range" in refused[0].text
    assert refused[1].param_value == 0.0
    gcs.send(gcs.codec.param_set_encode(1, 1, b"SIM_MOT3_LOSS", float("nan"), 9).pack(gcs.codec))
    assert ep.counters.bad_value == 2
    not_us = gcs.send(gcs.codec.param_set_encode(7, 1, b"SIM_MOT3_LOSS", 0.5, 9).pack(gcs.codec))
    assert not_us == [] and ep.plant.true_loss()[2] == 0.0


def test_inject_failure_px4_semantics() -> None:
    ep = make()
    gcs = Client(ep, system=255, component=190)

    def inject(kind: int, instance: int, unit: int = 101) -> list[Any]:
        cmd = gcs.codec.command_long_encode(1, 1, 420, 0, unit, kind, instance, 0, 0, 0, 0)
        return gcs.send(cmd.pack(gcs.codec))

    ack = inject(mavlink.FAILURE_TYPE_OFF, 3)
    assert ack[0].get_type() == "COMMAND_ACK" and ack[0].result == mavlink.MAV_RESULT_ACCEPTED
    assert ep.plant.true_loss() == (0.0, 0.0, 1.0, 0.0)
    inject(mavlink.FAILURE_TYPE_OFF, 0)
    assert ep.plant.true_loss() == (1.0, 1.0, 1.0, 1.0)
    inject(mavlink.FAILURE_TYPE_OK, 0)
    assert ep.plant.true_loss() == (0.0, 0.0, 0.0, 0.0)
    assert inject(mavlink.FAILURE_TYPE_SLOW, 1)[0].result == mavlink.MAV_RESULT_UNSUPPORTED
    assert inject(mavlink.FAILURE_TYPE_OFF, 1, unit=0)[0].result == mavlink.MAV_RESULT_UNSUPPORTED
    assert inject(mavlink.FAILURE_TYPE_OFF, 9)[0].result == mavlink.MAV_RESULT_DENIED
    before = ep.plant.true_loss()
    nan = inject(mavlink.FAILURE_TYPE_OFF, float("nan"))  # type: ignore[arg-type]
    assert nan[0].result == mavlink.MAV_RESULT_DENIED and ep.plant.true_loss() == before


def test_scheduled_fault_reaches_the_plant_and_truth() -> None:
    from sitl.faults import ScheduledFault

    ep = make(faults=(ScheduledFault(2, 0.3, 0.05),))
    c = Client(ep)
    h = hover_us(ep)
    seen = {}
    hello = c.codec.heartbeat_encode(18, 8, 0, 0, 4).pack(c.codec)
    for m in c.send(hello) + [m for _ in range(30) for m in c.servo((h,) * 4)]:
        if m.get_type() == "NAMED_VALUE_FLOAT":
            seen[(m.name, m.time_boot_ms)] = m.value
    assert seen[("W_TRUE2", 50)] == pytest.approx(0.3)
    assert seen[("W_TRUE2", 0)] == 0.0
    assert ep.plant.state.theta_dot_radps > 0.0  # motor 1 now stronger than 2


def test_truth_switch_removes_truth_frames() -> None:
    ep = make(options=SitlOptions(publish_truth=False))
    kinds = {m.get_type() for m in Client(ep).servo((1572,) * 4)}
    assert "HIL_STATE_QUATERNION" not in kinds and "NAMED_VALUE_FLOAT" not in kinds
    c = Client(make())
    kinds = {m.get_type() for _ in range(20) for m in c.servo((1572,) * 4)}
    assert {"HIL_STATE_QUATERNION", "NAMED_VALUE_FLOAT", "ATTITUDE"} <= kinds


def test_realtime_link_loss_applies_failsafe() -> None:
    from sitl.scenario import Failsafe

    ep = make(TimeMode.REALTIME, options=SitlOptions(link_timeout_s=0.2, failsafe=Failsafe.CUT))
    c = Client(ep)
    c.send(
        c.codec.servo_output_raw_encode(0, 0, 1600, 1600, 1600, 1600, 0, 0, 0, 0).pack(c.codec), 0.0
    )
    texts = []
    for k in range(1, 100):
        for data, _ in ep.on_tick(k * 0.005):
            texts += [m.text for m in c.rx.parse_buffer(data) or [] if m.get_type() == "STATUSTEXT"]
    assert any(t.startswith("link lost") and "failsafe cut" in t for t in texts)
    assert ep.command == (0.0, 0.0, 0.0, 0.0)
