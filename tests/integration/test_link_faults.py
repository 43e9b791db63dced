"""A lossy, late link between the real processes (issue 11), through the impairing relay:
missing samples are not evidence of a motor fault, and the companion says when the link
is too poor to diagnose; a real fault on a link that is only somewhat lossy is still found;
in lockstep, loss and duplication neither deadlock nor step twice."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from tests.integration.conftest import ROOT, fly_through_relay
from tests.integration.relay import Impairment

PAPER = ROOT / "scenarios" / "paper-fig8.toml"  # 30 % on motor 2 at 6 s, in the move


def test_a_very_poor_link_raises_no_false_alarm(sitl_factory: Any, tmp_path: Path) -> None:
    relay, r, _ = fly_through_relay(
        sitl_factory,
        tmp_path,
        PAPER,
        *("--mode", "ftc+replan", "--realtime", "--duration-s", "10"),
        plant_args=("--realtime", "--no-faults"),
        impairment=Impairment(loss=0.4, jitter_s=0.03, seed=2),
    )
    assert relay is not None and relay.dropped > 800  # about 40 % of ~2,400 datagrams
    assert r["detected_at_s"] is None and r["diagnoses"] == [], r  # no false fault
    # (whether the vehicle stays in control at this delay is the control loop's business:
    # docs/RELIABILITY.md has the curve)


def test_a_real_fault_on_a_lossy_link_is_still_diagnosed(sitl_factory: Any, tmp_path: Path) -> None:
    relay, r, _ = fly_through_relay(
        sitl_factory,
        tmp_path,
        PAPER,
        *("--mode", "ftc+replan", "--realtime", "--duration-s", "12"),
        plant_args=("--realtime",),
        impairment=Impairment(loss=0.2, jitter_s=0.01, seed=3),
    )
    assert relay is not None and relay.dropped > 500
    assert r["diagnosed_motor"] == 2 and abs(r["loss_estimate"] - 0.3) < 0.08, r
    assert 6.0 < r["detected_at_s"] < 6.0 + 2.0


def test_lockstep_survives_loss_and_duplication_without_stepping_twice(
    sitl_factory: Any, tmp_path: Path
) -> None:
    relay, r, plant = fly_through_relay(
        sitl_factory,
        tmp_path,
        PAPER,
        *("--mode", "nominal", "--duration-s", "3"),
        plant_args=("--no-faults",),
        impairment=Impairment(loss=0.1, duplicate=0.1, seed=4),
    )
    assert relay is not None and r["steps"] == 600 and r["resends"] > 0
    assert "stopped after 600 steps" in plant.stderr  # each period stepped exactly once
