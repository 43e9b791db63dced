"""The companion's scenario tables: defaults, overrides, and one-line errors naming the field."""

from pathlib import Path

import pytest

from companion import scenario
from companion.decision import StopKind, Strategy
from companion.errors import ConfigError
from companion.replan_config import AllocationKind

ROOT = Path(__file__).resolve().parents[2]


def test_shipped_scenarios_parse() -> None:
    paper = scenario.load(ROOT / "scenarios" / "paper-fig8.toml")
    assert paper.mission.goal_ned_m == (-1.5, 0.0, -0.5) and paper.mode is scenario.Mode.FTC_REPLAN
    sat = scenario.load(ROOT / "scenarios" / "saturating.toml")
    assert sat.mission.theta_max_deg == 35.0 and sat.mission.rho == 0.9
    lab = scenario.load(ROOT / "scenarios" / "paper-lab.toml")
    assert lab.model.mass_kg == 1.6 and lab.mission.theta_max_deg == 15.0
    assert lab.replan.pwm_reserve == 0.06 and lab.replan.stop is StopKind.LEAST_SNAP


def test_replanning_settings() -> None:
    sc = scenario.parse({"companion": {"pwm_reserve": 0.05, "stop": "damped"}})
    assert sc.replan.pwm_reserve == 0.05 and sc.replan.stop is StopKind.DAMPED
    assert sc.replan.allocation is AllocationKind.YAW_LAST and sc.replan.yaw_shift_share == 0.02
    assert sc.replan.yaw_limit_deg == 90.0
    sc = scenario.parse(
        {"companion": {"allocation": "paper", "yaw_shift_share": 0.0, "yaw_limit_deg": 30}}
    )
    assert sc.replan.allocation is AllocationKind.PAPER and sc.replan.yaw_shift_share == 0.0
    assert sc.replan.yaw_limit_deg == 30.0


def test_model_defaults_to_vehicle_and_tables_override() -> None:
    sc = scenario.parse(
        {
            "vehicle": {"mass_kg": 1.6},
            "companion": {
                "replan": "paper",
                "ftc_delay_s": 0.5,
                "fdd": {"threshold": 0.1, "q_w_per_step": 0.004},
            },
        }
    )
    assert sc.model.mass_kg == 1.6
    assert sc.replan.strategy is Strategy.PAPER and sc.ftc_delay_s == 0.5
    assert sc.diagnosis.threshold == 0.1 and sc.ukf.q_w_per_step == 0.004
    assert scenario.parse({"vehicle": {"mass_kg": 1.6}, "model": {}}).model.mass_kg == 1.4


@pytest.mark.parametrize(
    ("data", "needle"),
    [
        ({"mission": {"goal_ned_m": [0, 0, 1]}}, "[mission] goal_ned_m down must be <= 0"),
        ({"mission": {"theta_max_deg": 95}}, "[mission] theta_max_deg must be in (0, 90)"),
        ({"mission": {"rho": 0}}, "[mission] rho must be in (0, 1]"),
        ({"mission": {"goal": [0, 0, 0]}}, "[mission] unknown field 'goal'"),
        ({"companion": {"mode": "fast"}}, "[companion] mode must be one of"),
        ({"companion": {"replan": "never"}}, "[companion] replan must be one of"),
        ({"companion": {"fdd": {"threshold": -1}}}, "[companion.fdd] threshold must be a positive"),
        (
            {"companion": {"fdd": {"persistence_steps": 2.5}}},
            "persistence_steps must be an integer",
        ),
        ({"companion": {"fdd": {"thresh": 1}}}, "[companion.fdd] unknown field 'thresh'"),
        ({"companion": {"lqr": {"q_state": [1, 2]}}}, "[companion.lqr] q_state must be 12"),
        ({"companion": {"bumpless": "yes"}}, "[companion] bumpless must be true or false"),
        ({"companion": {"pwm_reserve": 1.0}}, "[companion] pwm_reserve must be in [0, 1)"),
        ({"companion": {"stop": "fast"}}, "[companion] stop must be one of least-snap, damped"),
        (
            {"companion": {"allocation": "pseudo-inverse"}},
            "[companion] allocation must be one of yaw-last, paper",
        ),
        ({"companion": {"yaw_shift_share": -0.1}}, "[companion] yaw_shift_share must be in [0, 1)"),
        ({"companion": {"yaw_limit_deg": 200}}, "[companion] yaw_limit_deg must be in [0, 180]"),
        ({"model": {"mass_kg": "x"}}, "[model] mass_kg must be a number"),
        ({"duration_s": -1}, "duration_s must be > 0"),
    ],
)
def test_bad_fields_are_named(data: dict, needle: str) -> None:  # type: ignore[type-arg]
    with pytest.raises(ConfigError) as err:
        scenario.parse(data)
    assert needle in str(err.value) and "\n" not in str(err.value)
