"""A decision's memo (companion/planning/memo.py): what the planner computes inside
``remembering`` is the same bit for bit as without it, what it meets again costs nothing,
and the memo is the opening context's alone and gone after it."""

from __future__ import annotations

import threading
from dataclasses import replace
from math import radians

import numpy as np
import pytest

import companion.decision as decision
import companion.planning.extrema as extrema_mod
import companion.planning.quadrotor as quadrotor
from companion.errors import InfeasibleError
from companion.model import ModelParams
from companion.planning import memo
from companion.planning.planner import plan_from_state
from companion.planning.quadrotor import Limits, reserve_share
from companion.planning.stop import plan_stop

P = ModelParams(mass_kg=1.6)
POST = replace(
    reserve_share(P, Limits(radians(15), radians(15), 1.0, (1.0, 0.7, 1.0, 1.0)), 0.03),
    tilt=True,
    yaw_shift_max=0.002,
    grace_s=0.2,
)
GOAL = np.array([-1.5, 0.0, 0.5])


def _starts(n: int) -> list[np.ndarray]:
    rng = np.random.default_rng(11)
    out = []
    for _ in range(n):
        d = np.zeros((5, 3))
        d[0] = [rng.uniform(-1.0, 0.0), 0.1 * rng.standard_normal(), 0.5]
        d[1] = rng.normal(0.0, 0.5, 3)
        d[2, :2] = rng.normal(0.0, 1.5, 2)
        d[3, :2] = rng.normal(0.0, 3.0, 2)
        d[4, :2] = rng.normal(0.0, 10.0, 2)
        out.append(d)
    return out


def _plans(starts: list[np.ndarray], limits: list[Limits]) -> list[object]:
    """Every stop and direct plan (or refusal) from ``starts`` under each of ``limits``,
    as bytes and text: the numbers exactly."""
    out: list[object] = []
    for lim in limits:
        for d in starts:
            for direct in (False, True):
                try:
                    p = (
                        plan_from_state(P, 2.0, d, GOAL, lim, widen=True)
                        if direct
                        else plan_stop(P, 2.0, d, lim)
                    )
                except InfeasibleError as exc:
                    out.append(("refused", type(exc).__name__, str(exc)))
                else:
                    out.append((p.trajectory.coeffs.tobytes(), repr(p.certificate)))
    return out


def _count(monkeypatch: pytest.MonkeyPatch) -> dict[str, int]:
    """How often the rows and the long rows' roots (those the memo keeps) are computed."""
    counts = {"rows": 0, "roots": 0}
    rows, roots = quadrotor._signal_rows, extrema_mod._extrema

    def counted_rows(*args: object) -> np.ndarray:
        counts["rows"] += 1
        return rows(*args)  # type: ignore[arg-type]

    def counted_roots(c: np.ndarray) -> extrema_mod.Extrema:
        counts["roots"] += c.shape[1] >= extrema_mod.MEMO_MIN_COEFFS
        return roots(c)

    monkeypatch.setattr(quadrotor, "_signal_rows", counted_rows)
    monkeypatch.setattr(extrema_mod, "_extrema", counted_roots)
    return counts


def test_plans_in_a_decisions_memo_are_the_same_numbers(monkeypatch: pytest.MonkeyPatch) -> None:
    """The decision's rounds (twice the yaw shift, then a PWM grace) and limits that
    differ in each thing the rows depend on (the angles' grace, the tilt, yaw free or
    not) from the same starts: inside the memo the same plans and refusals as without
    it, bit for bit, with the repeated rows and roots taken from it."""
    starts = _starts(6)
    rounds = [
        replace(POST, yaw_shift_max=0.0),  # first: its rows are a yaw-free plan's first six
        POST,
        replace(POST, yaw_shift_max=2 * POST.yaw_shift_max),
        replace(POST, yaw_shift_max=2 * POST.yaw_shift_max, pwm_grace_s=0.2),
        replace(POST, grace_s=0.4),
        replace(POST, tilt=False),
    ]
    counts = _count(monkeypatch)
    without = _plans(starts, rounds)
    computed = dict(counts)
    counts.update(rows=0, roots=0)
    with memo.remembering():
        kept = _plans(starts, rounds)
        again = dict(counts)
        assert _plans(starts, rounds) == kept  # all of it met again: nothing computed
        assert counts == again
    assert kept == without
    assert any(isinstance(k, tuple) and k[0] == "refused" for k in kept)  # both outcomes
    assert any(isinstance(k, tuple) and isinstance(k[0], bytes) for k in kept)
    assert again["rows"] < computed["rows"] and again["roots"] < computed["roots"]
    assert memo.active() is None  # gone with the block


def test_a_decision_opens_the_memo(monkeypatch: pytest.MonkeyPatch) -> None:
    seen: list[memo.Memo | None] = []

    def check(*args: object) -> None:
        seen.append(memo.active())
        raise RuntimeError("looked")

    monkeypatch.setattr(decision, "check_with_feedback", check)
    with pytest.raises(RuntimeError, match="looked"):
        decision.decide(P, None, None, GOAL, POST)  # type: ignore[arg-type]
    assert len(seen) == 1 and seen[0] is not None and memo.active() is None


def test_the_memo_is_the_opening_contexts_alone() -> None:
    seen: list[memo.Memo | None] = []
    with memo.remembering() as mine:
        thread = threading.Thread(target=lambda: seen.append(memo.active()))
        thread.start()
        thread.join()
        with memo.remembering() as inner:  # nested: the same memo
            assert inner is mine
        assert memo.active() is mine
    assert seen == [None]


def test_a_full_memo_starts_over(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(memo, "MAX_ENTRIES", 3)
    m = memo.Memo()
    for k in range(3):
        m.put("rows", k, k)
    assert m.get("rows", 2) == 2
    m.put("rows", 3, 3)
    assert m.get("rows", 0) is None and m.get("rows", 3) == 3
    assert m.get("roots", 3) is None  # each kind apart


def test_no_rows_have_no_extrema_in_the_memo_too() -> None:
    outside = extrema_mod.extrema(np.zeros((0, 20)))
    with memo.remembering():
        inside = extrema_mod.extrema(np.zeros((0, 20)))
    assert [a.shape for a in inside] == [a.shape for a in outside] == [(0,)] * 4


def test_rows_are_read_only_in_and_out_of_the_memo() -> None:
    d = _starts(1)[0]
    from companion.planning.stop import stop_coeffs

    coeffs = stop_coeffs(d, 1.5)
    outside = quadrotor.signal_rows(P, coeffs, 1.5, POST)
    with memo.remembering():
        inside = quadrotor.signal_rows(P, coeffs, 1.5, POST)
        assert quadrotor.signal_rows(P, coeffs, 1.5, POST) is inside
    assert inside.tobytes() == outside.tobytes()
    for rows in (inside, outside):
        with pytest.raises(ValueError, match="read-only"):
            rows[0, 0] = 1.0
