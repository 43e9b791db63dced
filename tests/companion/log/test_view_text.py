"""The views' text from templates (companion/log/view_text.py) is what ``json`` writes of
``build_views``, byte for byte: random, special and repeated numbers, a reference that
stays (the text kept from the period before) or flips the sign of a zero."""

from __future__ import annotations

import math
import random

from companion.log.channels import LAYOUT, SIZE, build_views
from companion.log.view_text import PeriodText, compact_json

SPECIALS = (0.0, -0.0, math.nan, math.inf, -math.inf, 5e-324, 1e-310, 1.7e308, -1e-5, 1e16)
REF = (LAYOUT["ref"][0], LAYOUT["att_ref"][1])


def _json(pub_ns: int, v: list[float]) -> list[tuple[str, bytes]]:
    return [(k, compact_json(view).encode()) for k, view in build_views(0, pub_ns, v)]


def _period(rng: random.Random, previous: list[float] | None) -> list[float]:
    v = [rng.uniform(-10.0, 10.0) * 10.0 ** rng.randint(-9, 9) for _ in range(SIZE)]
    a, b = LAYOUT["saturated"]
    v[a:b] = [rng.choice((0.0, 1.0)) for _ in range(4)]
    a, b = LAYOUT["gamma"]
    if rng.random() < 0.5:
        v[a:b] = [math.nan] * 4  # no Γ̂ yet: null
    if previous is not None and rng.random() < 0.6:  # the reference stays, or a zero flips
        v[REF[0] : REF[1]] = previous[REF[0] : REF[1]]
        if rng.random() < 0.3:
            i = rng.randrange(*REF)
            v[i] = rng.choice((0.0, -0.0))
    if rng.random() < 0.2:  # angles stay finite (the state assembler's rule): no NaN there
        i = rng.choice([k for k in range(SIZE) if not 1 <= k <= 12 and not REF[0] <= k < REF[1]])
        v[i] = rng.choice(SPECIALS)
    return v


def test_the_templates_write_jsons_text() -> None:
    rng = random.Random(3)
    text = PeriodText()
    previous = None
    for _ in range(4000):
        v = _period(rng, previous)
        pub_ns = rng.randint(0, 10**13)
        views, texts = text.texts(pub_ns, v)
        got = list(texts)
        assert got == _json(pub_ns, v)
        assert views.t_s is v[0]  # the numbers for the figure, as they came
        previous = v


def test_a_zero_of_either_sign_in_the_reference_is_written_as_it_is() -> None:
    text = PeriodText()
    v = [0.5] * SIZE
    for zero in (0.0, -0.0, 0.0):
        v[REF[0]] = zero  # the same value to ==, not the same text
        assert list(text.texts(7, v)[1]) == _json(7, v)


def test_a_number_that_is_not_a_float_takes_json() -> None:
    v: list[float] = [0.25] * SIZE
    v[0] = 3  # an int: json writes "3"
    got = list(PeriodText().texts(0, v)[1])
    assert got == _json(0, v) and got[0][1].startswith(b'{"t_s":3,')
