"""Active FTC over UDP between the two real processes (issue 5): FDD, FTC, re-planning."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from companion.log.reader import messages
from tests.integration.conftest import ROOT, fly, fly_through_relay

PAPER = ROOT / "scenarios" / "paper-fig8.toml"
SATURATING = ROOT / "scenarios" / "saturating.toml"
DETECT_WITHIN_S = 0.5  # 100 samples, the paper's figure
IDENTIFY_WITHIN_S = 2.0
LOSS_TOL = 0.05


def test_paper_fault_is_diagnosed_like_the_paper(sitl_factory: Any, tmp_path: Path) -> None:
    r = fly(sitl_factory, tmp_path, PAPER, "--mode", "ftc", "--duration-s", "20")
    assert r["fault_true"] == [{"motor": 2, "loss": 0.3, "at_s": 6.0}]
    assert 6.0 < r["detected_at_s"] <= 6.0 + DETECT_WITHIN_S
    assert r["diagnosed_motor"] == 2
    assert r["diagnosed_at_s"] <= 6.0 + IDENTIFY_WITHIN_S
    assert r["loss_estimate"] == pytest.approx(0.3, abs=LOSS_TOL)
    assert r["goal_reached"] is True


def short_scenario(tmp_path: Path, motor: int, loss: float, at_s: float) -> Path:
    p = tmp_path / "f.toml"
    p.write_text(
        f'name = "f"\nduration_s = {at_s + 2.5}\n[mission]\nstart_ned_m = [0.0, 0.0, -0.5]\n'
        f"goal_ned_m = [-1.5, 0.0, -0.5]\nstart_at_s = 1.0\n"
        f"[[faults]]\nmotor = {motor}\nloss = {loss}\nat_s = {at_s}\n"
    )
    return p


@pytest.mark.parametrize("onset", ["hover", "move"])
@pytest.mark.parametrize("loss", [0.15, 0.3, 0.4])
@pytest.mark.parametrize("motor", [1, 2, 3, 4])
def test_every_motor_and_loss_is_diagnosed(
    sitl_factory: Any, tmp_path: Path, motor: int, loss: float, onset: str
) -> None:
    at_s = 0.6 if onset == "hover" else 1.8  # the move runs from 1.0 s to 3.34 s
    r = fly(sitl_factory, tmp_path, short_scenario(tmp_path, motor, loss, at_s), "--mode", "ftc")
    assert r["detected_at_s"] is not None, r
    delay = r["detected_at_s"] - at_s
    assert 0.0 < delay <= DETECT_WITHIN_S
    assert r["diagnosed_motor"] == motor
    assert r["diagnosed_at_s"] - at_s <= IDENTIFY_WITHIN_S
    assert r["loss_estimate"] == pytest.approx(loss, abs=LOSS_TOL)


@pytest.mark.parametrize("seed", range(1, 9))
def test_no_false_alarm_without_faults(sitl_factory: Any, tmp_path: Path, seed: int) -> None:
    r = fly(
        sitl_factory,
        tmp_path,
        PAPER,
        "--mode",
        "ftc+replan",
        "--duration-s",
        "12",
        plant_args=("--no-faults", "--seed", str(seed)),
    )
    assert r["detected_at_s"] is None and r["diagnosed_motor"] is None
    assert r["replanned"] is False and r["goal_reached"] is True


def test_replanning_avoids_the_saturation_ftc_runs_into(sitl_factory: Any, tmp_path: Path) -> None:
    results = {
        mode: fly(sitl_factory, tmp_path, SATURATING, "--mode", mode)
        for mode in ("passive", "ftc", "ftc+replan")
    }
    ftc, replan = results["ftc"], results["ftc+replan"]
    assert ftc["saturated_time_s"][1] > 0.0  # the damaged motor
    assert replan["saturated_time_s"][1] == 0.0 and max(replan["peak_pwm"]) < 0.05
    assert replan["replanned"] is True and replan["goal_reached"] is True
    assert replan["t_f_s"] > 1.614  # planned under (30): slower than the nominal 1.614 s
    assert replan["t_frep_s"] == replan["t_f_s"] and ftc["t_frep_s"] is None
    for r in results.values():  # passive and ftc are reported, whatever they are
        assert isinstance(r["goal_reached"], bool) and r["diagnosed_motor"] == 2
    assert ftc["crashed"] is True and replan["crashed"] is False  # SPEC 4's crash rule


def test_decisions_and_commands_do_not_depend_on_ground_truth(
    sitl_factory: Any, tmp_path: Path
) -> None:
    runs = []
    for truth in ((), ("--no-truth",)):
        relay, result, _ = fly_through_relay(
            sitl_factory,
            tmp_path,
            SATURATING,
            "--mode",
            "ftc+replan",
            "--duration-s",
            "10",
            plant_args=truth,
            name=f"truth{len(truth)}",
        )
        assert relay is not None
        runs.append((list(dict.fromkeys(relay.commands)), result))  # a resend once (a stall)
    (with_truth, r1), (without, r2) = runs
    assert len(with_truth) == 2000 and with_truth == without
    keys = (
        "detected_at_s",
        "diagnosed_at_s",
        "diagnosed_motor",
        "loss_estimate",
        "replanned",
        "t_f_s",
        "t_frep_s",
    )
    assert {k: r1[k] for k in keys} == {k: r2[k] for k in keys}
    assert r1["fault_true"] and not r2["fault_true"]  # only the scoring saw the truth


def test_a_vehicle_that_lost_control_gets_its_motors_cut(sitl_factory: Any, tmp_path: Path) -> None:
    """SPEC 4's crash rule over UDP: saturating.toml in passive loses control; from the
    crash decision on, every SERVO_OUTPUT_RAW on the wire is 1000 us, the log holds the
    decision, and the flight is scored crashed."""
    log = tmp_path / "passive.mcap"
    relay, r, _ = fly_through_relay(
        sitl_factory, tmp_path, SATURATING, "--mode", "passive", "--record", str(log)
    )
    assert relay is not None and r["crashed"] is True and r["goal_reached"] is False
    (crash,) = [
        m.json() for m in messages(log, ("/companion/decision",)) if m.json()["kind"] == "crash"
    ]
    assert crash["text"].startswith("crash: motors cut (")
    t_crash_us = round(crash["t_s"] * 1e6)
    before = [pwm for t, pwm in relay.commands if t < t_crash_us]
    after = [pwm for t, pwm in relay.commands if t >= t_crash_us]
    assert before and any(p != (1000,) * 4 for p in before[-20:])  # it was still flying
    assert after and all(p == (1000,) * 4 for p in after)
