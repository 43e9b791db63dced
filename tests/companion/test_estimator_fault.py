"""A numerical failure of the UKF in flight (issue 11): the filter resets, the event is
logged, and the control goes on: the plant and the companion's core in one process."""

from __future__ import annotations

import numpy as np

from companion.core import CompanionCore
from companion.events import EventKind
from companion.scenario import CompanionScenario, MissionSpec, Mode
from companion.state import POSITION, state_vector
from sitl.plant import Plant
from sitl.scenario import PlantScenario


def test_a_broken_filter_resets_and_the_flight_goes_on() -> None:
    sc = CompanionScenario(mode=Mode.FTC_REPLAN, mission=MissionSpec(start_at_s=1.0))
    plant = Plant(PlantScenario(), np.random.default_rng(1))
    core = CompanionCore(sc)
    resets, x = [], np.zeros(12)
    while plant.t_s < 6.0:
        m = plant.measure()
        x = state_vector(m.pos_xyz_m, m.vel_xyz_mps, m.euler_rad, m.rates_radps)
        if abs(plant.t_s - 0.5) < 1e-9:
            core.estimator.ukf.P[:] = np.nan  # a numerical failure, as from an overflow
        out = core.step(plant.t_s, x)
        resets += [e for e in out.events if e.kind is EventKind.ESTIMATOR_RESET]
        assert np.all(np.isfinite(out.pwm_norm))
        p1, p2, p3, p4 = (float(u) for u in out.pwm_norm)
        plant.step((p1, p2, p3, p4))
    assert len(resets) == 1 and resets[0].t_s == 0.5 and "FDD reset" in resets[0].text
    assert core.estimator.resets == 1 and core.diagnoser.diagnosis is None  # no false fault
    goal = np.array([-1.5, 0.0, 0.5])  # MissionSpec's default goal, in the paper's frame
    assert np.linalg.norm(x[POSITION] - goal) < 0.05  # flown there all the same
