"""The estimator's next gain computed ahead, while the plant steps (companion/fdd/ukf.py):
the same estimates as the update computed in full, bit for bit, in flight and when the
inputs change or the filter fails in between."""

from __future__ import annotations

from dataclasses import astuple

import numpy as np
import pytest

from companion.core import CompanionCore
from companion.fdd.ukf import FaultEstimator, RandomWalkUKF
from companion.model import ModelParams
from companion.scenario import CompanionScenario, MissionSpec, Mode
from companion.state import state_vector
from sitl.faults import ScheduledFault
from sitl.plant import Plant
from sitl.scenario import PlantScenario

P = ModelParams()


def _bytes(out: object) -> list[object]:
    """Every array and number of an estimate as bytes (its reset text as it is)."""
    return [v if v is None or isinstance(v, str) else np.float64(v).tobytes() for v in astuple(out)]


def _samples(rng: np.random.Generator, n: int) -> list[np.ndarray]:
    x = np.zeros(12)
    out = []
    for _ in range(n):
        x = x + rng.normal(0.0, 0.002, 12)
        out.append(x.copy())
    return out


def _pair() -> tuple[FaultEstimator, FaultEstimator]:
    from companion.fdd.config import UkfConfig

    return FaultEstimator(P, UkfConfig()), FaultEstimator(P, UkfConfig())


def _count_full_updates(est: FaultEstimator, monkeypatch: pytest.MonkeyPatch) -> list[int]:
    """Every ``predict`` of ``est``'s filter (made only when no prepared gain is used)."""
    calls: list[int] = []
    real = est.ukf.predict
    monkeypatch.setattr(est.ukf, "predict", lambda: calls.append(1) or real())
    return calls


def test_a_prepared_gain_gives_the_full_updates_estimates_bit_for_bit(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    rng = np.random.default_rng(4)
    ahead, full = _pair()
    full_updates = _count_full_updates(ahead, monkeypatch)
    pwm = np.full(4, P.hover_pwm_norm)
    for x in _samples(rng, 400):
        a, b = ahead.step(x, P.control_period_s), full.step(x, P.control_period_s)
        assert _bytes(a) == _bytes(b)
        pwm = np.clip(pwm + rng.normal(0.0, 0.001, 4), 0.0, P.pwm_max_norm)
        ahead.commanded(pwm)
        full.commanded(pwm)
        ahead.prepare()
    assert full_updates == []  # every update was the prepared gain's (the first has none)
    assert np.any(ahead.ukf.x != 0.0)  # and the estimate moved


def test_a_gap_after_preparing_is_handled_as_without_it(monkeypatch: pytest.MonkeyPatch) -> None:
    """A sample that does not follow by one period restarts the one-step model: the
    prepared gain is not used, and the estimates stay the full computation's."""
    rng = np.random.default_rng(5)
    ahead, full = _pair()
    full_updates = _count_full_updates(ahead, monkeypatch)
    pwm = np.full(4, P.hover_pwm_norm)
    for k, x in enumerate(_samples(rng, 200)):
        gap = 3 * P.control_period_s if k % 37 == 36 else P.control_period_s
        assert _bytes(ahead.step(x, gap)) == _bytes(full.step(x, gap))
        ahead.commanded(pwm)
        full.commanded(pwm)
        ahead.prepare()
    assert ahead.gaps == full.gaps == 5
    assert full_updates == []  # after a gap the next period's gain is prepared afresh


def test_a_filter_changed_in_place_after_preparing_is_not_corrected_with_the_old_gain() -> None:
    rng = np.random.default_rng(6)
    ahead, full = _pair()
    pwm = np.full(4, P.hover_pwm_norm)
    resets = []
    for k, x in enumerate(_samples(rng, 60)):
        if k == 30:  # after prepare(): a numerical failure, as from an overflow
            ahead.ukf.P[:] = np.nan
            full.ukf.P[:] = np.nan
        a, b = ahead.step(x, P.control_period_s), full.step(x, P.control_period_s)
        assert _bytes(a) == _bytes(b)
        resets.append(a.reset)
        ahead.commanded(pwm)
        full.commanded(pwm)
        ahead.prepare()
    assert [k for k, r in enumerate(resets) if r] == [30]
    assert "infs or NaNs" in str(resets[30]) and ahead.resets == full.resets == 1


def test_an_error_met_while_preparing_is_raised_where_the_update_would_meet_it() -> None:
    rng = np.random.default_rng(8)
    ahead, full = _pair()
    pwm = np.full(4, P.hover_pwm_norm)
    texts = []
    for k, x in enumerate(_samples(rng, 40)):
        a, b = ahead.step(x, P.control_period_s), full.step(x, P.control_period_s)
        assert _bytes(a) == _bytes(b)
        texts.append(a.reset)
        ahead.commanded(pwm)
        full.commanded(pwm)
        if k == 20:  # not positive definite: the next Cholesky factorisation fails
            ahead.ukf.P = -np.eye(4)
            full.ukf.P = -np.eye(4)
        ahead.prepare()
        if k == 20:
            assert isinstance(ahead._prepared[1], np.linalg.LinAlgError)  # type: ignore[index]
    assert [t for t in texts if t] == [texts[21]] and "LinAlgError" in str(texts[21])


def test_a_flight_with_the_gain_prepared_every_period_is_the_same_flight(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The core in one process, the fault diagnosed and compensated, with ``prepare``
    between the periods, with only ``settle`` (the session's call once the command is out)
    and with neither: every command, estimate and event the same."""
    sc = CompanionScenario(mode=Mode.FTC_REPLAN, mission=MissionSpec(start_at_s=1.0))
    plant_sc = PlantScenario(faults=(ScheduledFault(2, 0.3, 2.0),))
    full_updates = {"prepare": 0, "settle": 0, "neither": 0}
    real = RandomWalkUKF.predict
    runs = []
    for between in full_updates:

        def counted(ukf: RandomWalkUKF, between: str = between) -> None:
            full_updates[between] += 1
            real(ukf)

        monkeypatch.setattr(RandomWalkUKF, "predict", counted)
        plant = Plant(plant_sc, np.random.default_rng(3))
        core = CompanionCore(sc)
        outs = []
        while plant.t_s < 8.0:
            m = plant.measure()
            x = state_vector(m.pos_xyz_m, m.vel_xyz_mps, m.euler_rad, m.rates_radps)
            out = core.step(plant.t_s, x)
            outs.append(
                (out.pwm_norm.tobytes(), *_bytes(out.estimate), [e.text for e in out.events])
            )
            if between == "prepare":
                core.prepare()
            elif between == "settle":
                core.settle()
            p1, p2, p3, p4 = (float(u) for u in out.pwm_norm)
            plant.step((p1, p2, p3, p4))
        runs.append((outs, core.diagnoser.diagnosis))
    assert runs[0][0] == runs[1][0] == runs[2][0]
    assert runs[0][1] is not None  # the fault was diagnosed
    steps = len(runs[0][0])
    assert full_updates == {"prepare": 0, "settle": steps - 1, "neither": steps - 1}
