"""The fast path of ``parse_datagram`` is pymavlink's: over the fuzzer's datagrams (random,
mutated, hostile) it gives exactly what pymavlink's byte-by-byte parser gives."""

from __future__ import annotations

import random
from typing import Any

import pytest

from companion.link.codec import new_codec, parse_datagram, parse_datagram_bytewise
from tests.test_fuzz_frames import make_case


def seen(messages: list[Any]) -> list[tuple[Any, ...]]:
    out = []
    for m in messages:
        fields = tuple((k, getattr(m, k)) for k in getattr(m, "fieldnames", ()) if hasattr(m, k))
        out.append(
            (m.get_type(), bytes(m.get_msgbuf()), m.get_srcSystem(), m.get_srcComponent(),
             m.get_seq(), bool(getattr(m, "_signed", False)), repr(fields),
             getattr(m, "reason", None))
        )  # fmt: skip
    return out


@pytest.mark.parametrize("kind", ["random", "mutated", "hostile"])
def test_the_fast_path_decodes_as_pymavlink_does(kind: str) -> None:
    rng = random.Random(12)
    fast_codec, slow_codec = new_codec(), new_codec()
    fast_taken = 0
    for _ in range(3000):
        for data in make_case(rng, kind):
            fast, fast_tail = parse_datagram(fast_codec, data)
            slow, slow_tail = parse_datagram_bytewise(slow_codec, data)
            assert (seen(fast), fast_tail) == (seen(slow), slow_tail), data.hex()
            fast_taken += bool(fast) and all(m.get_type() != "BAD_DATA" for m in fast)
    if kind != "random":  # random bytes are never a whole frame
        assert fast_taken > 100, fast_taken  # the comparison saw real frames, not only junk


def test_a_lockstep_answer_takes_the_fast_path() -> None:
    c = new_codec(1, 1)
    frames = c.attitude_encode(5, 0.1, -0.2, 0.3, 0.0, 0.0, 0.0).pack(
        c
    ) + c.local_position_ned_encode(5, 1.0, 2.0, -0.5, 0.0, 0.0, 0.0).pack(c)
    reader = new_codec()
    reader.parse_buffer = None  # type: ignore[assignment]  # the byte-by-byte parser is not used
    messages, tail = parse_datagram(reader, frames)
    assert [m.get_type() for m in messages] == ["ATTITUDE", "LOCAL_POSITION_NED"] and tail == 0
    assert messages[1].z == -0.5 and messages[0].get_srcSystem() == 1
