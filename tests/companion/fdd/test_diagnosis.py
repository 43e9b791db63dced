"""The decision rule after a first diagnosis: second faults, growing faults, faults that go
away (synthetic estimate sequences; the UKF's own behaviour is in test_ukf.py)."""

import numpy as np
import pytest

from companion.fdd.diagnosis import Diagnoser, DiagnosisConfig, Phase

DT = 0.005


def run(w_of_t, duration_s: float, seed: int = 3) -> tuple[Diagnoser, list[tuple[float, Phase]]]:
    rng = np.random.default_rng(seed)
    d = Diagnoser(DiagnosisConfig())
    phases = []
    for k in range(int(duration_s / DT)):
        t = k * DT
        w = np.clip(np.asarray(w_of_t(t), float) + rng.normal(0.0, 0.01, 4), 0.0, 1.0)
        if (ph := d.update(t, w)) is not None:
            phases.append((t, ph))
    return d, phases


def test_spec_defaults_of_the_rule() -> None:
    cfg = DiagnosisConfig()
    assert (cfg.threshold, cfg.persistence_steps, cfg.settle_steps) == (0.08, 10, 40)
    assert (cfg.settle_tol, cfg.max_identify_steps) == (0.01, 100)


def test_a_second_fault_on_another_motor_is_diagnosed_too() -> None:
    d, phases = run(lambda t: (0, 0.3 if t >= 1 else 0, 0.2 if t >= 3 else 0, 0), 5.0)
    assert [p for _, p in phases] == [Phase.DETECTED, Phase.DIAGNOSED] * 2
    first, second = d.history
    assert first.motors == (2,) and first.losses[0] == pytest.approx(0.3, abs=0.01)
    assert second.motors == (2, 3)
    assert second.gamma == pytest.approx((1.0, 0.7, 0.8, 1.0), abs=0.01)
    assert 3.0 < second.t_detect_s < 3.1 and d.t_detect_s == first.t_detect_s


def test_a_growing_loss_is_followed() -> None:
    d, _ = run(lambda t: (0, 0, min(max(t - 1.0, 0.0) / 5.0, 1.0) * 0.3, 0), 9.0)
    assert len(d.history) >= 3  # diagnosed early, then again as it grows
    assert d.history[0].losses[0] < 0.15
    # the rule follows to within its threshold: a change smaller than 0.08 is not a new fault
    assert d.diagnosis is not None and d.diagnosis.losses[0] == pytest.approx(0.3, abs=0.08)
    assert d.diagnosis.losses[0] > 0.2


def test_an_intermittent_fault_is_cleared_when_it_goes_away() -> None:
    d, _ = run(lambda t: (0, 0, 0, 0.3 if t >= 1 and (t - 1) % 2 < 1 else 0), 4.9)
    on_off = [h.motors for h in d.history]
    assert on_off == [(4,), (), (4,), ()]  # on at 1 s, off at 2 s, on at 3 s, off at 4 s
    assert d.history[2].gamma[3] == pytest.approx(0.7, abs=0.02)
    assert d.history[3].gamma == (1.0, 1.0, 1.0, 1.0)


def test_no_new_detection_while_the_estimates_are_not_trusted() -> None:
    d = Diagnoser(DiagnosisConfig())
    for k in range(200):
        d.update(k * DT, np.array([0.0, 0.5, 0.0, 0.0]), trusted=False)
    assert d.phase is Phase.HEALTHY and not d.history


@pytest.mark.parametrize("samples", [9, 10])
def test_detection_needs_ten_samples_above_the_threshold(samples: int) -> None:
    """The rule's persistence (docs/FDD.md: 10 samples of ŵ above 0.08), exercised rather
    than read: nine samples above the threshold detect nothing, ten detect."""
    d = Diagnoser(DiagnosisConfig())
    phases = [d.update(k * DT, np.array([0.0, 0.081, 0.0, 0.0])) for k in range(samples)]
    phases.append(d.update(samples * DT, np.zeros(4)))
    detected = [k for k, ph in enumerate(phases) if ph is Phase.DETECTED]
    assert detected == ([9] if samples == 10 else [])
    below = Diagnoser(DiagnosisConfig())
    assert all(below.update(k * DT, np.full(4, 0.079)) is None for k in range(50))


def test_identification_ends_100_samples_after_detection_at_the_latest() -> None:
    """SPEC 3.3: diagnosed within 100 samples, even if the estimate never settles."""
    d = Diagnoser(DiagnosisConfig())
    k, phase = 0, None
    while phase is not Phase.DETECTED:
        phase = d.update(k * DT, np.array([0.0, 0.3, 0.0, 0.0]))
        k += 1
    t_detect = (k - 1) * DT
    n = 0
    while phase is not Phase.DIAGNOSED:  # an estimate that keeps drifting never settles
        n += 1
        phase = d.update((k + n) * DT, np.array([0.0, 0.3 + 0.002 * n, 0.0, 0.0]))
    assert n == 100
    assert d.diagnosis is not None and d.diagnosis.t_detect_s == t_detect
    assert d.diagnosis.motors == (2,)
