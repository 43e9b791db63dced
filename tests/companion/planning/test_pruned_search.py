"""The search's shortcut (planner ``_Bounds.worst_of``): the exact extrema only for the rows
that could hold the worst excess. Its enclosure must contain each row's true range, and
the worst excess it returns must be the full computation's, bit for bit."""

from __future__ import annotations

from dataclasses import replace
from fractions import Fraction
from math import radians

import numpy as np
import pytest

import companion.planning.planner as planner
from companion.model import ModelParams
from companion.planning.extrema import enclosure, extrema
from companion.planning.quadrotor import Limits, reserve_share, signal_rows
from companion.planning.stop import stop_coeffs

P = ModelParams(mass_kg=1.6)
POST = replace(
    reserve_share(P, Limits(radians(15), radians(15), 1.0, (1.0, 0.7, 1.0, 1.0)), 0.03),
    tilt=True,
)


def _stop_rows(rng: np.random.Generator, limits: Limits) -> tuple[np.ndarray, float]:
    """The rows of a stop from a random moving, tilted start: degree 35 with the tilt, and
    coefficients up to 1e10 for values of 0.03 (what makes rounding matter)."""
    d = np.zeros((5, 3))
    d[0] = rng.uniform(-1.0, 1.0, 3)
    d[1] = rng.normal(0.0, 0.6, 3)
    d[2, :2] = rng.normal(0.0, 2.0, 2)
    d[3, :2] = rng.normal(0.0, 4.0, 2)
    d[4, :2] = rng.normal(0.0, 20.0, 2)
    t_s = float(rng.uniform(0.3, 4.0))
    return signal_rows(P, stop_coeffs(d, t_s), t_s, limits), t_s


def _exact_values(row: np.ndarray, taus: list[Fraction]) -> list[Fraction]:
    """The row's values at ``taus``, in exact arithmetic."""
    c = [Fraction(float(v)) for v in row]
    values = []
    for tau in taus:
        acc = Fraction(0)
        for coef in reversed(c):
            acc = acc * tau + coef
        values.append(acc)
    return values


def test_the_enclosure_bounds_the_true_range_and_what_extrema_computes() -> None:
    rng = np.random.default_rng(7)
    checked = 0
    for _ in range(6):
        rows, _ = _stop_rows(rng, POST)
        e, ext = enclosure(rows), extrema(rows)
        for i in range(rows.shape[0]):
            dense = _exact_values(rows[i], [Fraction(k, 400) for k in range(401)])
            assert Fraction(float(e.lower[i])) <= min(dense)
            assert max(dense) <= Fraction(float(e.upper[i]))
            assert e.lower[i] <= ext.min_value[i] and ext.max_value[i] <= e.upper[i]
            checked += 1
    assert checked == 6 * 6


def _missed_extremum_rows(bounds: planner._Bounds, limits: Limits) -> tuple[np.ndarray, float]:
    """A degree-35 row whose interior minimum the roots miss (negated: a missed maximum),
    its computed maximum just under motor 1's bound, among constant rows in the middle of
    their ranges; and its sampled excess, more than the computed one. The row is the one
    of the first 60 random stops whose roots miss most: which row that is depends on the
    machine's LAPACK kernels (an Intel Xeon's missed stop 37's yaw pair at tau 0.93, an
    AMD EPYC's finds that one and misses others)."""
    rng = np.random.default_rng(1)
    misses = []
    for _ in range(60):
        stop_rows, _ = _stop_rows(rng, limits)
        e, ext = enclosure(stop_rows), extrema(stop_rows)
        misses += [
            (float(m), row) for m, row in zip(ext.min_value - e.sampled_lo, stop_rows, strict=True)
        ]
    miss, missed = max(misses, key=lambda m: m[0])
    assert miss > 1e-6  # the roots miss a minimum the samples see
    rows = np.zeros((12, stop_rows.shape[1]))
    for r in range(12):  # constants in the middle of their ranges
        js = np.flatnonzero(r == bounds.ROW)
        hi = min(bounds.bound[j] for j in js if bounds.SIGN[j] > 0)
        lo = max(-bounds.bound[j] for j in js if bounds.SIGN[j] < 0)
        rows[r, 0] = 0.5 * (hi + lo)
    rows[0] = -missed
    rows[0, 0] += bounds.bound[0] - 0.0001 - extrema(rows[:1]).max_value[0]  # just under it
    return rows, (enclosure(rows).sampled_hi[0] - bounds.bound[0]) / bounds.scale[0]


def test_a_sign_only_answer_takes_the_roots_word_over_the_samples() -> None:
    """The samples of the missed-extremum row exceed its bound, its computed extrema do
    not: the full computation calls the duration feasible, and so must the shortcut (found
    by review: on the samples' word alone it called it infeasible, and a Brent bracket with
    two feasible ends then raised)."""
    limits = replace(POST, yaw_shift_max=0.001, grace_s=0.2)
    bounds = planner._Bounds(P, limits)
    rows, sampled = _missed_extremum_rows(bounds, limits)
    computed = (extrema(rows).max_value[0] - bounds.bound[0]) / bounds.scale[0]
    rows[0, 0] -= 0.5 * (computed + sampled) * bounds.scale[0]  # between the two
    full = bounds.worst_of(rows)
    assert full[0] <= 0.0 < (enclosure(rows).sampled_hi[0] - bounds.bound[0]) / bounds.scale[0]
    quick = bounds.worst_of(rows, sign_only=True)
    assert quick[1] >= 0 and quick[:3] == full[:3]


def test_a_row_whose_extremum_extrema_misses_is_not_left_out() -> None:
    """A degree-35 row whose interior extremum the roots miss: its samples show more than
    its computed extrema. A constant row whose excess
    lies in between holds the worst excess of the full computation; the shortcut must
    not leave it out on the samples' word (found by review)."""
    limits = replace(POST, yaw_shift_max=0.001, grace_s=0.2)
    bounds = planner._Bounds(P, limits)
    rows, sampled = _missed_extremum_rows(bounds, limits)
    computed = (extrema(rows).max_value[0] - bounds.bound[0]) / bounds.scale[0]
    assert sampled > computed  # the roots miss the extremum the samples see
    rows[1, 0] = bounds.bound[1] + 0.5 * (computed + sampled) * bounds.scale[1]
    full = bounds.worst(extrema(rows))
    assert full[1] == 1  # the constant row holds the full computation's worst excess
    assert bounds.worst_of(rows)[:3] == full


@pytest.mark.parametrize(
    "limits", [POST, replace(POST, yaw_shift_max=0.001, grace_s=0.2)], ids=["motors", "yaw-free"]
)
def test_the_worst_excess_is_the_full_computations_bit_for_bit(
    limits: Limits, monkeypatch: pytest.MonkeyPatch
) -> None:
    sizes: list[int] = []
    real = planner.extrema

    def counted(rows: np.ndarray) -> object:
        sizes.append(rows.shape[0])
        return real(rows)

    rng = np.random.default_rng(11)
    bounds = planner._Bounds(P, limits)
    cases = [_stop_rows(rng, limits)[0] for _ in range(150)]
    monkeypatch.setattr(planner, "extrema", counted)
    fast = [bounds.worst_of(rows) for rows in cases]
    monkeypatch.undo()
    full = [bounds.worst(extrema(rows)) for rows in cases]
    assert [np.float64(v).tobytes() for v, *_ in fast] == [
        np.float64(v).tobytes() for v, _, _ in full
    ]
    assert [(j, tau) for _, j, tau, _ in fast] == [(j, tau) for _, j, tau in full]
    n_rows = cases[0].shape[0]
    assert min(sizes) < n_rows  # the shortcut was taken, not only the full computation


@pytest.mark.parametrize(
    "limits", [POST, replace(POST, yaw_shift_max=0.001, grace_s=0.2)], ids=["motors", "yaw-free"]
)
def test_a_sign_only_answer_is_exact_or_a_lower_bound_of_a_positive_excess(
    limits: Limits, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Asked only for the sign, ``worst_of`` either answers as in full, bit for bit, or
    (no bound named) with a positive value at most the full computation's excess, from
    one row's roots; a duration the full computation finds feasible is never called
    infeasible."""
    rng = np.random.default_rng(23)
    bounds = planner._Bounds(P, limits)
    real = planner.extrema
    roots: list[int] = []

    def counted(rows: np.ndarray) -> object:
        roots.append(rows.shape[0])
        return real(rows)

    shortcut = 0
    for _ in range(150):
        rows, _ = _stop_rows(rng, limits)
        full = bounds.worst_of(rows)
        roots.clear()
        monkeypatch.setattr(planner, "extrema", counted)
        quick = bounds.worst_of(rows, sign_only=True)
        monkeypatch.undo()
        if quick[1] >= 0:
            assert np.float64(quick[0]).tobytes() == np.float64(full[0]).tobytes()
            assert quick[1:3] == full[1:3]
            continue
        shortcut += 1
        assert roots == [1]  # one row's eigenvalue problem solved
        assert 0.0 < quick[0] <= full[0]
    assert 0 < shortcut < 150  # both paths taken


def _moving_starts(rng: np.random.Generator, n: int) -> list[np.ndarray]:
    starts = []
    for _ in range(n):
        d = np.zeros((5, 3))
        d[0] = [-0.4, 0.1, 0.5]
        d[1, :2] = rng.normal(0.0, 0.4, 2)
        d[2, :2] = rng.normal(0.0, 1.0, 2)
        d[3, :2] = rng.normal(0.0, 2.0, 2)
        d[4, :2] = rng.normal(0.0, 5.0, 2)
        starts.append(d)
    return starts


def test_the_searches_find_the_same_durations_with_and_without_the_sign_only_shortcut(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Re-plans and stops from moving starts, yaw-free, with the probes' shortcut and with
    every probe computed in full: the same plans, to the bit, or the same refusal."""
    from companion.errors import InfeasibleError
    from companion.planning.planner import plan_from_state
    from companion.planning.stop import plan_stop

    limits = replace(POST, yaw_shift_max=0.002, grace_s=0.0)
    goal = np.array([-1.5, 0.0, 0.5])
    starts = _moving_starts(np.random.default_rng(5), 12)

    def plans() -> list[object]:
        out: list[object] = []
        for d in starts:
            for make in (
                lambda d: plan_from_state(P, 0.0, d, goal, limits),
                lambda d: plan_stop(P, 0.0, d, limits),
            ):
                try:
                    out.append(make(d).trajectory.coeffs.tobytes())
                except InfeasibleError as exc:
                    out.append(str(exc))
        return out

    calls = {"quick": 0}
    real = planner._Bounds.worst_of

    def counted(self: planner._Bounds, rows: np.ndarray, sign_only: bool = False) -> object:
        out = real(self, rows, sign_only)
        calls["quick"] += out[1] < 0
        return out

    monkeypatch.setattr(planner._Bounds, "worst_of", counted)
    quick = plans()
    monkeypatch.setattr(
        planner._Bounds, "worst_of", lambda self, rows, sign_only=False: real(self, rows)
    )
    full = plans()
    assert calls["quick"] > 0  # the shortcut decided some probes
    assert quick == full
    assert any(isinstance(x, bytes) for x in full)
