"""The simulated vehicle: physics, fault sources and sensors, with no I/O.

Time is kept as integer microseconds so that lockstep runs are bit-identical and
the 200 Hz grid never drifts.
"""

from __future__ import annotations

import numpy as np

from sitl import dynamics, faults
from sitl.dynamics import PlantState, Quad
from sitl.frames import ned_to_xyz
from sitl.scenario import PlantScenario
from sitl.sensors import Measurement, measure


class Plant:
    """The Qball-X4 with its fault sources; advances by one control period per :meth:`step`."""

    def __init__(self, scenario: PlantScenario, rng: np.random.Generator) -> None:
        self.scenario = scenario
        self.params = scenario.vehicle
        self.step_us = round(self.params.control_period_s * 1e6)
        self.t_us = 0
        x, y, z = ned_to_xyz(*scenario.start_ned_m)
        self.state: PlantState = dynamics.hover_state(self.params, x, y, z)
        self.on_ground = False
        self._rng = rng
        self.param_loss = [0.0] * faults.N_MOTORS
        self.inject_loss = [0.0] * faults.N_MOTORS
        self._sources_version = 0
        self._gamma_key: tuple[int, int] | None = None
        self._gamma: Quad = (1.0, 1.0, 1.0, 1.0)

    @property
    def t_s(self) -> float:
        return self.t_us / 1e6

    def gamma(self) -> Quad:
        """Remaining effectiveness of each motor now, all fault sources composed (cached)."""
        key = (self.t_us, self._sources_version)
        if key != self._gamma_key:
            sched = faults.scheduled_losses(self.scenario.faults, self.t_s)
            self._gamma = faults.combine_gamma(sched, self.param_loss, self.inject_loss)
            self._gamma_key = key
        return self._gamma

    def true_loss(self) -> Quad:
        g = self.gamma()
        return (1.0 - g[0], 1.0 - g[1], 1.0 - g[2], 1.0 - g[3])

    def step(self, pwm_norm: Quad) -> None:
        """Integrate one control period with the command held (RK4), then the ground contact."""
        s = dynamics.rk4_step(
            self.state, pwm_norm, self.gamma(), self.params, self.params.control_period_s
        )
        self.state, self.on_ground = dynamics.apply_ground(s, self.state)
        self.t_us += self.step_us

    def measure(self) -> Measurement:
        """A noisy measurement of the current state (draws from the injected generator)."""
        return measure(self.state, self.scenario.sensors, self._rng)

    def set_param_faults(
        self, engine_fail_mask: int, engine_mul: float, per_motor: list[float]
    ) -> None:
        self.param_loss = faults.param_losses(engine_fail_mask, engine_mul, per_motor)
        self._sources_version += 1

    def inject(self, instance: int, off: bool) -> None:
        """PX4 ``MAV_CMD_INJECT_FAILURE`` on motors: instance 1..4, or 0 for all; OFF or OK."""
        targets = range(faults.N_MOTORS) if instance == 0 else [instance - 1]
        for i in targets:
            self.inject_loss[i] = 1.0 if off else 0.0
        self._sources_version += 1
