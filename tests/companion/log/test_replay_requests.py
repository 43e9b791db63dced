"""The replay asks a real-time log's requests in the order the companion polled them,
though one planned beside the loop is recorded only when answered."""

from __future__ import annotations

from companion.events import Event, EventKind
from companion.log.record import decision_record
from companion.log.replay import requests_by_period
from companion.requests import GoTo, Land, SetParam, to_record


def recorded(kind: str, t_s: float, text: str, request: object, index: int | None) -> dict:
    e = Event(t_s, EventKind.COMMAND, text)
    d = decision_record(e, kind, request.goal_ned_m if isinstance(request, GoTo) else None)
    if kind == "gcs_request":
        d["request"] = to_record(request)  # type: ignore[arg-type]
    return d if index is None else {**d, "request_index": index}


def test_a_request_planned_beside_the_loop_is_asked_before_those_polled_after_it() -> None:
    goal, param = GoTo((-1.0, 0.5, -0.5)), SetParam("MIS_THETA_MAX", 20.0)
    records = [
        recorded("gcs_request", 3.0, "param MIS_THETA_MAX 15 -> 20", param, 1),  # at once
        recorded("goal_request", 3.025, "goal accepted: t_f 1.38s, binding roll "
                 "[planned from the reference at 3.250s, asked at 3.000s]", goal, 0),
        recorded("gcs_request", 3.05, "landing at (0.00, 0.00) NED: t_f 2.50s", Land(), 0),
    ]  # fmt: skip
    assert requests_by_period(records) == {3.0: [goal, param], 3.05: [Land()]}


def test_a_log_without_the_index_keeps_its_order() -> None:
    first, second = SetParam("MIS_RHO", 0.9), SetParam("MIS_THETA_MAX", 20.0)
    records = [
        recorded("gcs_request", 3.0, "param MIS_RHO 1 -> 0.9", first, None),
        recorded("gcs_request", 3.0, "param MIS_THETA_MAX 15 -> 20", second, None),
    ]
    assert requests_by_period(records) == {3.0: [first, second]}
