"""What the companion puts in the log each period, through the :class:`Recorder`."""

from __future__ import annotations

import time
from dataclasses import asdict
from typing import Any

import numpy as np

from companion.core import StepOutput
from companion.link.udp import Link
from companion.log.channels import step_values
from companion.log.writer import Recorder


def record_step(rec: Recorder, log_ns: int, pub_ns: int, out: StepOutput, x: np.ndarray) -> None:
    rec.step(log_ns, pub_ns, step_values(out, x))
    for e in out.events:
        rec.json(
            "decision",
            {
                "t_s": e.t_s,
                "kind": e.kind.value,
                "text": e.text,
                "certificate": asdict(e.certificate) if e.certificate else None,
                "goal_ned_m": None,
            },
            log_ns,
            pub_ns,
        )


class RecordingLink:
    """A link whose traffic both ways goes to the recorder (the ground-station port)."""

    def __init__(self, link: Link, rec: Recorder, clock_ns: Any) -> None:
        self.link = link
        self.rec = rec
        self.clock_ns = clock_ns

    def send(self, data: bytes) -> None:
        self.link.send(data)
        now = self.clock_ns()
        self.rec.raw("gcs_tx", data, now, now)

    def recv(self, timeout_s: float) -> list[bytes]:
        got = self.link.recv(timeout_s)
        for data in got:
            self.rec.raw("gcs_rx", data, self.clock_ns(), time.time_ns())
        return got

    def close(self) -> None:
        self.link.close()
