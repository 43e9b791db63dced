"""The recorder keeps a period's records in the order they were decided, also when the
period's numbers are recorded after its command was sent (session.py)."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from companion.log import channels, writer
from companion.log.reader import messages_as_written
from companion.log.writer import Recorder

TOPICS = ("/mavlink/plant_to_companion", "/mavlink/companion_to_plant", "/companion/decision")


def test_records_made_after_the_command_go_before_it(tmp_path: Path) -> None:
    rec = Recorder(tmp_path / "run.mcap", "", {})
    for period in range(3):
        t_ns = period * 5_000_000
        rec.raw("plant_rx", b"state %d" % period, t_ns, t_ns)
        mark = rec.mark()
        rec.raw("plant_tx", b"command %d" % period, t_ns, t_ns)
        with rec.insert_at(mark):
            rec.json("decision", {"t_s": period, "text": f"decided {period}"}, t_ns, t_ns)
        rec.end_step()
    rec.close()
    order = [(m.topic, m.data) for m in messages_as_written(tmp_path / "run.mcap", TOPICS)]
    texts = [d if t.startswith("/mavlink") else json.loads(d)["text"].encode() for t, d in order]
    assert texts == [
        item
        for period in range(3)
        for item in (b"state %d" % period, b"decided %d" % period, b"command %d" % period)
    ]


def test_the_writer_sees_what_waits_in_the_pipe() -> None:
    read_fd, write_fd = os.pipe()
    try:
        assert writer._waiting_bytes(read_fd) == 0
        os.write(write_fd, b"x" * 1000)
        assert writer._waiting_bytes(read_fd) == 1000
        os.read(read_fd, 400)
        assert writer._waiting_bytes(read_fd) == 600
    finally:
        os.close(read_fd)
        os.close(write_fd)


def test_a_writer_far_behind_the_loop_loses_nothing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Periods sent faster than the writer stores them: it stops yielding its CPU after
    every record (more than YIELD_BACKLOG_BYTES wait) and catches up, and yields again once
    it has; every record is in the log, in order."""
    yields = tmp_path / "yields"
    fd = os.open(yields, os.O_WRONLY | os.O_CREAT | os.O_APPEND)
    monkeypatch.setattr(writer.os, "sched_yield", lambda: os.write(fd, b"y"))  # forked along
    rec = Recorder(tmp_path / "run.mcap", "", {})
    periods = 3000
    for period in range(periods):
        t_ns = period * 5_000_000
        rec.raw("plant_rx", b"state %d " % period + bytes(200), t_ns, t_ns)
        rec.end_step()
    rec.close()
    assert rec.dropped == 0
    got = [m.data for m in messages_as_written(tmp_path / "run.mcap", TOPICS)]
    assert got == [b"state %d " % period + bytes(200) for period in range(periods)]
    os.close(fd)
    assert 0 < len(yields.read_bytes()) < periods


def test_a_writer_keeping_up_yields_after_every_message_of_a_period(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A period's numbers are six views: the CPU is offered between them (a plant woken
    meanwhile waits for one view, not six), and not at all by a writer catching up."""
    events: list[str] = []

    class FakeWriter:
        def add_message(
            self, channel: int, log_ns: int, data: bytes, pub_ns: int, seq: int
        ) -> None:
            events.append(f"message {channel}")

    monkeypatch.setattr(writer.os, "sched_yield", lambda: events.append("yield"))
    ids = {key: n for n, key in enumerate(channels.CHANNELS)}
    values = [0.5] * channels.SIZE
    for yield_cpu in (True, False):
        events.clear()
        writer._Log(FakeWriter(), ids, None).add("step", 0, 0, values, yield_cpu)
        views = [f"message {ids[k]}" for k, _ in channels.build_views(0, 0, values)]
        assert len(views) == 6
        expected = [e for v in views for e in (v, "yield")] if yield_cpu else views
        assert events == expected
