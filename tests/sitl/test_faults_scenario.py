"""Fault profiles and sources, and scenario validation with errors that name the field."""

from pathlib import Path

import pytest

from sitl import faults, scenario
from sitl.errors import ConfigError
from sitl.faults import FaultProfile, ScheduledFault

ROOT = Path(__file__).resolve().parents[2]


def test_step_ramp_intermittent_profiles() -> None:
    step = ScheduledFault(2, 0.3, 1.0)
    assert step.loss_at(0.999) == 0.0
    assert step.loss_at(1.0) == 0.3
    ramp = ScheduledFault(1, 0.4, 1.0, FaultProfile.RAMP, ramp_s=2.0)
    assert ramp.loss_at(2.0) == pytest.approx(0.2)
    assert ramp.loss_at(5.0) == 0.4
    inter = ScheduledFault(3, 0.5, 0.0, FaultProfile.INTERMITTENT, period_s=1.0, duty=0.25)
    assert inter.loss_at(0.1) == 0.5
    assert inter.loss_at(0.5) == 0.0
    assert inter.loss_at(1.1) == 0.5


def test_sources_compose_on_remaining_effectiveness() -> None:
    sched = faults.scheduled_losses((ScheduledFault(2, 0.3, 0.0), ScheduledFault(2, 0.5, 0.0)), 1.0)
    assert sched[1] == pytest.approx(1 - 0.7 * 0.5)
    params = faults.param_losses(0b0110, 0.8, [0.0, 0.0, 0.0, 0.25])
    assert params == pytest.approx([0.0, 0.2, 0.2, 0.25])
    gamma = faults.combine_gamma(sched, params, [0.0, 0.0, 1.0, 0.0])
    assert gamma == pytest.approx((1.0, 0.35 * 0.8, 0.0, 0.75))


def test_shipped_paper_scenario_parses() -> None:
    sc = scenario.load(ROOT / "scenarios" / "paper-fig8.toml")
    assert sc.name == "paper-fig8"
    assert sc.faults == (ScheduledFault(2, 0.3, 6.0),)
    assert sc.start_ned_m == (0.0, 0.0, -0.5)


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("bogus = 1", "unknown top-level field 'bogus'"),
        ("seed = -3", "seed must be a non-negative integer"),
        ("[vehicle]\nmass_kg = 'heavy'", "[vehicle] mass_kg must be a number"),
        ("[vehicle]\nmass = 1.0", "[vehicle] unknown field 'mass'"),
        ("[vehicle]\nmass_kg = -1.0", "[vehicle] mass_kg must be a positive"),
        (
            "[[faults]]\nmotor = 5\nloss = 0.3\nat_s = 1.0",
            "faults[0].motor must be an integer 1..4",
        ),
        ("[[faults]]\nmotor = 1\nloss = 1.3\nat_s = 1.0", "faults[0].loss must be in [0, 1]"),
        ("[[faults]]\nmotor = 1\nat_s = 1.0", "faults[0]: missing field 'loss'"),
        ("[[faults]]\nmotor = 1\nloss = 0.1\nat_s = 1.0\nprofile = 'wobble'", "faults[0].profile"),
        ("[[faults]]\nmotor=1\nloss=0.1\nat_s=1.0\nprofile='ramp'", "faults[0].ramp_s must be > 0"),
        ("[mission]\nstart_ned_m = [0, 0]", "[mission] start_ned_m must be three finite numbers"),
        ("[mission]\nstart_ned_m = [0, 0, 1.0]", "down must be <= 0"),
        ("[sensors]\nposition_noise_m = -1", "[sensors] position_noise_m"),
        ("[sitl]\nfailsafe = 'pray'", "[sitl] failsafe must be one of"),
        ("this is = = not toml", "not valid TOML"),
    ],
)
def test_bad_scenarios_name_the_field(tmp_path: Path, text: str, needle: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ConfigError) as err:
        scenario.load(path)
    message = str(err.value)
    assert needle in message
    assert "\n" not in message
