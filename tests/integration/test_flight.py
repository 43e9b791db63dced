"""The companion flies the plant: two real processes over UDP loopback (issue 4)."""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import pytest

from tests.integration.conftest import ROOT, Client, companion, fly, fly_through_relay
from tests.integration.relay import Relay

PAPER = ROOT / "scenarios" / "paper-fig8.toml"


def scenario_file(
    tmp_path: Path, goal: str, start: str = "[0.0, 0.0, -0.5]", extra: str = ""
) -> Path:
    p = tmp_path / "s.toml"
    p.write_text(
        f'name = "t"\nduration_s = 12.0\n[mission]\nstart_ned_m = {start}\n'
        f"goal_ned_m = {goal}\nstart_at_s = 2.0\n{extra}"
    )
    return p


def test_paper_fig4_case(sitl_factory: Any, tmp_path: Path) -> None:
    r = fly(
        sitl_factory,
        tmp_path,
        PAPER,
        "--mode",
        "nominal",
        "--duration-s",
        "15",
        plant_args=("--no-faults",),
    )
    assert r["goal_reached"] is True
    assert r["final_error_m"] < 0.02
    assert r["saturated_time_s"] == [0.0, 0.0, 0.0, 0.0]
    assert max(r["peak_pwm"]) < 0.05
    assert 14.0 < r["peak_pitch_deg"] < 20.0  # the paper saw up to 20 deg against its 15 deg bound
    assert r["max_height_error_m"] < 0.05
    assert r["t_f_s"] == pytest.approx(2.3396, abs=1e-4)
    assert r["fault_true"] == [] and r["resends"] == 0


@pytest.mark.parametrize(
    ("goal", "start"),
    [
        ("[0.0, 1.2, -0.5]", "[0.0, 0.0, -0.5]"),
        ("[1.0, -1.0, -0.5]", "[0.0, 0.0, -0.5]"),
        ("[0.0, 0.0, -1.5]", "[0.0, 0.0, -0.5]"),
        ("[-0.5, 0.8, -0.3]", "[0.3, 0.0, -1.0]"),
    ],
)
def test_other_moves_reach_their_goals(
    sitl_factory: Any, tmp_path: Path, goal: str, start: str
) -> None:
    sc = scenario_file(tmp_path, goal, start)
    r = fly(sitl_factory, tmp_path, sc)
    assert r["goal_reached"] is True, r
    assert r["final_error_m"] < 0.02
    if "-0.5]" in goal and "-0.5]" in start:  # level moves keep the PWM bound unused
        assert r["saturated_time_s"] == [0.0, 0.0, 0.0, 0.0]
    # A height change is PWM-bound: the plan uses the whole range (rho = 1), so feedback
    # clips briefly at the top (climb) or at zero (the deceleration's free fall).


def test_goal_from_a_ground_station_is_flown(sitl_factory: Any, tmp_path: Path) -> None:
    sc = scenario_file(tmp_path, "[0.0, 0.0, -0.5]", extra="")
    sc.write_text(
        sc.read_text()
        .replace("duration_s = 12.0", "duration_s = 30.0")
        .replace("start_at_s = 2.0", "start_at_s = 100.0")
    )
    # Real time, so that the ground station acts during the flight as a person would.
    plant = sitl_factory("--scenario", str(sc), "--realtime")
    result = tmp_path / "result.json"
    proc = companion(
        plant.port,
        result,
        "--scenario",
        str(sc),
        "--gcs",
        "udpin:127.0.0.1:0",
        "--realtime",
        "--duration-s",
        "12",
    )
    assert proc.stdout is not None
    line = proc.stdout.readline()
    gcs_port = int(line.rsplit(":", 1)[1])
    gcs = Client(gcs_port, system=255, component=190)
    gcs.mav.heartbeat_send(6, 8, 0, 0, 4)
    assert gcs.recv("HEARTBEAT", 10.0) is not None
    mask = 0b0000_1111_1111_1000  # position only
    gcs.mav.set_position_target_local_ned_send(
        0, 1, 1, 1, mask, 0.0, 0.0, 2.0, 0, 0, 0, 0, 0, 0, 0, 0
    )  # below the ground: refused
    refused = gcs.recv("STATUSTEXT", 10.0)
    assert refused is not None and refused.text.startswith("goal refused")
    gcs.mav.set_position_target_local_ned_send(
        0, 1, 1, 1, mask, 0.8, -0.6, -0.9, 0, 0, 0, 0, 0, 0, 0, 0
    )
    accepted = gcs.recv("STATUSTEXT", 10.0)
    assert accepted is not None and accepted.text.startswith("goal accepted"), accepted
    target = gcs.recv("POSITION_TARGET_LOCAL_NED", 10.0)
    assert target is not None
    w_hat = {gcs.recv("NAMED_VALUE_FLOAT", 10.0).name for _ in range(8)}
    assert {"W_HAT1", "W_HAT2", "W_HAT3", "W_HAT4"} <= w_hat  # the FDD's estimates
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    r = json.loads(result.read_text())
    assert r["goal_reached"] is True and r["final_error_m"] < 0.02
    gcs.close()


def run_through_relay(
    sitl_factory: Any, tmp_path: Path, drop: Any, seed: str = "3"
) -> tuple[Relay, dict[str, Any], Any]:
    relay, result, plant = fly_through_relay(
        sitl_factory,
        tmp_path,
        PAPER,
        "--duration-s",
        "8",
        "--mode",
        "nominal",
        plant_args=("--seed", seed, "--no-faults"),
        name=f"r{time.monotonic_ns()}",
        drop=drop,
    )
    assert relay is not None
    return relay, result, plant


def test_lockstep_runs_give_identical_commands(sitl_factory: Any, tmp_path: Path) -> None:
    a, _, _ = run_through_relay(sitl_factory, tmp_path, lambda k: False)
    b, _, _ = run_through_relay(sitl_factory, tmp_path, lambda k: False)
    # A resend (an answer later than 50 ms of wall time, on a loaded machine) repeats a
    # command, time stamp and all; the flight is the sequence of distinct commands.
    flown_a, flown_b = list(dict.fromkeys(a.commands)), list(dict.fromkeys(b.commands))
    assert len(flown_a) == 1600
    assert flown_a == flown_b
    c, _, _ = run_through_relay(sitl_factory, tmp_path, lambda k: False, seed="4")
    assert list(dict.fromkeys(c.commands)) != flown_a  # other sensor noise, other commands


def test_lost_answers_are_recovered_without_stepping_twice(
    sitl_factory: Any, tmp_path: Path
) -> None:
    clean, _, _ = run_through_relay(sitl_factory, tmp_path, lambda k: False)
    lossy, r, plant = run_through_relay(sitl_factory, tmp_path, lambda k: k % 97 == 13)
    assert lossy.dropped > 10
    assert r["resends"] >= lossy.dropped - 2  # a dropped heartbeat answer needs no resend
    assert "stopped after 1600 steps" in plant.stderr
    assert f"duplicate_cmd={r['resends']}" in plant.stderr
    unique = list(dict.fromkeys(lossy.commands))
    assert unique == clean.commands  # same commands, in order, as without losses


def test_a_10_ms_control_period_is_flown_at_that_period(sitl_factory: Any, tmp_path: Path) -> None:
    """The period comes from the scenario on both sides (it once was 5 ms in the companion)."""
    sc = tmp_path / "slow.toml"
    sc.write_text(
        'name = "slow"\nduration_s = 4.0\n[vehicle]\ncontrol_period_s = 0.01\n'
        "[mission]\ngoal_ned_m = [0.3, 0.0, -0.5]\nstart_at_s = 1.0\n"
    )
    r = fly(sitl_factory, tmp_path, sc, "--mode", "nominal")
    assert r["steps"] == 400 and r["resends"] == 0
    assert r["goal_reached"] is True and r["final_error_m"] < 0.02


def test_a_period_that_is_not_whole_milliseconds_is_refused(tmp_path: Path) -> None:
    from companion import scenario
    from companion.errors import ConfigError

    with pytest.raises(ConfigError, match="control_period_s must be a whole number of milli"):
        scenario.parse({"model": {"control_period_s": 0.0025}})
