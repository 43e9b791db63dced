"""What the companion puts in the log each period, through the :class:`Recorder`."""

from __future__ import annotations

import time
from dataclasses import asdict, replace
from typing import Any

import numpy as np

from companion.core import StepOutput
from companion.events import Event
from companion.link.udp import Address, PeerLink
from companion.log.channels import step_values
from companion.log.writer import Recorder
from companion.requests import GoTo, Request, to_record


def record_step(rec: Recorder, log_ns: int, pub_ns: int, out: StepOutput, x: np.ndarray) -> None:
    """The period's numbers and each of its decisions."""
    rec.step(log_ns, pub_ns, step_values(out, x))
    for e in out.events:
        rec.json("decision", decision_record(e, e.kind.value), log_ns, pub_ns)


def record_request(
    rec: Recorder, log_ns: int, pub_ns: int, event: Event, request: Request, index: int = 0
) -> None:
    """A ground station's request, as it arrived: a goal as ``goal_request`` (with
    ``goal_ned_m``), anything else as ``gcs_request`` (with ``request``), both with
    ``request_index``, its place among the requests polled in its period (one planned
    beside the loop is recorded when answered, after those answered at once); the
    answer's certificate is recorded with ``event`` itself, which the next step's
    decisions carry."""
    answer = replace(event, certificate=None)
    if isinstance(request, GoTo):
        record = decision_record(answer, "goal_request", request.goal_ned_m)
    else:
        record = {**decision_record(answer, "gcs_request"), "request": to_record(request)}
    rec.json("decision", {**record, "request_index": index}, log_ns, pub_ns)


def decision_record(
    e: Event, kind: str, goal_ned_m: tuple[float, float, float] | None = None
) -> dict[str, Any]:
    """One ``/companion/decision`` record (SPEC 7.4): the event, its certificate, a goal."""
    return {
        "t_s": e.t_s,
        "kind": kind,
        "text": e.text,
        "certificate": asdict(e.certificate) if e.certificate else None,
        "goal_ned_m": list(goal_ned_m) if goal_ned_m is not None else None,
        "seq": e.seq,
    }


class RecordingLink:
    """A link whose traffic both ways goes to the recorder (the ground-station port)."""

    def __init__(self, link: PeerLink, rec: Recorder, clock_ns: Any) -> None:
        self.link = link
        self.rec = rec
        self.clock_ns = clock_ns

    def send(self, data: bytes) -> None:
        self.link.send(data)
        now = self.clock_ns()
        self.rec.raw("gcs_tx", data, now, now)

    def recv(self, timeout_s: float) -> list[bytes]:
        return [data for data, _ in self.recv_from(timeout_s)]

    def recv_from(self, timeout_s: float) -> list[tuple[bytes, Address]]:
        got = self.link.recv_from(timeout_s)
        for data, _ in got:
            self.rec.raw("gcs_rx", data, self.clock_ns(), time.time_ns())
        return got

    def admit(self, addr: Address) -> None:
        self.link.admit(addr)

    @property
    def has_peer(self) -> bool:
        return self.link.has_peer

    def close(self) -> None:
        self.link.close()
