"""The companion's I/O shell: drives the core over the plant link, serves the ground station.

In lockstep the companion is the clock: it sends one command per period and waits for
that period's state, resending (same ``time_usec``: the plant answers again without
stepping) when an answer is lost. In real time the plant's 200 Hz telemetry is the
clock: every new state is answered with a command at once.
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Callable
from concurrent.futures import Future
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from companion.core import CompanionCore, StepOutput
from companion.events import Event, EventKind
from companion.link.codec import (
    PLANT_COMPONENT,
    SYSTEM,
    enable_signing,
    mavlink,
    new_codec,
    parse_datagram,
    u32,
)
from companion.link.fastpath import servo_frame
from companion.link.ground_station import GroundStation, Pending, Refusal
from companion.link.telemetry import StateAssembler
from companion.link.udp import Link
from companion.log.record import record_request, record_step
from companion.log.scoring import Metrics
from companion.log.writer import Recorder
from companion.searches import SearchesAfterSend

PLANT_LINK_ID = 1  # MAVLink 2 signing link id of the companion's plant link
LATENCY_BINS_US = 100_000  # step latencies are kept to 100 ms, 1 us resolution
RESEND_S = 0.05
MAX_RESENDS = 200  # 10 s without an answer: the plant is gone
HANDSHAKE_S = 15.0
RESTART_BACK_MS = 1000  # a state this much older than the last one: the plant started over
HEARTBEAT_S = 1.0
GCS_POLL_STEPS = 10


class LinkError(RuntimeError):
    """The plant stopped answering; the message says for how long and where."""


@dataclass
class LinkCounters:
    resends: int = 0
    bad_frames: int = 0
    bad_signature: int = 0  # signing on: frames from the plant unsigned, badly signed or replayed
    foreign: int = 0  # frames on the plant link from anyone but the plant


@dataclass
class Session:
    core: CompanionCore
    plant: Link
    gcs: GroundStation | None = None
    lockstep: bool = True
    on_step: Callable[[StepOutput, np.ndarray], None] | None = None
    on_event_text: Callable[[str], None] | None = None
    recorder: Recorder | None = None
    counters: LinkCounters = field(default_factory=LinkCounters)
    stop_requested: bool = False
    signing_key: bytes | None = None  # MAVLink 2 signing on the plant link (SPEC 4)

    def __post_init__(self) -> None:
        self.codec = new_codec()
        if self.signing_key is not None:  # the plant signs everything: accept nothing unsigned
            enable_signing(self.codec, self.signing_key, PLANT_LINK_ID, lambda msg_id: False)
        self.assembler = StateAssembler()
        sc = self.core.scenario
        self.metrics = Metrics(
            sc.mission.start_at_s, sc.model.control_period_s, sc.model.pwm_max_norm
        )
        self._last_heartbeat = -HEARTBEAT_S
        self._t_ms = 0
        self._step_ms = round(sc.model.control_period_s * 1000)  # one lockstep answer each
        self._heartbeat_steps = round(HEARTBEAT_S / sc.model.control_period_s)
        self.frames = {"plant_rx": 0, "plant_tx": 0}
        # requests planned beside the loop, with their place among the ones polled with them
        self._planning: list[tuple[Future[Event], Pending, int]] = []
        self.last_summary: dict[str, Any] | None = None
        # state in hand -> command sent, per period: a histogram, so that memory stays flat
        self._latency_us = [0] * LATENCY_BINS_US
        self.plant_restarts = 0

    # ---- the loop ----------------------------------------------------------------------

    def run(self, duration_s: float) -> dict[str, Any]:
        """Fly until ``duration_s`` of simulation time; returns the mode's summary record."""
        wall0 = time.monotonic()
        t_ms, x = self._handshake()
        step = 0
        while t_ms / 1000.0 < duration_s and not self.stop_requested:
            t_s = t_ms / 1000.0
            self._t_ms = t_ms
            t_in = time.perf_counter_ns()
            out = self.core.step(t_s, x)
            command = functools.partial(servo_frame, self.codec, u32(t_ms * 1000), out.pwm_us)
            mark = self.recorder.mark() if self.recorder is not None else 0
            log_ns = self.log_ns()  # the period's records are stamped before its command
            # Heartbeat first: the plant's answer to it then always comes before this
            # period's state, so a lockstep log has the same order in every run. Packed in
            # the order sent: signed frames must carry increasing time stamps.
            heartbeat = self._plant_heartbeat(step)
            self._send_plant(command())
            self._latency_us[min((time.perf_counter_ns() - t_in) // 1000, LATENCY_BINS_US - 1)] += 1
            self.core.settle()
            if isinstance(self.core.searches, SearchesAfterSend):  # asked for this period
                self.core.searches.start()
            self._after_send(step, out, x, mark, log_ns, heartbeat)
            step += 1
            t_before = t_ms
            t_ms, x = self._await_state(t_ms + self._step_ms if self.lockstep else None, command)
            if t_ms < t_before - RESTART_BACK_MS:
                self._plant_restarted(t_before, t_ms)
        self.last_summary = self._summary(t_ms, wall0)
        return self.last_summary

    def _summary(self, t_ms: int, wall0: float) -> dict[str, Any]:
        """The mode's record of ``summary.json`` (SPEC 7.3) and the link's counters."""
        summary = self.metrics.summary(t_ms / 1000.0)
        plan = self.core.mission.plan
        summary.update(
            {
                "mode": self.core.scenario.mode.value,
                "frames_from_plant": self.frames["plant_rx"],
                "frames_to_plant": self.frames["plant_tx"],
                **self._diagnosis_fields(),
                "replanned": self.core.replanned,
                "t_f_s": plan.certificate.t_f_s if plan else None,
                "t_frep_s": self.core.t_frep_s,
                "wall_time_s": time.monotonic() - wall0,
                "resends": self.counters.resends,
                "bad_frames": self.counters.bad_frames + self.assembler.rejected,
                "foreign_frames": self.counters.foreign,
                "gcs_bad_frames": self.gcs.bad_frames if self.gcs is not None else 0,
                "gcs_goals_not_for_us": self.gcs.not_for_us if self.gcs is not None else 0,
                "bad_signature_frames": self.counters.bad_signature
                + (self.gcs.bad_signature if self.gcs is not None else 0),
                "interrupted": self.stop_requested,
                "plant_restarts": self.plant_restarts,
                "recorder_dropped": self.recorder.dropped if self.recorder else 0,
                **_latency_fields(np.array(self._latency_us)),
            }
        )
        return summary

    def _diagnosis_fields(self) -> dict[str, Any]:
        history = self.core.diagnoser.history
        first = history[0] if history else None  # the first fault's; the rest in "diagnoses"
        return {
            "detected_at_s": self.core.diagnoser.t_detect_s,
            "diagnosed_at_s": first.t_diagnose_s if first else None,
            "diagnosed_motor": first.motors[0] if first and first.motors else None,
            "loss_estimate": first.losses[0] if first and first.motors else None,
            "diagnoses": [
                {
                    "t_detect_s": h.t_detect_s,
                    "t_diagnose_s": h.t_diagnose_s,
                    "losses": {str(m): w for m, w in zip(h.motors, h.losses, strict=True)},
                }
                for h in history
            ],
        }

    def _after_send(
        self, step: int, out: StepOutput, x: np.ndarray, mark: int, log_ns: int, heartbeat: bool
    ) -> None:
        """The rest of a period, done while the plant steps: the record (in the log before
        the period's command and stamped before it, where it was decided), the score, the
        ground station (its frames and requests are logged after the command), and the
        next period's work that needs no new state (``core.prepare``)."""
        t_ms = self._t_ms
        if self.recorder is not None:
            with self.recorder.insert_at(mark):
                record_step(self.recorder, log_ns, t_ms * 1_000_000, out, x)
        self.metrics.add(out, x, self.core.mission.goal_xyz)
        for e in out.events:
            self._event(e.text)
        if self.gcs is not None:
            self.gcs.update(t_ms, self.core, x, out)
            self.gcs.events(out.events)
        if self.on_step is not None:
            self.on_step(out, x)
        self._ground_station(step, t_ms / 1000.0, heartbeat)
        if self.recorder is not None:
            self.recorder.end_step()
        self.core.prepare()

    def _plant_heartbeat(self, step: int) -> bool:
        """The plant's heartbeat, when due; whether it went out (the port's follows it)."""
        if self.lockstep:  # every simulated second: a run's frames do not depend on its speed
            due = step % self._heartbeat_steps == 0
        else:  # every wall second
            now = time.monotonic()
            due = now - self._last_heartbeat >= HEARTBEAT_S
            if due:
                self._last_heartbeat = now
        if due:
            self._send_plant(self._heartbeat())
        return due

    def _ground_station(self, step: int, t_s: float, heartbeat: bool) -> None:
        """The ground-station port's heartbeat (with the plant's) and its requests."""
        if self.gcs is not None and heartbeat:
            self.gcs.heartbeat()
        if any(a.done() for a, _, _ in self._planning):
            done = [(a, p, k) for a, p, k in self._planning if a.done()]
            self._planning = [(a, p, k) for a, p, k in self._planning if not a.done()]
            for a, p, k in done:
                self._reply(a.result(), p, k)
        if self.gcs is not None and step % GCS_POLL_STEPS == 0:
            for k, pending in enumerate(self.gcs.poll()):
                if isinstance(pending, Refusal):
                    self._event(pending.text)
                    continue
                answer = self.core.request(t_s, pending.request)
                if isinstance(answer, Future):  # planned beside the loop: answered once in
                    self._planning.append((answer, pending, k))
                else:
                    self._reply(answer, pending, k)

    def _reply(self, event: Event, pending: Pending, index: int) -> None:
        """A request's answer: recorded (SPEC 7.4) with its place among the requests polled
        with it (the replay asks them in that order), then sent to the ground station."""
        if self.recorder is not None:
            record_request(
                self.recorder, self.log_ns(), self._t_ms * 1_000_000, event, pending.request, index
            )
        pending.reply(event)

    # ---- plant link ----------------------------------------------------------------------

    def _handshake(self) -> tuple[int, np.ndarray]:
        deadline = time.monotonic() + HANDSHAKE_S
        while time.monotonic() < deadline:
            self._send_plant(self._heartbeat())
            got = self._receive(0.25, None, any_state=True)
            if got is not None:
                return got
            if self.stop_requested:  # Ctrl-C before the plant answered: not a link failure
                raise KeyboardInterrupt
        raise LinkError(f"no state from the plant within {HANDSHAKE_S:.0f} s")

    def _await_state(
        self, expected_ms: int | None, command: Callable[[], bytes]
    ) -> tuple[int, np.ndarray]:
        """This period's state; in lockstep, ``command`` is sent again while it does not come
        (packed afresh: a signed resend must carry a new time stamp, or it is a replay)."""
        for _ in range(MAX_RESENDS):
            got = self._receive(RESEND_S, expected_ms)
            if got is not None:
                return got
            if self.stop_requested:
                raise KeyboardInterrupt
            if self.lockstep:
                self.counters.resends += 1
                self._send_plant(command())
            elif time.monotonic() - self._last_heartbeat >= HEARTBEAT_S:
                # Real time: keep saying we are here (a restarted plant learns its peers so).
                self._last_heartbeat = time.monotonic()
                self._send_plant(self._heartbeat())
        raise LinkError(f"the plant stopped answering ({MAX_RESENDS * RESEND_S:.0f} s)")

    def _receive(
        self, timeout_s: float, expected_ms: int | None, any_state: bool = False
    ) -> tuple[int, np.ndarray] | None:
        """Process plant traffic until the expected state (if None: any newer than the one
        in hand; with ``any_state``: any at all), a restarted plant's, or the timeout."""
        deadline = time.monotonic() + timeout_s
        newest: tuple[int, np.ndarray] | None = None
        while True:
            for data in self.plant.recv(max(deadline - time.monotonic(), 0.0)):
                messages, truncated = parse_datagram(self.codec, data, views=True)
                self.counters.bad_frames += truncated > 0
                log_ns = self.log_ns()  # when the datagram came
                for m in messages:
                    got = self._handle(m, log_ns)
                    if got is not None and (newest is None or got[0] > newest[0]):
                        newest = got
            if newest is not None and (
                any_state
                or (expected_ms is None and newest[0] > self._t_ms)  # real time: a new state
                or newest[0] == expected_ms
                or newest[0] < self._t_ms - RESTART_BACK_MS  # the plant started over
            ):
                return newest
            newest = None  # late or repeated: the state in hand is newer (lockstep: resend)
            if time.monotonic() >= deadline:
                return None

    def _handle(self, m: Any, log_ns: int) -> tuple[int, np.ndarray] | None:
        """One frame from the plant link (a pymavlink message, or the fast path's
        :class:`~companion.link.fastpath.FrameView` of one): recorded as it came, then used
        if it is the plant's (a state half, the truth for scoring, what the ground station
        sees)."""
        kind = m.get_type()
        self.frames["plant_rx"] += 1
        if self.recorder is not None:
            self.recorder.raw("plant_rx", m.get_msgbuf(), log_ns, _publish_ns(m, log_ns))
        if kind == "BAD_DATA" and "signature" in getattr(m, "reason", ""):
            self.counters.bad_signature += 1
            return None
        if kind == "BAD_DATA" or kind.startswith("UNKNOWN_"):
            self.counters.bad_frames += 1
            return None
        if (m.get_srcSystem(), m.get_srcComponent()) != (SYSTEM, PLANT_COMPONENT):
            self.counters.foreign += 1  # only the plant speaks on this link
            return None
        if kind == "NAMED_VALUE_FLOAT":
            self._truth(m, log_ns)
            return None
        if self.gcs is not None and kind == "STATUSTEXT":
            self.gcs.forward(m)  # the plant's own messages (link loss, injected failures)
        return self.assembler.offer(m)

    def _truth(self, m: Any, log_ns: int) -> None:
        """The plant's ground truth (``W_TRUEn``): for scoring and the log, never the control."""
        self.metrics.truth(m.time_boot_ms / 1000.0, m.name, m.value)
        if (
            self.recorder is not None
            and m.name.startswith("W_TRUE")
            and m.name[6:].isdigit()
            and math.isfinite(m.value)
        ):
            self.recorder.json(
                "truth_fault",
                {"t_s": m.time_boot_ms / 1000.0, "motor": int(m.name[6:]), "w": m.value},
                log_ns,
                m.time_boot_ms * 1_000_000,
            )

    def _plant_restarted(self, t_before_ms: int, t_ms: int) -> None:
        """The plant's time went back: it was restarted. Nothing of the old flight (the
        estimator's state, the integrators, the compensation) carries over the jump; a
        fresh core picks the vehicle up where the new plant has it."""
        self.plant_restarts += 1
        self.core = CompanionCore(
            self.core.scenario, self.core.controller.gains, self.core.searches
        )
        self.assembler = StateAssembler()  # no half of the old plant's state pairs with the new
        text = (
            f"plant restarted: time went back from {t_before_ms / 1000:.3f} s "
            f"to {t_ms / 1000:.3f} s"
        )
        self.core.report(Event(t_ms / 1000.0, EventKind.PLANT_RESTARTED, text))

    def _send_plant(self, frame: bytes) -> None:
        self.plant.send(frame)
        self.frames["plant_tx"] += 1
        if self.recorder is not None:
            self.recorder.raw("plant_tx", frame, self.log_ns(), self._t_ms * 1_000_000)

    def log_ns(self) -> int:
        """Receipt/sending time: simulation time in lockstep (a run's log does not depend
        on its speed), the wall clock in real time."""
        return self._t_ms * 1_000_000 if self.lockstep else time.time_ns()

    def _heartbeat(self) -> bytes:
        return self.codec.heartbeat_encode(
            mavlink.MAV_TYPE_ONBOARD_CONTROLLER,
            mavlink.MAV_AUTOPILOT_INVALID,
            0,
            0,
            mavlink.MAV_STATE_ACTIVE,
        ).pack(self.codec)

    def _event(self, text: str) -> None:
        if self.gcs is not None:
            self.gcs.text(text)
        if self.on_event_text is not None:
            self.on_event_text(text)


def _publish_ns(m: Any, default: int) -> int:
    """The message's own time stamp, where it has one."""
    if hasattr(m, "time_usec"):
        return int(m.time_usec) * 1000
    if hasattr(m, "time_boot_ms"):
        return int(m.time_boot_ms) * 1_000_000
    return default


def _latency_fields(histogram_us: np.ndarray) -> dict[str, float | None]:
    """Median and p99 of the companion's own time per period (no waiting included), from a
    histogram of 1 us bins (the last bin holds everything slower)."""
    n = int(histogram_us.sum())
    if n == 0:
        return {"step_latency_median_us": None, "step_latency_p99_us": None}
    cumulative = np.cumsum(histogram_us)
    return {
        "step_latency_median_us": float(np.searchsorted(cumulative, (n + 1) / 2)),
        "step_latency_p99_us": float(np.searchsorted(cumulative, min(n, int(0.99 * n) + 1))),
    }
