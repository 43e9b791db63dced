"""``qball-ftc plan`` as a user runs it: table, JSON, infeasible requests, bad arguments."""

import json
import subprocess
import sys

import pytest


def qball_ftc(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "companion.cli.main", *args],
        capture_output=True,
        text=True,
        timeout=60,
    )


def test_json_certificate_of_the_paper_move() -> None:
    r = qball_ftc("plan", "--from", "0,0,-0.5", "--to", "-1.5,0,-0.5", "--json")
    assert r.returncode == 0, r.stderr
    cert = json.loads(r.stdout)
    assert cert["t_f_s"] == pytest.approx(2.340, abs=5e-4)
    assert cert["binding"] == "pitch"
    assert len(cert["peak_pwm"]) == 4
    assert cert["peak_pitch_deg"] == pytest.approx(15.0)
    assert cert["peak_roll_deg"] == pytest.approx(0.0)


def test_loss_plans_under_30() -> None:
    r = qball_ftc(
        "plan",
        "--from",
        "0,0,-0.5",
        "--to",
        "-1.5,0,-0.5",
        "--theta-max-deg",
        "80",
        "--loss",
        "2:0.3",
        "--json",
    )
    cert = json.loads(r.stdout)
    assert cert["gamma"] == pytest.approx([1.0, 0.7, 1.0, 1.0])
    assert cert["pwm_upper_bound"][1] == pytest.approx(0.035)
    assert cert["binding"] == "motor 2 upper"
    assert max(cert["peak_pwm"]) <= 0.05 + 1e-12 and cert["peak_pwm"][1] == pytest.approx(0.035)


def test_table_is_readable() -> None:
    r = qball_ftc("plan", "--from", "0,0,-0.5", "--to", "-1.5,0,-0.5")
    assert r.returncode == 0
    assert "t_f        2.340 s   (binding: pitch" in r.stdout
    assert "motor   peak PWM" in r.stdout


def test_infeasible_request_says_why() -> None:
    r = qball_ftc("plan", "--from", "0,0,-0.5", "--to", "-1.5,0,-0.5", "--loss", "2:0.5")
    assert r.returncode == 1
    assert r.stderr.strip().splitlines() == [r.stderr.strip()]
    assert "infeasible" in r.stderr and "cannot hold hover" in r.stderr


@pytest.mark.parametrize(
    "args",
    [
        ["--from", "0,0", "--to", "1,1,1"],
        ["--from", "0,0,0", "--to", "1,1,1", "--loss", "5:0.1"],
        ["--from", "0,0,0", "--to", "1,1,1", "--rho", "nan"],
        ["--from", "0,0,0"],
        ["--from", "0,0,0", "--to", "1,1,1", "--theta-max-deg", "95"],
    ],
)
def test_bad_arguments_one_line(args: list[str]) -> None:
    r = qball_ftc("plan", *args)
    assert r.returncode == 2
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
