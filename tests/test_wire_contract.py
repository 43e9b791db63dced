"""The wire contract, pinned across the two copies (SPEC 2.2, 7.2).

The plant and the companion share only the MAVLink wire, so each keeps its own copy of
what they must agree on: the PWM mapping, the frame conversion, the codec settings and
time stamps, and the scenario's shared fields. This file (the only place besides the
integration tests that imports both) checks that each pair of copies says the same.
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import companion.frames as cf
import sitl.frames as sf
from companion import scenario as cscenario
from companion.link import codec as ccodec
from companion.pwm import pwm_norm_to_us, us_to_norm
from sitl import mav as smav
from sitl import scenario as sscenario
from sitl import wire as swire

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = sorted((ROOT / "scenarios").glob("*.toml"))
finite = st.floats(-1e3, 1e3, allow_nan=False)


@pytest.mark.parametrize("pwm_max", [0.05, 0.08])
def test_every_microsecond_means_the_same_on_both_sides(pwm_max: float) -> None:
    """The companion's grid is exactly the plant's: what the FDD assumes was applied is."""
    for us in range(1000, 2001):
        plant_norm, clamped = swire.pwm_us_to_norm(us, pwm_max)
        assert not clamped
        assert pwm_norm_to_us(np.array([plant_norm]), pwm_max) == [us]
        assert us_to_norm([us], pwm_max)[0] == plant_norm


@given(st.floats(0.005, 1.0), st.lists(st.integers(1000, 2000), min_size=4, max_size=4))
def test_the_quantized_command_maps_back_to_its_microseconds(pwm_max: float, us: list[int]) -> None:
    """The core sends the microseconds it quantized: they are what the PWM it keeps maps to."""
    assert pwm_norm_to_us(us_to_norm(us, pwm_max), pwm_max) == us


@given(finite, finite, finite)
def test_the_frame_conversions_agree(a: float, b: float, c: float) -> None:
    assert cf.xyz_to_ned(a, b, c) == sf.xyz_to_ned(a, b, c)
    assert cf.ned_to_xyz(a, b, c) == sf.ned_to_xyz(a, b, c)
    assert cf.paper_to_mav_euler(a, b, c) == sf.paper_to_mav_euler(a, b, c)
    assert cf.mav_to_paper_euler(a, b, c) == sf.mav_to_paper_euler(a, b, c)


def test_the_codecs_speak_mavlink2_common_with_the_same_identities() -> None:
    assert os.environ["MAVLINK20"] == "1"
    assert ccodec.mavlink is smav.mavlink  # one dialect module: common, v2.0
    assert ccodec.SYSTEM == smav.PLANT_SYSTEM == 1
    assert ccodec.PLANT_COMPONENT == smav.PLANT_COMPONENT == 1
    assert ccodec.COMPONENT == smav.COMPANION_COMPONENT == 191
    # A frame of one side's codec is a MAVLink 2 frame the other decodes as sent.
    out = ccodec.new_codec()
    frame = out.servo_output_raw_encode(123, 0, *([1500] * 16)[:8]).pack(out)
    assert frame[0] == 0xFD
    (msg,), leftover = smav.parse_datagram(smav.new_codec(), frame)
    assert leftover == 0 and msg.servo1_raw == 1500 and msg.get_srcComponent() == 191


@pytest.mark.parametrize("t", [0, 5_000, (1 << 32) - 1, 1 << 32, (1 << 40) + 7])
def test_32_bit_time_stamps_wrap_alike(t: int) -> None:
    assert ccodec.u32(t) == swire.u32(t) == t % (1 << 32)


@pytest.mark.parametrize("path", SCENARIOS, ids=[p.stem for p in SCENARIOS])
def test_both_sides_read_the_shared_fields_of_a_scenario_alike(path: Path) -> None:
    plant, comp = sscenario.load(path), cscenario.load(path)
    assert (plant.name, plant.seed) == (comp.name, comp.seed)
    assert plant.start_ned_m == comp.mission.start_ned_m
    if "[model]" not in path.read_text():  # [model] defaults to [vehicle] (SPEC 7.2)
        assert dataclasses.asdict(plant.vehicle) == dataclasses.asdict(comp.model)


def test_model_defaults_to_vehicle_field_by_field(tmp_path: Path) -> None:
    path = tmp_path / "s.toml"
    path.write_text("[vehicle]\nmass_kg = 1.55\nmotor_bandwidth_radps = 12.0\n")
    plant, comp = sscenario.load(path), cscenario.load(path)
    assert dataclasses.asdict(plant.vehicle) == dataclasses.asdict(comp.model)
    assert comp.model.mass_kg == 1.55 and comp.model.motor_bandwidth_radps == 12.0


@pytest.mark.parametrize("content", [bytes(range(32)), b"correct horse battery staple\n"])
def test_both_sides_read_a_signing_key_file_alike(tmp_path: Path, content: bytes) -> None:
    """A 32-byte file is the key itself; anything else a passphrase, SHA-256 as MAVProxy."""
    path = tmp_path / "key"
    path.write_bytes(content)
    key = ccodec.load_signing_key(str(path))
    assert key == smav.load_signing_key(str(path))
    expected = content if len(content) == 32 else hashlib.sha256(content.strip()).digest()
    assert key == expected and len(key) == 32


def test_each_side_accepts_what_the_other_signs_and_refuses_a_replay() -> None:
    key = hashlib.sha256(b"k").digest()
    comp, plant = ccodec.new_codec(), smav.new_codec()
    ccodec.enable_signing(comp, key, 1, lambda msg_id: False)
    smav.enable_signing(plant, key, 0, lambda msg_id: False)
    command = comp.servo_output_raw_encode(0, 0, *([1500] * 8)).pack(comp)
    state = plant.attitude_encode(5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0).pack(plant)
    (got,), _ = smav.parse_datagram(plant, command)
    assert got.get_type() == "SERVO_OUTPUT_RAW"
    (got,), _ = ccodec.parse_datagram(comp, state)
    assert got.get_type() == "ATTITUDE"
    for codec, frame, parse in (
        (plant, command, smav.parse_datagram),
        (comp, state, ccodec.parse_datagram),
    ):
        (again,), _ = parse(codec, frame)
        assert again.get_type() == "BAD_DATA" and "signature" in again.reason  # a replay
