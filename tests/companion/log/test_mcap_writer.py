"""The log's MCAP writer makes mcap's ``Writer``'s file, byte for byte: the same calls in
random orders and sizes (schemas and channels before and among the messages, metadata,
flushes, chunks closing on size, time going back, a log with no message at all)."""

from __future__ import annotations

import io

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from companion.log.mcap_writer import LogWriter

CHUNK = 4096  # small, so that chunks close often on size


def _calls(rng: np.random.Generator) -> list[tuple[str, tuple[object, ...]]]:
    """A random recording: what the recorder asks of a writer, in a random order."""
    calls: list[tuple[str, tuple[object, ...]]] = [("start", ("", "qball-ftc test"))]
    schemas = channels = 0
    t_ns = int(rng.integers(0, 10**12))
    for _ in range(int(rng.integers(0, 600))):
        kind = rng.random()
        if kind < 0.03 or channels == 0:
            if rng.random() < 0.5:
                data = bytes(rng.integers(0, 256, int(rng.integers(0, 300))).tolist())
                calls.append(("register_schema", (f"s{schemas}", "jsonschema", data)))
                schemas += 1
            meta = {f"k{i}": f"v{int(rng.integers(0, 99))}" for i in range(int(rng.integers(0, 3)))}
            schema_id = int(rng.integers(0, schemas + 1))
            calls.append(("register_channel", (f"/t{channels}", "json", schema_id, meta)))
            channels += 1
        elif kind < 0.05:
            meta = {"json": "x" * int(rng.integers(0, 500))}
            calls.append(("add_metadata", (f"m{int(rng.integers(0, 9))}", meta)))
        elif kind < 0.08:
            calls.append(("flush", ()))
        else:
            t_ns += int(rng.integers(-2_000_000, 10_000_000))  # now and then back in time
            t_ns = max(t_ns, 0)
            data = bytes(rng.integers(0, 256, int(rng.integers(0, 700))).tolist())
            channel = int(rng.integers(1, channels + 1))
            publish = int(rng.integers(0, 1 << 63))
            sequence = int(rng.integers(0, 1 << 32))
            calls.append(("add_message", (channel, t_ns, data, publish, sequence)))
    calls.append(("finish", ()))
    return calls


def _write(writer: object, calls: list[tuple[str, tuple[object, ...]]]) -> None:
    for name, args in calls:
        getattr(writer, name)(*args)


@pytest.mark.parametrize("seed", range(40))
def test_the_file_is_mcaps_byte_for_byte(seed: int) -> None:
    calls = _calls(np.random.default_rng(seed))
    theirs, mine = io.BytesIO(), io.BytesIO()
    _write(Writer(theirs, chunk_size=CHUNK, compression=CompressionType.ZSTD), calls)
    _write(LogWriter(mine, CHUNK), calls)
    assert mine.getvalue() == theirs.getvalue()
    sent = [args[2] for name, args in calls if name == "add_message"]
    got = [m.data for _, _, m in make_reader(io.BytesIO(mine.getvalue())).iter_messages()]
    assert sorted(got) == sorted(sent)


def test_a_log_of_the_recorders_size_is_mcaps_byte_for_byte() -> None:
    """64 KiB chunks, as the recorder writes them, over a few hundred periods' messages."""
    rng = np.random.default_rng(99)
    calls: list[tuple[str, tuple[object, ...]]] = [("start", ("", "qball-ftc"))]
    calls += [("register_channel", (f"/t{i}", "json", 0, {})) for i in range(9)]
    for period in range(800):
        t_ns = period * 5_000_000
        for channel in range(1, 10):
            data = bytes(rng.integers(32, 127, int(rng.integers(20, 700))).tolist())
            calls.append(("add_message", (channel, t_ns, data, t_ns, period)))
        if period % 50 == 49:
            calls.append(("flush", ()))
    calls += [("add_metadata", ("summary", {"json": "{}"})), ("finish", ())]
    theirs, mine = io.BytesIO(), io.BytesIO()
    _write(Writer(theirs, chunk_size=64 * 1024, compression=CompressionType.ZSTD), calls)
    _write(LogWriter(mine, 64 * 1024), calls)
    assert mine.getvalue() == theirs.getvalue()


def test_a_log_without_messages_is_mcaps_byte_for_byte() -> None:
    calls: list[tuple[str, tuple[object, ...]]] = [
        ("start", ("", "qball-ftc")),
        ("register_schema", ("s", "jsonschema", b"{}")),
        ("register_channel", ("/t", "json", 1, {"a": "b"})),
        ("flush", ()),
        ("add_metadata", ("scenario", {"toml": ""})),
        ("finish", ()),
    ]
    theirs, mine = io.BytesIO(), io.BytesIO()
    _write(Writer(theirs, chunk_size=CHUNK, compression=CompressionType.ZSTD), calls)
    _write(LogWriter(mine, CHUNK), calls)
    assert mine.getvalue() == theirs.getvalue()
