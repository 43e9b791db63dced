"""Replay: re-run the companion core on a log's plant frames, or re-stream them.

``rerun`` feeds the recorded telemetry to a fresh :class:`CompanionCore` built from the
scenario stored in the log, exactly as the live session did (every new state once, in
order, the ground station's goals at the step they were applied), and compares its
commands and decisions with the recorded ones. Lockstep logs reproduce bit for bit; a
real-time log's decisions and goals planned beside the loop are released in the periods
the log says they came in (:class:`ReplayedSearches`), each goal asked for in the period
it was asked in.
"""

from __future__ import annotations

import dataclasses
import math
import re
import time
import tomllib
from collections.abc import Callable
from concurrent.futures import Executor, Future
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any

from companion import scenario as scenario_mod
from companion.core import SUPERSEDED, CompanionCore
from companion.decision import Situation
from companion.errors import ConfigError
from companion.link.codec import new_codec, parse_datagram, u32
from companion.link.telemetry import StateAssembler
from companion.link.udp import open_link
from companion.log.reader import messages, metadata
from companion.mission import plan_from_reference, plan_landing
from companion.requests import GoTo, Request, from_record

MOTORS = ("servo1_raw", "servo2_raw", "servo3_raw", "servo4_raw")


@dataclass(frozen=True)
class Difference:
    step: int
    t_s: float
    field: str
    recorded: Any
    replayed: Any


@dataclass(frozen=True)
class Comparison:
    steps: int
    events: int
    differences: list[Difference]

    @property
    def identical(self) -> bool:
        return not self.differences


def apply_overrides(data: dict[str, Any], overrides: list[str]) -> dict[str, Any]:
    """``table.key=value`` (TOML value syntax) on a scenario mapping, e.g. ``mission.rho=0.8``."""
    for item in overrides:
        path, sep, value = item.partition("=")
        if not sep or not path:
            raise ConfigError(f"--set {item!r}: expected TABLE.KEY=VALUE")
        try:
            parsed = tomllib.loads(f"v = {value}")["v"]
        except tomllib.TOMLDecodeError:
            parsed = value
        node = data
        *tables, key = path.split(".")
        for t in tables:
            node = node.setdefault(t, {})
        node[key] = parsed
    return data


def rerun(
    log: str | Path, overrides: list[str] | None = None, max_differences: int = 20
) -> Comparison:
    meta = metadata(log)
    text = meta.get("scenario", {}).get("toml", "")
    mode = meta.get("versions", {}).get("mode", "nominal")
    data = apply_overrides(tomllib.loads(text), overrides or [])
    sc = dataclasses.replace(scenario_mod.parse(data), mode=scenario_mod.Mode(mode))
    realtime = meta.get("versions", {}).get("clock") == "realtime"
    searches = ReplayedSearches(*_taken_beside(log)) if realtime else None
    core = CompanionCore(sc, searches=searches)
    codec = new_codec()
    assembler = StateAssembler()
    recorded_cmds: dict[int, tuple[int, ...]] = {}
    recorded_events: dict[float, list[str]] = {}
    asked: list[dict[str, Any]] = []  # the ground station's requests, as recorded
    plant_frames = []
    for m in messages(
        log, ("/mavlink/plant_to_companion", "/mavlink/companion_to_plant", "/companion/decision")
    ):
        if m.topic == "/companion/decision":
            d = m.json()
            if d["kind"] in ("goal_request", "gcs_request"):
                asked.append(d)
            else:  # by the period that carried it (a request's answer: the next one)
                recorded_events.setdefault(m.publish_ns // 1_000_000 / 1000.0, []).append(d["text"])
        elif m.topic == "/mavlink/companion_to_plant":
            for msg in parse_datagram(codec, m.data)[0]:
                if msg.get_type() == "SERVO_OUTPUT_RAW":
                    recorded_cmds.setdefault(msg.time_usec, tuple(getattr(msg, k) for k in MOTORS))
        else:
            plant_frames.append(m.data)
    requests = requests_by_period(asked)
    diffs: list[Difference] = []
    last_ms, step, events = -1, 0, 0
    for frame in plant_frames:
        for msg in parse_datagram(codec, frame)[0]:
            got = assembler.offer(msg)
            if got is None or got[0] <= last_ms or u32(got[0] * 1000) not in recorded_cmds:
                continue
            last_ms, x = got
            t_s = last_ms / 1000.0
            if searches is not None:
                searches.release(t_s)
            out = core.step(t_s, x)
            cmd = tuple(out.pwm_us)
            want = recorded_cmds[u32(last_ms * 1000)]
            for i, (a, b) in enumerate(zip(want, cmd, strict=True)):
                if a != b and len(diffs) < max_differences:
                    diffs.append(Difference(step, t_s, f"servo{i + 1}_raw", a, b))
            texts = [e.text for e in out.events]
            events += len(texts)
            if texts != recorded_events.get(t_s, []) and len(diffs) < max_differences:
                diffs.append(Difference(step, t_s, "events", recorded_events.get(t_s, []), texts))
            for request in requests.get(t_s, []):
                core.request(t_s, request)
            step += 1
    missing = len(recorded_cmds) - step
    if missing > 0 and len(diffs) < max_differences:
        diffs.append(Difference(step, last_ms / 1000.0, "steps", len(recorded_cmds), step))
    return Comparison(step, events, diffs)


def requests_by_period(records: list[dict[str, Any]]) -> dict[float, list[Request]]:
    """The recorded requests (``goal_request``, ``gcs_request`` records, in log order) by
    the period they were asked in, each period's in the order they were polled: one planned
    beside the loop is recorded when answered ("asked at A"), after those polled with it
    and answered at once (``request_index``; a log without it keeps the log's order)."""
    out: dict[float, list[tuple[int, Request]]] = {}
    for d in records:
        found = GOAL_BESIDE.search(d["text"])
        at_s = float(found.group(2)) if found else d["t_s"]
        kind = d["kind"]
        request = (
            GoTo(tuple(d["goal_ned_m"])) if kind == "goal_request" else from_record(d["request"])
        )
        out.setdefault(at_s, []).append((d.get("request_index", 0), request))
    return {t: [r for _, r in sorted(rs, key=lambda ir: ir[0])] for t, rs in out.items()}


BESIDE = re.compile(r"\[on the state at (\d+\.\d+)s, in force \d+\.\d+s later\]$")
GOAL_BESIDE = re.compile(r"\[planned from the reference at (\d+\.\d+)s, asked at (\d+\.\d+)s\]$")


def _taken_beside(log: str | Path) -> tuple[dict[float, float], dict[float, float]]:
    """A real-time log's decisions made beside the loop (t_r -> the period they came in),
    and its goals planned there (the reference's time they start from -> the period that
    took their plan; a goal superseded before its plan came in was never taken)."""
    decisions, goals = {}, {}
    for m in messages(log, ("/companion/decision",)):
        d = m.json()
        text = d.get("text", "")
        if found := BESIDE.search(text):
            decisions[float(found.group(1))] = float(d["t_s"])
        elif (found := GOAL_BESIDE.search(text)) and SUPERSEDED not in text:
            goals[float(found.group(1))] = float(d["t_s"])
    return decisions, goals


class ReplayedSearches(Executor):
    """The decisions, goals and landings of a real-time log as the flight took them: each
    is made at once, and its answer released in the period the log says it came in (the
    event's "[on the state at T, in force D later]", the goal's or landing's "[planned from
    the reference at T, asked at A]"); one the flight never took is never released."""

    def __init__(self, taken: dict[float, float], goals: dict[float, float]) -> None:
        self._taken = taken
        self._goals = goals
        self._held: list[tuple[float, Future[Any], Callable[[], Any]]] = []

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future[Any]:
        future: Future[Any] = Future()
        if fn in (plan_from_reference, plan_landing):  # (p, from_s, reference, ...): the core's
            at = self._goals.get(round(args[1], 3), math.inf)
        else:  # decide(p, cfg, situation, goal, post)
            situation = args[2]
            assert isinstance(situation, Situation)
            at = self._taken.get(round(situation.t_r_s, 3), math.inf)
        try:
            result = fn(*args, **kwargs)
        except Exception as exc:  # handed on as the thread would
            self._held.append((at, future, partial(future.set_exception, exc)))
        else:
            self._held.append((at, future, partial(future.set_result, result)))
        return future

    def release(self, t_s: float) -> None:
        """Answer what the flight took in the period at ``t_s`` (before its step)."""
        due = [h for h in self._held if h[0] <= t_s + 1e-9]
        self._held = [h for h in self._held if h[0] > t_s + 1e-9]
        for _, _, answer in due:
            answer()


def restream(log: str | Path, url: str, speed: float) -> int:
    """Send the recorded plant telemetry to a ground station with the recorded timing."""
    if not speed > 0:
        raise ConfigError(f"--speed must be > 0, got {speed}")
    link = open_link(url)
    sent = 0
    t0_wall, t0_log = time.monotonic(), None
    try:
        for m in messages(log, ("/mavlink/plant_to_companion",)):
            t0_log = m.publish_ns if t0_log is None else t0_log
            due = t0_wall + (m.publish_ns - t0_log) / 1e9 / speed
            delay = due - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            link.send(m.data)
            sent += 1
    finally:
        link.close()
    return sent
