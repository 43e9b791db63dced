"""What the companion decided, as typed events (SPEC 3.5): kept for the log, sent as STATUSTEXT."""

from __future__ import annotations

import enum
from dataclasses import dataclass

from companion.planning.certificate import Certificate


class EventKind(enum.Enum):
    PLAN = "plan"  # a trajectory was planned (mission start, new goal)
    GOAL_ACCEPTED = "goal_accepted"
    GOAL_REFUSED = "goal_refused"
    FAULT_DETECTED = "fault_detected"
    FAULT_DIAGNOSED = "fault_diagnosed"
    FTC_ON = "ftc_on"  # compensation (31)-(34) applied from t_r
    CONTINUE = "continue"  # (28) holds over the remaining reference
    REPLAN = "replan"  # (28) fails (or the move had not started): a new reference
    RECOVER = "recover"  # no plan can start from the state: level the vehicle first
    ESTIMATOR_RESET = "estimator_reset"
    CRASH = "crash"  # the crash rule fired: motors cut for the rest of the flight
    LINK_QUALITY = "link_quality"  # too poor to diagnose, or good enough again
    PLANT_RESTARTED = "plant_restarted"  # its time went back: a fresh core from there
    PARAM = "param"  # a tunable set from the ground station
    COMMAND = "command"  # a ground station's command carried out (land, terminate)
    REQUEST_REFUSED = "request_refused"  # a ground station's request refused, with why
    MISSION = "mission"  # a mission stored, or complete
    WAYPOINT_REACHED = "waypoint_reached"  # a mission item reached (``seq``)
    LANDED = "landed"  # down after a landing: motors stopped


@dataclass(frozen=True)
class Event:
    t_s: float
    kind: EventKind
    text: str  # one line a person can read; the STATUSTEXT is its first 50 characters
    certificate: Certificate | None = None
    seq: int | None = None  # the mission item it is about, if any
