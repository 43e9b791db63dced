"""Plant telemetry into typed state, through the one frame conversion (SPEC 2.2).

The state vector is :mod:`companion.state`'s (the paper's order of (39), paper frame).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from companion.frames import mav_to_paper_euler, ned_to_xyz
from companion.link.codec import PLANT_COMPONENT, SYSTEM
from companion.state import state_vector


def state_from_frames(att: Any, pos: Any) -> np.ndarray:
    """The 12-state vector from one ATTITUDE and one LOCAL_POSITION_NED."""
    return state_vector(
        ned_to_xyz(pos.x, pos.y, pos.z),
        ned_to_xyz(pos.vx, pos.vy, pos.vz),
        mav_to_paper_euler(att.roll, att.pitch, att.yaw),
        mav_to_paper_euler(att.rollspeed, att.pitchspeed, att.yawspeed),
    )


@dataclass
class StateAssembler:
    """Pairs ATTITUDE and LOCAL_POSITION_NED of the same simulation time into a state.

    Frames from anything but the plant (system 1, component 1), or with a NaN/Inf
    field, are dropped and counted.
    """

    rejected: int = 0
    _att: dict[int, Any] = field(default_factory=dict)
    _pos: dict[int, Any] = field(default_factory=dict)

    def offer(self, msg: Any) -> tuple[int, np.ndarray] | None:
        """Feed one decoded message; returns ``(t_ms, state)`` when a pair completes."""
        kind = msg.get_type()
        if kind not in ("ATTITUDE", "LOCAL_POSITION_NED"):
            return None
        if msg.get_srcSystem() != SYSTEM or msg.get_srcComponent() != PLANT_COMPONENT:
            self.rejected += 1
            return None
        fields = (
            (msg.roll, msg.pitch, msg.yaw, msg.rollspeed, msg.pitchspeed, msg.yawspeed)
            if (kind == "ATTITUDE")
            else (msg.x, msg.y, msg.z, msg.vx, msg.vy, msg.vz)
        )
        if not all(map(math.isfinite, fields)):
            self.rejected += 1
            return None
        t_ms = msg.time_boot_ms
        mine, other = (self._att, self._pos) if kind == "ATTITUDE" else (self._pos, self._att)
        mine[t_ms] = msg
        if t_ms not in other:
            if len(mine) > 64:  # never let unmatched halves pile up
                mine.pop(next(iter(mine)))
            return None
        att, pos = self._att.pop(t_ms), self._pos.pop(t_ms)
        for d in (self._att, self._pos):
            for stale in [k for k in d if k < t_ms]:
                del d[stale]
        return t_ms, state_from_frames(att, pos)
