"""Re-planning, second faults and faults that change, over UDP between the real processes
(issue 9). Saturation is read from the raw SERVO_OUTPUT_RAW frames a relay saw."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from mcap.reader import make_reader

from companion.log.replay import rerun
from companion.model import ModelParams
from tests.integration.conftest import ROOT, fly, fly_through_relay

PAPER_LAB = ROOT / "scenarios" / "paper-lab.toml"
PERIOD_S = 0.005
TOP_US = 2000  # 0.05 normalised: the PWM limit


def saturated_s(
    commands: list[tuple[int, tuple[int, int, int, int]]], motor: int, after_s: float
) -> float:
    """Time the relay saw ``motor`` commanded at its limit from ``after_s`` on."""
    return PERIOD_S * sum(
        1 for t_us, pwm in commands if t_us / 1e6 >= after_s and pwm[motor - 1] >= TOP_US
    )


def decisions(log: Path) -> list[dict[str, Any]]:
    with open(log, "rb") as f:
        return [
            json.loads(m.data)
            for _, _, m in make_reader(f).iter_messages(topics=["/companion/decision"])
        ]


def test_paper_lab_in_the_three_fault_modes(sitl_factory: Any, tmp_path: Path) -> None:
    runs = {}
    for mode in ("passive", "ftc", "ftc+replan"):
        log = tmp_path / f"{mode}.mcap"
        relay, r, _ = fly_through_relay(
            sitl_factory,
            tmp_path,
            PAPER_LAB,
            "--mode",
            mode,
            "--duration-s",
            "20",
            "--record",
            str(log),
            name=mode,
        )
        assert relay is not None
        runs[mode] = (relay.commands, r, log)
    for commands, r, _ in runs.values():
        assert r["saturated_time_s"][1] == pytest.approx(saturated_s(commands, 2, 0.0), abs=0.02)
    passive, ftc, replan = (runs[m][1] for m in ("passive", "ftc", "ftc+replan"))
    # The paper's Figs. 5 and 7: without re-planning the damaged motor saturates for most of
    # a second, and in ftc well after t_r.
    assert saturated_s(runs["passive"][0], 2, 0.0) > 0.5
    assert passive["t_r_s"] is None and passive["saturated_after_tr_s"] is None
    for r in (ftc, replan):
        assert r["t_r_s"] == pytest.approx(r["diagnosed_at_s"], abs=0.006)
    after_ftc = saturated_s(runs["ftc"][0], 2, ftc["t_r_s"])
    assert ftc["saturated_after_tr_s"][1] == pytest.approx(after_ftc, abs=0.02) and after_ftc > 0.2
    # Fig. 8: (28) fails at t_r, the reference is re-planned from where the vehicle is, and
    # motor 2 never reaches its limit again (not one SERVO_OUTPUT_RAW at 2000 us after t_r).
    assert saturated_s(runs["ftc+replan"][0], 2, replan["t_r_s"]) == 0.0
    assert replan["saturated_after_tr_s"] == [0.0, 0.0, 0.0, 0.0]
    assert replan["replanned"] is True and replan["goal_reached"] is True
    assert replan["t_frep_s"] is not None and ftc["goal_reached"] is True
    said = [d for d in decisions(runs["ftc+replan"][2]) if d["kind"] in ("continue", "replan")]
    assert len(said) == 1 and said[0]["kind"] == "replan", said
    assert "(28) fails: motor 2 upper" in said[0]["text"]
    cert = said[0]["certificate"]
    assert cert["pwm_reserve"][1] > 0.0 and cert["yaw_shift_max"] > 0.0
    assert min(cert["margins"].values()) >= 0.0
    # What the allocation gave up instead: yaw torque, for a while, and the yaw it cost.
    assert replan["yaw_given_up_s"] > 0.0 and replan["peak_yaw_deg"] < 60.0


def fault_scenario(tmp_path: Path, faults: str, duration_s: float, mass_kg: float = 1.4) -> Path:
    p = tmp_path / "faults.toml"
    p.write_text(
        f'name = "f"\nduration_s = {duration_s}\n[vehicle]\nmass_kg = {mass_kg}\n'
        "[mission]\nstart_ned_m = [0.0, 0.0, -0.5]\ngoal_ned_m = [-1.5, 0.0, -0.5]\n"
        "start_at_s = 5.0\ntheta_max_deg = 30.0\nphi_max_deg = 30.0\nrho = 0.9\n" + faults
    )
    return p


def test_a_mid_move_fault_is_replanned_from_the_measured_state(
    sitl_factory: Any, tmp_path: Path
) -> None:
    """1.4 kg, 30 deg, rho 0.9; motor 1 loses 30 % a quarter into the move (t_f 1.744 s)."""
    sc = fault_scenario(tmp_path, "[[faults]]\nmotor = 1\nloss = 0.3\nat_s = 5.436\n", 20.0)
    log = tmp_path / "replan.mcap"
    relay, r, _ = fly_through_relay(
        sitl_factory, tmp_path, sc, "--mode", "ftc+replan", "--record", str(log), name="r"
    )
    relay_ftc, _, _ = fly_through_relay(sitl_factory, tmp_path, sc, "--mode", "ftc", name="f")
    assert relay is not None and relay_ftc is not None
    replan = [d for d in decisions(log) if d["kind"] == "replan"]
    assert len(replan) == 1 and r["replanned"] is True and r["goal_reached"] is True
    cert = replan[0]["certificate"]
    # From the vehicle's state: directly (the plan has the grace) or the paper's way (the
    # least-snap stop from the vehicle's state has it, and the event says what it keeps).
    if "(paper)" in replan[0]["text"]:
        assert "; stop " in replan[0]["text"] and cert["grace_s"] == 0.0
    else:
        assert cert["grace_s"] == pytest.approx(0.2)
    # The certificate says what it kept for the feedback and what error it saw at t_r.
    # 0.06 of the range, but no more than half of what motor 1 has above hover (this case)
    top = cert["rho"] * cert["gamma"][0] * 0.05
    kept = min(0.06 * top, 0.5 * (top - ModelParams(mass_kg=1.4).hover_pwm_norm))
    assert kept < 0.06 * top and cert["pwm_reserve"][0] == pytest.approx(kept, rel=1e-6)
    assert cert["feedback"]["position_error_m"] > 0.0
    assert min(cert["margins"].values()) >= 0.0
    # Less time at the damaged motor's limit after t_r than without re-planning.
    t_r = r["t_r_s"]
    assert saturated_s(relay.commands, 1, t_r + 0.2) < saturated_s(relay_ftc.commands, 1, t_r + 0.2)


def test_a_second_fault_is_diagnosed_and_compensated_too(sitl_factory: Any, tmp_path: Path) -> None:
    faults = (
        "[[faults]]\nmotor = 2\nloss = 0.25\nat_s = 2.0\n"
        "[[faults]]\nmotor = 3\nloss = 0.2\nat_s = 3.5\n"
    )
    sc = fault_scenario(tmp_path, faults, 5.0)
    log = tmp_path / "two.mcap"
    r = fly(sitl_factory, tmp_path, sc, "--mode", "ftc", "--record", str(log))
    # The compensation follows: Γ̂ for motor 2 first, then for motors 2 and 3.
    ftc_on = [d["text"] for d in decisions(log) if d["kind"] == "ftc_on"]
    assert len(ftc_on) == 2
    g1 = [float(v) for v in ftc_on[0].split("gamma_hat ")[1].split(", ")]
    g2 = [float(v) for v in ftc_on[1].split("gamma_hat ")[1].split(", ")]
    assert g1[1] == pytest.approx(0.75, abs=0.05) and g1[2] == 1.0
    assert g2[1] == pytest.approx(0.75, abs=0.05) and g2[2] == pytest.approx(0.8, abs=0.05)
    first, second = r["diagnoses"][:2]
    assert set(first["losses"]) == {"2"} and first["losses"]["2"] == pytest.approx(0.25, abs=0.05)
    assert set(second["losses"]) == {"2", "3"}
    assert second["losses"]["3"] == pytest.approx(0.2, abs=0.05)
    assert 3.5 < second["t_detect_s"] < 4.0
    assert r["detected_at_s"] == first["t_detect_s"]  # the first fault's, as before


def test_a_growing_and_an_intermittent_fault_are_followed(
    sitl_factory: Any, tmp_path: Path
) -> None:
    ramp = fault_scenario(
        tmp_path,
        '[[faults]]\nmotor = 3\nloss = 0.3\nat_s = 1.0\nprofile = "ramp"\nramp_s = 3.0\n',
        6.0,
    )
    r = fly(sitl_factory, tmp_path, ramp, "--mode", "ftc", name="ramp")
    losses = [d["losses"].get("3", 0.0) for d in r["diagnoses"]]
    assert len(losses) >= 2 and losses[0] < 0.2 and losses[-1] > 0.22  # followed, within 0.08
    blink = fault_scenario(
        tmp_path,
        '[[faults]]\nmotor = 4\nloss = 0.3\nat_s = 1.0\nprofile = "intermittent"\n'
        "period_s = 2.0\nduty = 0.5\n",
        4.9,
    )
    r = fly(sitl_factory, tmp_path, blink, "--mode", "ftc", name="blink")
    named = [tuple(sorted(d["losses"])) for d in r["diagnoses"]]
    assert named[:4] == [("4",), (), ("4",), ()]  # on at 1 s, off at 2 s, on at 3 s, off at 4 s


def test_in_real_time_the_decision_is_made_beside_the_loop(
    sitl_factory: Any, tmp_path: Path
) -> None:
    """The two processes on the wall clock: the companion flies on while its decision runs
    in a worker process, and takes the re-plan, made on the state at t_r, when it is ready;
    the route after the goal has its legs planned there too (Mission.plan_next_beside)."""
    log, routed = tmp_path / "rt.mcap", tmp_path / "paper-lab-route.toml"
    route = "waypoints_ned_m = [[-1.5, 0.8, -0.7], [-0.5, 0.8, -0.5]]\n"
    routed.write_text(PAPER_LAB.read_text().replace("[mission]\n", "[mission]\n" + route))
    r = fly(
        sitl_factory,
        tmp_path,
        routed,
        "--mode",
        "ftc+replan",
        "--realtime",
        "--duration-s",
        "15",
        "--record",
        str(log),
        plant_args=("--realtime",),
    )
    said = [d for d in decisions(log) if d["kind"] in ("continue", "replan")]
    assert said and said[0]["kind"] == "replan", said
    first = said[0]
    assert "(28) fails: motor 2 upper" in first["text"]
    t_r = r["t_r_s"]
    assert f"[on the state at {t_r:.3f}s, in force " in first["text"]
    assert r["replanned"] is True and min(first["certificate"]["margins"].values()) >= 0.0
    legs = [d for d in decisions(log) if d["text"].startswith("plan (mission item")]
    assert [d["text"][:20] for d in legs] == ["plan (mission item 0", "plan (mission item 1"]
    assert all(d["t_s"] > t_r and min(d["certificate"]["margins"].values()) >= 0 for d in legs)
    # Offline, the re-run takes each decision in the period the flight took it, and plans
    # each leg in its period: the same legs.
    assert rerun(log).differences == []


def test_a_40_percent_loss_mid_move_gives_up_thrust_not_the_damaged_motor(
    sitl_factory: Any, tmp_path: Path
) -> None:
    """1.4 kg, 30 deg: motor 1 loses 40 % a quarter into the move; it then has 0.0014 above
    hover. Past the yaw limit, what the yaw shift cannot give comes off the thrust (the
    vehicle sinks a little) instead of clipping motor 1 (1.49 s at its limit after
    t_r + 0.2 s before that, in the re-planning sweep)."""
    sc = fault_scenario(tmp_path, "[[faults]]\nmotor = 1\nloss = 0.4\nat_s = 5.436\n", 20.0)
    log = tmp_path / "replan.mcap"
    relay, r, _ = fly_through_relay(
        sitl_factory, tmp_path, sc, "--mode", "ftc+replan", "--record", str(log), name="r"
    )
    assert relay is not None
    assert r["replanned"] is True and r["goal_reached"] is True and not r["crashed"]
    assert saturated_s(relay.commands, 1, r["t_r_s"] + 0.2) == 0.0
    assert r["thrust_given_up_s"] > 0.0 and r["yaw_given_up_s"] > 0.0
    with open(log, "rb") as f:
        shifts = [
            json.loads(m.data)["thrust_shift"]
            for _, _, m in make_reader(f).iter_messages(topics=["/companion/control"])
        ]
    assert max(shifts) > 0.0 and min(shifts) == 0.0
    assert sum(s > 0.0 for s in shifts) * PERIOD_S == pytest.approx(r["thrust_given_up_s"])
    assert rerun(log).identical  # the allocation's new stage replays exactly


def test_a_vehicle_tilted_past_what_its_motor_holds_is_levelled_first(
    sitl_factory: Any, tmp_path: Path
) -> None:
    """1.4 kg, 30 deg, 0.5 m up: motor 1 loses 40 % as the move starts. At t_r the vehicle
    is pitched 38 deg and sinking, and the state alone needs more of motor 1 than it has:
    no re-plan can start there. Continuing, it hit the ground (the crash rule fired; ftc
    misses the goal too). Levelled first at the height it had, then stopped and re-planned
    from where it is, it reaches the goal without touching the ground, motor 1 never at
    its limit after t_r + 0.2 s."""
    sc = fault_scenario(tmp_path, "[[faults]]\nmotor = 1\nloss = 0.4\nat_s = 5.0\n", 20.0)
    log = tmp_path / "replan.mcap"
    relay, r, _ = fly_through_relay(
        sitl_factory, tmp_path, sc, "--mode", "ftc+replan", "--record", str(log), name="r"
    )
    assert relay is not None
    assert r["goal_reached"] is True and not r["crashed"] and r["replanned"] is True
    assert saturated_s(relay.commands, 1, r["t_r_s"] + 0.2) == 0.0
    # The motors were never cut: every command after t_r keeps the vehicle up.
    assert all(sum(pwm) > 4000 for t_us, pwm in relay.commands if t_us / 1e6 > r["t_r_s"])
    said = [d for d in decisions(log) if d["kind"] in ("continue", "replan", "recover")]
    assert [d["kind"] for d in said] == ["recover", "replan"], said
    assert "the current state already needs PWM" in said[0]["text"]
    assert said[0]["t_s"] == pytest.approx(r["t_r_s"])
    assert "(levelled" in said[1]["text"] and said[1]["t_s"] > r["t_r_s"]
    assert min(said[1]["certificate"]["margins"].values()) >= 0.0  # the plan under (30)
    with open(log, "rb") as fh:
        heights = [
            -json.loads(m.data)["pos_ned_m"][2]
            for _, _, m in make_reader(fh).iter_messages(topics=["/vehicle/state"])
            if json.loads(m.data)["t_s"] > r["t_r_s"]
        ]
    assert 0.1 < min(heights) < 0.45  # it sank before it was level, but never to the ground
    assert rerun(log).identical  # levelling and its decisions replay exactly
    _, f, _ = fly_through_relay(sitl_factory, tmp_path, sc, "--mode", "ftc", name="f")
    assert f["goal_reached"] is False
