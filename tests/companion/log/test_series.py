"""The report's series: every row up to MAX_ROWS, bounded memory beyond with the peaks
kept; the log read in the order written gives each topic's messages in their order."""

from __future__ import annotations

import math
import struct
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from companion.errors import ConfigError
from companion.log import series
from companion.log.reader import _chunk_messages, message_counts, messages, messages_as_written
from companion.log.report import report
from companion.log.series import MAX_ROWS, FigureTap, Series, load_figure_series
from companion.log.writer import Recorder


def _rows(n: int, rng: np.random.Generator) -> list[list[float]]:
    return [[0.005 * k, *rng.standard_normal(3).tolist()] for k in range(n)]


def test_a_short_series_keeps_every_row() -> None:
    rows = _rows(MAX_ROWS, np.random.default_rng(1))
    s = Series(4, len(rows))
    for r in rows:
        s.add(r)
    assert np.array_equal(s.array(), np.array(rows)) and s.rows == MAX_ROWS and s.finite


def test_a_long_series_is_bounded_and_keeps_its_peaks() -> None:
    rows = _rows(10 * MAX_ROWS + 7, np.random.default_rng(2))
    rows[123_456][2] = 40.0  # a spike the figure must show
    s = Series(4, len(rows))
    for r in rows:
        s.add(r)
    kept = s.array()
    assert len(kept) <= MAX_ROWS + 2 and s.rows == len(rows)
    full = np.array(rows)
    assert np.array_equal(kept[:, 1:].max(axis=0), full[:, 1:].max(axis=0))
    assert np.array_equal(kept[:, 1:].min(axis=0), full[:, 1:].min(axis=0))
    assert kept[0, 0] == 0.0 and kept[-1, 0] == full[-1, 0]
    assert np.all(np.diff(kept[:, 0]) >= 0.0)  # still in time order


def test_a_non_finite_row_is_reported_even_when_dropped() -> None:
    s = Series(2, 3 * MAX_ROWS)
    for k in range(3 * MAX_ROWS):
        s.add((k * 0.005, math.nan if k == 5 else 0.0))
    assert not s.finite


def test_the_log_read_as_written_keeps_each_topics_order(tmp_path: Path) -> None:
    rec = Recorder(tmp_path / "run.mcap", "", {})
    for period in range(3000):  # several chunks
        t_ns = period * 5_000_000
        rec.raw("plant_rx", b"state %d" % period, t_ns, t_ns)
        rec.json("decision", {"t_s": period * 0.005, "text": "x" * 40}, t_ns, t_ns)
        rec.end_step()
    rec.close()
    topics = ("/mavlink/plant_to_companion", "/companion/decision")
    ordered = list(messages(tmp_path / "run.mcap", topics))
    written = list(messages_as_written(tmp_path / "run.mcap", topics))
    for topic in topics:
        assert [m for m in written if m.topic == topic] == [m for m in ordered if m.topic == topic]
    assert message_counts(tmp_path / "run.mcap")["/companion/decision"] == 3000


def test_a_step_in_a_long_series_stays_a_step() -> None:
    s = Series(2, 30_000)
    for k in range(30_000):
        s.add((k * 0.005, 0.3 if k <= 1500 else 0.0))  # a loss that goes away
    values = s.array()[:, 1]
    assert np.all(np.diff(values) <= 0.0)  # falls once, never comes back up


def test_a_damaged_chunk_is_one_line_not_a_traceback(tmp_path: Path) -> None:
    rec = Recorder(tmp_path / "run.mcap", "", {})
    for period in range(3000):
        t_ns = period * 5_000_000
        rec.json("decision", {"t_s": period * 0.005, "kind": "x", "text": "y" * 40}, t_ns, t_ns)
        rec.end_step()
    rec.close()
    data = bytearray((tmp_path / "run.mcap").read_bytes())
    with open(tmp_path / "run.mcap", "rb") as f:
        chunk = make_reader(f).get_summary().chunk_indexes[1]  # type: ignore[union-attr]
    start = chunk.chunk_start_offset + chunk.chunk_length // 3
    for k in range(start, start + chunk.chunk_length // 3):
        data[k] ^= 0xA5
    (tmp_path / "run.mcap").write_bytes(bytes(data))
    with pytest.raises(ConfigError, match=r"run\.mcap"):
        report(tmp_path / "run.mcap", tmp_path / "out")
    assert not (tmp_path / "out").exists()  # nothing written


@pytest.mark.parametrize("compression", [CompressionType.LZ4, CompressionType.ZSTD])
def test_the_scan_reads_what_mcaps_own_reader_reads(tmp_path: Path, compression: Any) -> None:
    """An MCAP file from mcap's own writer (LZ4, as logs before zstd were, or zstd), with
    schemas, several channels and empty messages, read chunk by chunk in place."""
    rng = np.random.default_rng(3)
    with open(tmp_path / "any.mcap", "wb") as f:
        w = Writer(f, compression=compression, chunk_size=4096)
        w.start()
        schema = w.register_schema("s", "jsonschema", b"{}")
        ids = [
            w.register_channel(f"/t{k}", "json", schema, {"direction": f"d{k}"}) for k in range(3)
        ]
        for n in range(2000):
            channel = ids[int(rng.integers(3))]
            data = rng.bytes(int(rng.integers(0, 300)))
            w.add_message(channel, n * 1000, data, n * 1000 + 7, sequence=n)
        w.finish()
    topics = ("/t0", "/t2")
    with open(tmp_path / "any.mcap", "rb") as f:
        own = [
            (c.topic, c.metadata["direction"], m.log_time, m.publish_time, m.data)
            for _, c, m in make_reader(f).iter_messages(topics=list(topics), log_time_order=False)
        ]
    scanned = [
        (m.topic, m.direction, m.log_ns, m.publish_ns, m.data)
        for m in messages_as_written(tmp_path / "any.mcap", topics)
    ]
    assert scanned == own and len(own) > 1000


def test_a_record_running_past_its_chunk_is_refused() -> None:
    records = struct.pack("<BQ", 5, 1000) + b"\0" * 40  # a message claiming 1000 bytes
    with pytest.raises(ValueError, match="runs past the end of its chunk"):
        list(_chunk_messages(records, {0}))


def test_a_message_record_shorter_than_its_fields_is_refused() -> None:
    records = struct.pack("<BQ", 5, 10) + b"\0" * 10 + struct.pack("<BQ", 5, 22) + b"\0" * 22
    with pytest.raises(ValueError, match="shorter than its fields"):
        list(_chunk_messages(records, {0}))


def test_the_writers_tap_gives_up_where_reading_back_would_thin(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Up to MAX_ROWS messages a topic, the tap keeps every row, as reading the log back
    does; one more and it saves nothing (read back, the series would be thinned by counts
    the writer cannot know ahead), and the figure reads the log."""
    monkeypatch.setattr(series, "MAX_ROWS", 5)
    for rows, saved in ((5, True), (6, False)):
        tap = FigureTap()
        for k in range(rows):
            tap.add(
                "/vehicle/state",
                {"t_s": 0.005 * k, "pos_ned_m": [k, 0, -1], "rpy_rad": [0, 0.1, 0]},
            )
            tap.add("/companion/decision", {"t_s": 0.005 * k, "kind": "plan"})
        path = tmp_path / f"{rows}.series"
        assert tap.save(path) is saved and path.exists() is saved
        got = load_figure_series(path)
        if saved:
            assert got is not None and got["state"].shape == (5, 6) and got["steps"] == 5
            assert got["state"][:, 1].tolist() == [0.0, 1.0, 2.0, 3.0, 4.0]
            assert len(got["decisions"]) == 5
        else:
            assert got is None


def test_a_tap_that_saves_nothing_leaves_no_older_file(tmp_path: Path) -> None:
    """Given up, or unable to write: no file (an older one is gone), no part file, no
    traceback; and what is not a saved series loads as none."""
    older = tmp_path / "run.series"
    older.write_bytes(b"an older flight's")
    tap = FigureTap()
    tap.series = None  # gave up
    assert tap.save(older) is False and not older.exists()
    assert FigureTap().save(tmp_path / "no" / "such.series") is False
    assert not list(tmp_path.glob("**/*.part"))
    for junk in (b"", b"\x80\x05K\x01.", b"not a pickle"):  # empty, an int, garbage
        older.write_bytes(junk)
        assert load_figure_series(older) is None
