"""The searches beside the control loop (real time): the core flies on while they run. The
re-plan, planned on the state at t_r, is taken in the period its answer is in; a ground
station's goal, planned from the reference a little ahead, is flown from there on."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Callable
from concurrent.futures import Executor, Future
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from companion import control
from companion import scenario as cs
from companion.core import CompanionCore
from companion.errors import InfeasibleError
from companion.events import Event, EventKind
from companion.frames import ned_to_xyz
from companion.log.replay import GOAL_BESIDE
from companion.mission import plan_from_reference, plan_landing
from companion.requests import GoTo, Land, Request, StartRoute, Terminate, UploadRoute, Waypoint
from companion.searches import SearchesAfterSend, WorkerGoneError
from companion.state import state_vector
from sitl import scenario as ss
from sitl.plant import Plant

PAPER_LAB = Path(__file__).resolve().parents[2] / "scenarios" / "paper-lab.toml"


class HeldSearches(Executor):
    """Runs what it is given only when the test says so: a slow thread, deterministically."""

    def __init__(self) -> None:
        self.waiting: list[tuple[Future[Any], Callable[..., Any], tuple[Any, ...]]] = []

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future[Any]:
        future: Future[Any] = Future()
        self.waiting.append((future, fn, args))
        return future

    def finish(self) -> None:
        """As a thread would: the answer, or whatever the search raises, into its future
        (one cancelled before it started is not run)."""
        for future, fn, args in self.waiting:
            if not future.set_running_or_notify_cancel():
                continue
            try:
                future.set_result(fn(*args))
            except Exception as exc:
                future.set_exception(exc)
        self.waiting.clear()


def fly(core: CompanionCore, until_s: float, each: Callable[[float], None]) -> list[Event]:
    plant = Plant(ss.load(PAPER_LAB), np.random.default_rng(1))
    events: list[Event] = []
    while plant.t_s < until_s - 1e-9:
        m = plant.measure()
        t = round(plant.t_s, 3)
        out = core.step(t, state_vector(m.pos_xyz_m, m.vel_xyz_mps, m.euler_rad, m.rates_radps))
        events.extend(out.events)
        each(t)
        plant.step(tuple(float(u) for u in out.pwm_norm))  # type: ignore[arg-type]
    return events


def decisions(events: list[Event]) -> list[Event]:
    return [e for e in events if e.kind in (EventKind.REPLAN, EventKind.CONTINUE)]


def test_a_search_beside_the_loop_decides_as_inside_it_and_says_how_late() -> None:
    sc = cs.load(PAPER_LAB)
    (inline,) = decisions(fly(CompanionCore(sc), 8.0, lambda t: None))
    assert inline.kind is EventKind.REPLAN and "in force" not in inline.text
    held = HeldSearches()
    core = CompanionCore(sc, searches=held)
    started: list[float] = []

    def each(t: float) -> None:  # answer 60 periods (0.3 s) after the search was asked for
        if held.waiting and not started:
            started.append(t)
        if started and t >= started[0] + 0.3 - 1e-9 and held.waiting:
            held.finish()

    (late,) = decisions(fly(core, 8.0, each))
    t_r = inline.t_s
    assert started == [t_r] and late.t_s == round(t_r + 0.305, 3)  # taken the period after
    assert late.kind is EventKind.REPLAN
    assert late.text == f"{inline.text} [on the state at {t_r:.3f}s, in force 0.305s later]"
    assert late.certificate == inline.certificate  # the same plan, from the same state
    assert core.replanned and core.t_frep_s == inline.certificate.t_f_s  # type: ignore[union-attr]


def test_while_the_search_runs_the_vehicle_flies_on_with_the_compensation() -> None:
    held = HeldSearches()
    core = CompanionCore(cs.load(PAPER_LAB), searches=held)
    seen: list[tuple[float, bool]] = []
    fly(core, 7.0, lambda t: seen.append((t, bool(held.waiting))))
    waiting = [t for t, w in seen if w]
    assert waiting and waiting[-1] == 6.995  # never answered: still flying on at the end
    assert core.gamma_hat is not None and not core.replanned
    assert core.mission.plan is not None and core.mission.trajectory(7.0) is not None


def test_the_feedback_forecast_is_made_by_the_search_not_in_the_period_of_t_r(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The forecast is most of t_r's own work: beside the loop it is the search's."""
    made: list[float] = []
    forecast = control.forecast_feedback

    def counted(*args: Any) -> Any:
        made.append(args[4])  # the horizon
        return forecast(*args)

    monkeypatch.setattr(control, "forecast_feedback", counted)
    held = HeldSearches()
    core = CompanionCore(cs.load(PAPER_LAB), searches=held)
    asked: list[float] = []
    fly(core, 6.6, lambda t: asked.append(t) if held.waiting and not asked else None)
    assert asked and not made  # t_r has passed, the search is waiting: no forecast yet
    held.finish()
    assert len(made) == 1 and made[0] > 0.0


def test_a_real_process_gives_the_same_decision() -> None:
    """What ``qball-companion --realtime`` uses: started once the period's command is out."""
    sc = cs.load(PAPER_LAB)
    (inline,) = decisions(fly(CompanionCore(sc), 8.0, lambda t: None))
    searches = SearchesAfterSend()
    try:
        core = CompanionCore(sc, searches=searches)

        def each(t: float) -> None:  # the session: start after sending; then, while the
            searches.start()  # search runs, the loop waits (real periods) until it is in
            wall_end = time.monotonic() + 60.0
            while t > 6.0 and core._search is not None and not core._search.future.done():
                assert time.monotonic() < wall_end, "the search never answered"
                time.sleep(core.params.control_period_s)
                searches.start()  # each period takes what has come back

        (beside,) = decisions(fly(core, 8.0, each))
    finally:
        searches.shutdown()
    assert beside.kind is EventKind.REPLAN and beside.t_s > inline.t_s
    assert beside.text.startswith(inline.text) and "in force" in beside.text
    assert beside.certificate == inline.certificate


def test_a_decision_made_on_a_reference_that_changed_meanwhile_is_dropped() -> None:
    """A landing asked for while the search runs: the late re-plan, which steers to the old
    goal, must not undo it."""
    held = HeldSearches()
    core = CompanionCore(cs.load(PAPER_LAB), searches=held)
    answers: list[Any] = []

    def each(t: float) -> None:
        if held.waiting and t >= 9.0:  # near the old goal, flying on with ftc
            answers.append(core.request(t, Land()))  # planned beside the loop too
            held.finish()  # both in by the next period: the landing is taken first

    events = fly(core, 10.0, each)
    assert answers and answers[0].result().kind is EventKind.COMMAND, answers
    (dropped,) = decisions(events)
    assert dropped.kind is EventKind.CONTINUE and not core.replanned
    assert dropped.text.startswith("decision dropped: the reference changed while it was made")
    assert core.mission.landing


def test_a_bug_in_a_search_beside_the_loop_does_not_stop_the_flight() -> None:
    broken = HeldSearches()
    core = CompanionCore(cs.load(PAPER_LAB), searches=broken)

    def each(t: float) -> None:
        for i, (future, _, args) in enumerate(broken.waiting):
            broken.waiting[i] = (future, lambda *a: 1 / 0, args)
        if broken.waiting and t >= 6.6:
            broken.finish()

    (failed,) = decisions(fly(core, 7.0, each))
    assert failed.text.startswith("decision failed (ZeroDivisionError: division by zero)")
    assert core.gamma_hat is not None and not core.replanned  # compensated, flying on


def _start_until_done(searches: SearchesAfterSend, future: Future[Any], why: str) -> None:
    """Start, then start again every 5 ms (as the session does every period, taking what
    has come back) until ``future`` is done; ``why`` if that takes over 30 s."""
    searches.start()
    wall_end = time.monotonic() + 30.0
    while not future.done():
        assert time.monotonic() < wall_end, why
        time.sleep(0.005)
        searches.start()


def _infeasible() -> None:
    raise InfeasibleError("nothing fits")


def test_searches_start_only_when_told_and_pass_on_what_they_raise() -> None:
    searches = SearchesAfterSend()
    try:
        ok = searches.submit(os.getpid)
        bad = searches.submit(_infeasible)
        time.sleep(0.05)
        assert not ok.done() and not bad.done()  # queued: the period's command is not out
        _start_until_done(searches, bad, "the worker never answered")
        assert ok.result() != os.getpid()  # answered by the worker process
        with pytest.raises(InfeasibleError, match="nothing fits"):
            bad.result()
        never = searches.submit(os.getpid)
    finally:
        searches.shutdown()
    assert never.cancelled()  # shut down before it started: it never runs


def _refuse() -> None:
    raise RuntimeError("this answer does not load")


class _Unloadable:
    """Pickles, but loading it raises (as an answer of a class the companion cannot
    rebuild would)."""

    def __reduce__(self) -> tuple[Any, ...]:
        return (_refuse, ())


def _unloadable_answer() -> _Unloadable:
    return _Unloadable()


def test_an_answer_that_does_not_unpickle_fails_its_search_not_the_next() -> None:
    searches = SearchesAfterSend()
    try:
        broken, fine = searches.submit(_unloadable_answer), searches.submit(os.getpid)
        _start_until_done(searches, fine, "the worker never answered")
        with pytest.raises(WorkerGoneError, match="could not be read"):
            broken.result()
        assert fine.result() != os.getpid()
    finally:
        searches.shutdown()


def test_a_worker_that_dies_fails_its_search_and_one_that_stays_is_stopped() -> None:
    searches = SearchesAfterSend()
    try:
        dying = searches.submit(os._exit, 3)
        _start_until_done(searches, dying, "the worker's end was never seen")
        with pytest.raises(WorkerGoneError):
            dying.result()
    finally:
        searches.shutdown()
    staying = SearchesAfterSend()
    staying.submit(time.sleep, 60.0)
    staying.start()
    worker = staying._worker
    staying.shutdown()  # at once: the search is abandoned, not waited for
    assert not worker.is_alive() and worker.exitcode is not None


LEVELLED = """name = "levelled"
duration_s = 20.0
[vehicle]
mass_kg = 1.4
[mission]
start_ned_m = [0.0, 0.0, -0.5]
goal_ned_m = [-1.5, 0.0, -0.5]
start_at_s = 5.0
theta_max_deg = 30.0
phi_max_deg = 30.0
rho = 0.9
[[faults]]
motor = 1
loss = 0.4
at_s = 5.0
[companion]
mode = "ftc+replan"
"""


def test_levelling_first_with_every_answer_late(tmp_path: Path) -> None:
    """A start no re-plan can leave (1.4 kg, 40 % on motor 1 as the 30 deg move starts;
    tests/integration/test_replanning.py flies it inline over UDP), every search answered
    0.1 s after it was asked: the levelling starts when the answer comes, the decision
    after it runs beside the loop too, and the flight still ends at the goal."""
    held = HeldSearches()
    asked_at: list[float] = []

    def answer_late(core: CompanionCore, t: float) -> None:
        if held.waiting and not asked_at:
            asked_at.append(t)
        if asked_at and t >= asked_at[0] + 0.1:
            held.finish()
            asked_at.clear()

    core, events, x = fly_levelled(tmp_path, 0.4, held, answer_late)
    said = [
        e for e in events if e.kind in (EventKind.RECOVER, EventKind.REPLAN, EventKind.CONTINUE)
    ]
    assert said[0].kind is EventKind.RECOVER and "in force 0.105s later]" in said[0].text, said
    assert said[-1].kind is EventKind.REPLAN and "(levelled" in said[-1].text, said
    assert core.crash.reason is None and core.replanned
    assert np.linalg.norm(x[[0, 2, 4]] - [-1.5, 0.0, 0.5]) < 0.05  # at the goal (paper frame)


def fly_levelled(
    tmp_path: Path,
    loss: float,
    searches: Executor | None,
    each: Callable[[CompanionCore, float], None],
) -> tuple[CompanionCore, list[Event], np.ndarray]:
    """The levelled scenario (motor 1 losing ``loss`` as the move starts) for 20 s."""
    path = tmp_path / "levelled.toml"
    path.write_text(LEVELLED.replace("loss = 0.4", f"loss = {loss}"))
    core = CompanionCore(cs.load(path), searches=searches)
    plant = Plant(ss.load(path), np.random.default_rng(1))
    events: list[Event] = []
    while plant.t_s < 20.0 - 1e-9:
        m = plant.measure()
        t = round(plant.t_s, 3)
        x = state_vector(m.pos_xyz_m, m.vel_xyz_mps, m.euler_rad, m.rates_radps)
        out = core.step(t, x)
        events.extend(out.events)
        each(core, t)
        plant.step(tuple(float(u) for u in out.pwm_norm))  # type: ignore[arg-type]
    return core, events, x


def test_requests_wait_for_the_levelling_and_a_cut_ends_it(tmp_path: Path) -> None:
    asked: list[Event] = []

    def land_while_levelling(core: CompanionCore, t: float) -> None:
        if core.gamma_hat is not None and not asked:
            asked.append(core.request(t, Land()))

    core, _, x = fly_levelled(tmp_path, 0.4, None, land_while_levelling)
    assert asked[0].kind is EventKind.REQUEST_REFUSED and "levelling" in asked[0].text
    assert not core.mission.landing and np.linalg.norm(x[[0, 2, 4]] - [-1.5, 0.0, 0.5]) < 0.05

    def terminate(core: CompanionCore, t: float) -> None:
        if core.gamma_hat is not None and core.cut is None:
            core.request(t, Terminate())

    core, events, _ = fly_levelled(tmp_path, 0.4, None, terminate)
    cut = next(e.t_s for e in events if e.kind is EventKind.COMMAND)
    assert not [e for e in events if e.kind is EventKind.REPLAN and e.t_s > cut]
    assert core.motors_stopped and core._recovery is None


def nothing_fits(*args: Any) -> None:
    raise InfeasibleError("none")


def test_a_levelled_decision_that_finds_nothing_is_followed_by_the_papers_stop(
    tmp_path: Path,
) -> None:
    """30 % on motor 1: levelled, the vehicle is re-planned directly (test_replanning's
    sweep). Here that decision, made beside the loop, finds nothing: the stop follows."""
    held = HeldSearches()
    searched: list[float] = []

    def each(core: CompanionCore, t: float) -> None:
        if held.waiting and core._recovery is not None and searched:
            future, _, args = held.waiting[0]
            held.waiting[0] = (future, nothing_fits, args)
        if held.waiting:
            searched.append(t)
            held.finish()

    _, events, x = fly_levelled(tmp_path, 0.3, held, each)
    said = [
        e for e in events if e.kind in (EventKind.RECOVER, EventKind.REPLAN, EventKind.CONTINUE)
    ]
    kinds = [e.kind for e in said]
    assert kinds == [EventKind.RECOVER, EventKind.CONTINUE, EventKind.REPLAN], said
    assert said[1].text.startswith("levelled: no re-plan fits (none)")
    assert "(levelled, stop)" in said[2].text and said[2].t_s == said[1].t_s  # this period
    assert np.linalg.norm(x[[0, 2, 4]] - [-1.5, 0.0, 0.5]) < 0.05


def test_a_companion_that_leaves_without_shutting_down_takes_its_worker_along() -> None:
    """The launch server's flights end with ``os._exit``: no clean-up runs. A worker left
    behind would hold the flight's output open and ``qball-ftc run`` would wait for ever."""
    code = (
        "import os, sys\n"
        "from companion.searches import SearchesAfterSend\n"
        "s = SearchesAfterSend()\n"
        "print(s._worker.pid, flush=True)\n"
        "os._exit(0)\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True
    )  # returns only once every holder of its stdout (the worker too) has closed it
    pid = int(done.stdout.split()[0])
    wall_end = time.monotonic() + 30.0
    while Path(f"/proc/{pid}").exists() and "Z" not in _state(pid):
        assert time.monotonic() < wall_end, "the worker outlived its companion"
        time.sleep(0.01)


def _state(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return "Z"


# ---- a ground station's goal, planned beside the loop ----------------------------------

GOAL_NED = (-1.0, 0.5, -0.5)


def fly_asking(
    held: HeldSearches,
    asks: dict[float, Request],
    finish_at: float,
    until: float,
    watch: Callable[[CompanionCore], None] = lambda core: None,
) -> tuple[CompanionCore, dict[float, Any], list[Event]]:
    """paper-lab beside the loop: the decision at t_r answered the period after it was
    asked, the requests of ``asks`` asked at their times (``watch`` sees the core right
    after each), their plans held until ``finish_at``."""
    core = CompanionCore(cs.load(PAPER_LAB), searches=held)
    answers: dict[float, Any] = {}

    def each(t: float) -> None:
        if core._search is not None and not core._search.future.done():
            held.finish()  # the decision (no request is asked before it has been taken)
        if t in asks:
            answers[t] = core.request(t, asks[t])
            watch(core)
        if abs(t - finish_at) < 1e-9:
            held.finish()

    events = fly(core, until, each)
    return core, answers, events


def test_a_goal_is_planned_beside_the_loop_from_the_reference_ahead() -> None:
    held, seen = HeldSearches(), {}

    def watch(core: CompanionCore) -> None:
        seen["ahead"] = core.mission.reference_at(12.25)  # what it is planned from
        seen["limits"], seen["waiting"] = core.mission.limits(), len(held.waiting)

    core, answers, events = fly_asking(held, {12.0: GoTo(GOAL_NED)}, 12.1, 12.5, watch)
    assert seen["waiting"] == 1  # handed beside the loop, which flew on until 12.1
    answer = answers[12.0].result()
    assert answer.kind is EventKind.GOAL_ACCEPTED and answer.t_s == 12.105
    assert answer.text.endswith("[planned from the reference at 12.250s, asked at 12.000s]")
    assert answer in events  # out of the step that took it
    goal = np.array(ned_to_xyz(*GOAL_NED))
    alone = plan_from_reference(core.params, 12.25, seen["ahead"], goal, seen["limits"])
    flown = core.mission.trajectory(12.3)
    assert flown is not None and flown.t0_s == 12.25
    assert np.array_equal(flown.coeffs, alone.trajectory.coeffs)
    assert answer.certificate == alone.certificate
    assert alone.certificate.binding.startswith("motor")  # under the post-fault bounds
    np.testing.assert_allclose(flown.derivs(12.25), seen["ahead"], atol=1e-9)  # continuous


@pytest.mark.parametrize(
    ("asks", "finish_at", "why"),
    [
        ({12.0: GOAL_NED}, 12.4, "planned too late (0.155 s after its start)"),
        ({6.0: GOAL_NED}, 6.6, "the bounds changed while it was planned"),  # the diagnosis
        (
            {12.0: GOAL_NED, 12.05: (-1.2, 0.0, -0.5)},
            12.1,
            "goal refused: superseded by a later request",
        ),
    ],
)
def test_a_goal_planned_beside_the_loop_is_refused_if_it_no_longer_fits(
    asks: dict[float, tuple[float, float, float]], finish_at: float, why: str
) -> None:
    goals = {t: GoTo(goal) for t, goal in asks.items()}
    _, answers, events = fly_asking(HeldSearches(), goals, finish_at, finish_at + 0.1)
    first = answers[min(asks)].result()
    assert first.kind is EventKind.GOAL_REFUSED and why in first.text, first.text
    assert GOAL_BESIDE.search(first.text)  # the replay asks for it when it was asked
    if len(asks) > 1:  # the later goal is flown
        later = answers[max(asks)].result()
        assert later.kind is EventKind.GOAL_ACCEPTED and later in events


def test_in_lockstep_a_goal_is_planned_in_its_period() -> None:
    core = CompanionCore(cs.load(PAPER_LAB))
    answers: dict[float, Any] = {}

    def each(t: float) -> None:
        if t == 12.0:
            answers[t] = core.request(t, GoTo(GOAL_NED))

    fly(core, 12.05, each)
    answer = answers[12.0]
    assert isinstance(answer, Event) and answer.kind is EventKind.GOAL_ACCEPTED
    assert "planned from the reference" not in answer.text


def test_a_goal_planned_beside_the_loop_under_bounds_since_changed_is_refused() -> None:
    """A diagnosis (Γ̂, so the bounds of (30)) without a new reference in between."""

    def diagnosed(core: CompanionCore) -> None:
        core.mission.gamma = (1.0, 0.7, 1.0, 1.0)

    _, answers, events = fly_asking(HeldSearches(), {3.0: GoTo(GOAL_NED)}, 3.0, 3.1, diagnosed)
    answer = answers[3.0].result()
    assert answer.kind is EventKind.GOAL_REFUSED and answer in events
    assert "the bounds changed while it was planned" in answer.text


def test_a_bug_in_a_goal_planned_beside_the_loop_refuses_the_goal_only() -> None:
    held = HeldSearches()

    def broken(core: CompanionCore) -> None:
        held.waiting = [(f, lambda *a: 1 / 0, args) for f, _, args in held.waiting]

    core, answers, events = fly_asking(held, {3.0: GoTo(GOAL_NED)}, 3.0, 3.5, broken)
    answer = answers[3.0].result()
    assert answer.kind is EventKind.GOAL_REFUSED and answer in events
    assert "its planning failed (ZeroDivisionError" in answer.text
    assert not core.motors_stopped  # flying on, to the mission's goal
    assert not np.array_equal(core.mission.goal_xyz, ned_to_xyz(*GOAL_NED))


def test_a_landing_after_a_fault_is_planned_beside_the_loop_too() -> None:
    held, seen = HeldSearches(), {}
    asks: dict[float, Request] = {14.0: Land(), 14.01: Land()}  # the first superseded
    watch = lambda core: seen.setdefault("limits", core.mission.limits())  # noqa: E731
    core, answers, events = fly_asking(held, asks, 14.05, 14.3, watch)
    first, answer = answers[14.0].result(), answers[14.01].result()
    assert first.kind is EventKind.REQUEST_REFUSED and first in events
    assert first.text.startswith("land refused: superseded by a later request")
    assert answer.kind is EventKind.COMMAND and answer.t_s == 14.055 and answer in events
    assert answer.text.startswith("landing at (-1.50, 0.00) NED")
    assert answer.text.endswith("[planned from the reference at 14.260s, asked at 14.010s]")
    alone = plan_landing(core.params, 14.26, core.mission.reference_at(14.26), seen["limits"])
    flown = core.mission.trajectory(14.3)
    assert flown is not None and flown.t0_s == 14.26
    assert np.array_equal(flown.coeffs, alone.trajectory.coeffs)
    assert core.mission.landing and flown.goal_xyz[2] == pytest.approx(0.0, abs=1e-12)
    assert isinstance(core.request(14.3, Land()), Event)  # under way: answered at once


def test_in_lockstep_a_landing_is_planned_in_its_period() -> None:
    core = CompanionCore(cs.load(PAPER_LAB))
    answers: dict[float, Any] = {}
    fly(
        core, 14.05, lambda t: answers.setdefault(t, core.request(t, Land())) if t == 14.0 else None
    )
    assert isinstance(answers[14.0], Event) and answers[14.0].kind is EventKind.COMMAND
    assert core.mission.trajectory(14.05).t0_s == 14.0  # type: ignore[union-attr]


def square(goal_ned_m: tuple[float, float, float]) -> UploadRoute:
    return UploadRoute((Waypoint(0, goal_ned_m), Waypoint(1, (-1.0, -0.5, -0.6))))


def test_a_mission_start_after_a_fault_is_planned_beside_the_loop_too() -> None:
    held, seen = HeldSearches(), {}
    asks: dict[float, Request] = {14.0: square(GOAL_NED), 14.01: StartRoute(0)}
    watch = lambda core: seen.setdefault("limits", core.mission.limits())  # noqa: E731
    core, answers, events = fly_asking(held, asks, 14.05, 14.3, watch)
    assert isinstance(answers[14.0], Event)  # the upload: at once
    answer = answers[14.01].result()
    assert answer.kind is EventKind.PLAN and answer.t_s == 14.055 and answer in events
    assert answer.text.startswith("plan (mission item 0): t_f")
    assert answer.text.endswith("[planned from the reference at 14.260s, asked at 14.010s]")
    goal = np.array(ned_to_xyz(*GOAL_NED))
    now = core.mission.reference_at(14.26)  # at rest, where the new leg starts
    alone = plan_from_reference(core.params, 14.26, now, goal, seen["limits"])
    flown = core.mission.trajectory(14.3)
    assert flown is not None and flown.t0_s == 14.26
    assert np.array_equal(flown.coeffs, alone.trajectory.coeffs)
    assert answer.certificate == alone.certificate
    assert core.mission.leg == Waypoint(0, GOAL_NED) and len(core.mission.queue) == 1


def test_a_mission_start_planned_for_a_mission_since_replaced_is_refused() -> None:
    asks: dict[float, Request] = {
        14.0: square(GOAL_NED), 14.01: StartRoute(0), 14.02: square((-1.2, 0.0, -0.5)),
    }  # fmt: skip
    _, answers, events = fly_asking(HeldSearches(), asks, 14.05, 14.1)
    answer = answers[14.01].result()
    assert answer.kind is EventKind.REQUEST_REFUSED and answer in events
    assert answer.text.startswith("mission start refused: the mission changed while it was")


def test_the_reference_until_a_goal_starts_is_kept_as_it_was_planned_from() -> None:
    """Asked at 10.2 s: the paper's move after its stop (t_r2 10.426 s) starts before the
    goal's plan does (10.45 s), and the plan starts from that move's state."""
    core, answers, _ = fly_asking(HeldSearches(), {10.2: GoTo(GOAL_NED)}, 10.2, 10.5)
    answer = answers[10.2].result()
    assert answer.kind is EventKind.GOAL_ACCEPTED and answer.t_s == 10.205
    starts = [s.t0_s for s in core.mission.segments]
    assert starts == sorted(starts) and starts[-1] == 10.45 and 10.4 < starts[-2] < 10.45
    before, after = core.mission.reference_at(10.45 - 1e-9), core.mission.reference_at(10.45)
    np.testing.assert_allclose(before, after, atol=1e-5)  # position to snap: no step
    assert np.max(np.abs(before[1:])) > 1e-4  # moving there: the paper's move was kept


@pytest.mark.parametrize(
    ("asks", "why"),
    [
        ({6.42: GoTo(GOAL_NED)}, "goal refused: the reference changed while it was planned"),
        ({3.0: GoTo(GOAL_NED), 3.01: Terminate()}, "goal refused: the motors are stopped"),
    ],
)
def test_a_goal_whose_flight_changed_while_it_was_planned_is_refused(
    asks: dict[float, Request], why: str
) -> None:
    """At 6.42 s (t_r, the bounds of (30) already in force) the decision's re-plan comes
    in before the goal's plan does; at 3.01 s the motors are cut."""
    first = min(asks)
    _, answers, events = fly_asking(HeldSearches(), asks, first + 0.01, first + 0.05)
    answer = answers[first].result()
    assert answer.kind is EventKind.GOAL_REFUSED and answer in events
    assert answer.text.startswith(why), answer.text


def test_a_landing_asked_while_a_goal_is_planned_lands() -> None:
    """Landing, then a goal (which would end the landing) and a landing again before the
    goal's plan is in: the last word is the landing's, as in lockstep."""
    held = HeldSearches()
    asks: dict[float, Request] = {3.0: Land(), 3.2: GoTo(GOAL_NED), 3.21: Land()}
    watch = lambda core: held.finish() if core._last_t_s == 3.0 else None  # noqa: E731
    core, answers, _ = fly_asking(held, asks, 3.3, 3.4, watch)
    assert answers[3.2].result().text.startswith("goal refused: superseded by a later request")
    assert answers[3.21].result().text.startswith("landing already under way")
    assert core.mission.landing
