"""Every frame and every decision to one MCAP file per run (SPEC 5, 7.4), off the control loop.

The control loop only appends compact records to a batch and, every few periods, writes
the pickled batch to a non-blocking pipe; a *separate process* (no GIL shared with the
loop; it yields its CPU after every message while it keeps up) turns the records into
JSON views, adds them to the MCAP file (mcap's ``Writer``'s bytes, from
:mod:`companion.log.mcap_writer`; 64 KiB zstd chunks) and flushes a chunk at least every
quarter second, so a ``kill -9`` of both loses at most that. A batch the pipe cannot take
is dropped and counted, never waited for.
Raw MAVLink frames are stored byte for byte from ``get_msgbuf()``; the decoded views
carry JSON schemas, the vehicle and the reference also as ``foxglove.PoseInFrame``.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import multiprocessing
import os
import pickle
import signal
import struct
import termios
from collections.abc import Iterator
from importlib import metadata as importlib_metadata
from pathlib import Path
from typing import Any

from companion.cpus import leave_the_loops_cpu
from companion.errors import ConfigError
from companion.log.channels import CHANNELS
from companion.log.mcap_writer import LogWriter
from companion.log.series import PERIOD_TOPICS, SERIES_TOPICS, FigureTap
from companion.log.view_text import PeriodText, compact_json

CHUNK_BYTES = 64 * 1024  # zstd chunks: a third smaller than LZ4 at the same speed
FLUSH_PERIOD_NS = 250_000_000  # of log time: a kill -9 loses at most this and what is in flight
PIPE_BYTES = 1 << 20  # Linux lets an unprivileged process ask for up to 1 MiB
BACKLOG_LIMIT = 4 << 20  # unsent bytes kept before new batches are dropped
BATCH_PERIODS = 10  # 50 ms of control periods per write
# While no more than this waits in the pipe, the writer yields the CPU after every message
# it adds: a lone flight's plant, polling on the writer's CPU, takes a command that came
# after the message in hand (~15 us) instead of after the writer's batch, or a period's six
# views (docs/BENCHMARKS.md, issue 13's thirteenth and fifteenth sessions). Further behind
# (on a CPU a flight beside it keeps busy), it takes its fair share and catches up.
YIELD_BACKLOG_BYTES = 64 << 10
_LEN = struct.Struct("<I")


class Recorder:
    """The loop's side: :meth:`raw`, :meth:`json`, :meth:`step` queue; :meth:`end_step` sends."""

    def __init__(
        self,
        path: str | Path,
        scenario_text: str,
        info: dict[str, str],
        figure_series: str | Path | None = None,
    ) -> None:
        """Record to ``path``; with ``figure_series``, the writer also saves the report's
        series there once the log is complete (:class:`FigureTap`)."""
        self.path = Path(path)
        if figure_series is not None:
            _check_series_path(Path(figure_series), self.path)
        try:
            self.path.open("wb").close()
        except OSError as exc:
            raise ConfigError(f"--record {path}: cannot open ({exc.strerror})") from None
        read_fd, self._fd = os.pipe()
        with contextlib.suppress(OSError, AttributeError):
            fcntl.fcntl(self._fd, fcntl.F_SETPIPE_SZ, PIPE_BYTES)
        os.set_blocking(self._fd, False)
        # fork: the child inherits the pipe and needs nothing but json and mcap.
        ctx = multiprocessing.get_context("fork")
        self._proc = ctx.Process(
            target=_writer_main,
            name="mcap-writer",
            daemon=False,
            args=(
                str(self.path),
                read_fd,
                self._fd,
                scenario_text,
                {**info, **versions()},
                None if figure_series is None else str(figure_series),
            ),
        )
        self._proc.start()
        os.close(read_fd)
        self._batch: list[tuple[Any, ...]] = []
        self._periods = 0
        self._backlog = bytearray()
        self.counts: dict[str, int] = {}
        self.dropped = 0

    def raw(self, key: str, frame: bytes, log_ns: int, publish_ns: int) -> None:
        self._batch.append((key, log_ns, publish_ns, bytes(frame)))

    def json(self, key: str, obj: dict[str, Any], log_ns: int, publish_ns: int) -> None:
        self._batch.append((key, log_ns, publish_ns, obj))

    def step(self, log_ns: int, publish_ns: int, values: list[float]) -> None:
        """One period's numbers; the writer process builds the decoded views from them."""
        self._batch.append(("step", log_ns, publish_ns, values))

    def mark(self) -> int:
        """Where the next record would go in this period's batch."""
        return len(self._batch)

    def insert_at(self, mark: int) -> _InsertAt:
        """Records made inside go in the batch at ``mark``, ahead of later ones (a period's
        numbers, recorded after its command was sent, go before the command in the log)."""
        return _InsertAt(self, mark)

    def end_step(self, force: bool = False) -> None:
        """End a period; every :data:`BATCH_PERIODS` periods send the batch, never blocking
        (a full pipe drops it). Fewer, larger writes wake the writer process less often."""
        self._periods += 1
        if not self._batch or (self._periods < BATCH_PERIODS and not force):
            return
        self._periods = 0
        batch, self._batch = self._batch, []
        if len(self._backlog) > BACKLOG_LIMIT:
            self.dropped += len(batch)
            return
        for rec in batch:
            self.counts[rec[0]] = self.counts.get(rec[0], 0) + 1
        data = pickle.dumps(batch, protocol=pickle.HIGHEST_PROTOCOL)
        self._backlog += _LEN.pack(len(data)) + data
        self._drain()

    def _drain(self) -> None:
        try:
            n = os.write(self._fd, self._backlog)
        except BlockingIOError:
            return
        del self._backlog[:n]

    def close(self, summary: dict[str, Any] | None = None) -> None:
        """Send what is left, then the summary; the writer finishes the index and exits."""
        self.end_step(force=True)
        os.set_blocking(self._fd, True)
        tail = {"summary": summary, "dropped_records": self.dropped, "counts": self.counts}
        data = pickle.dumps([("close", 0, 0, tail)])
        os.write(self._fd, bytes(self._backlog) + _LEN.pack(len(data)) + data)
        os.close(self._fd)
        # No timeout: the command leaves without the interpreter's teardown (which would
        # have joined the writer), and a log is only complete once the writer is done.
        self._proc.join()


class _InsertAt:
    """:meth:`Recorder.insert_at`'s context (a class: 0.55 us a period, where a generator's
    context manager took 1.1)."""

    __slots__ = ("mark", "rec", "start")

    def __init__(self, rec: Recorder, mark: int) -> None:
        self.rec, self.mark, self.start = rec, mark, 0

    def __enter__(self) -> None:
        self.start = len(self.rec._batch)

    def __exit__(self, exc_type: object, *exc: object) -> None:
        if exc_type is not None:  # as the generator it replaced: nothing moves on an error
            return
        batch = self.rec._batch
        made = batch[self.start :]
        del batch[self.start :]
        batch[self.mark : self.mark] = made


def _check_series_path(series: Path, log: Path) -> None:
    """``--figure-series`` must be a file of its own that can be written (one line if not;
    an older one there is removed now, so it cannot be taken for this flight's)."""
    if series.resolve() == log.resolve():
        raise ConfigError(f"--figure-series {series}: the log itself (--record)")
    try:
        series.open("wb").close()
        series.unlink()
    except OSError as exc:
        raise ConfigError(f"--figure-series {series}: cannot write ({exc.strerror})") from None


def versions() -> dict[str, str]:
    out = {}
    for name in ("qball-ftc", "pymavlink", "numpy", "scipy", "filterpy", "control", "mcap"):
        try:
            out[name] = importlib_metadata.version(name)
        except importlib_metadata.PackageNotFoundError:
            out[name] = "unknown"
    return out


def _writer_main(
    path: str,
    fd: int,
    write_fd: int,
    scenario_text: str,
    info: dict[str, str],
    figure_series: str | None = None,
) -> None:
    """The writer process: pipe in, MCAP out (and the report's series, if asked)."""
    os.close(write_fd)  # else the pipe never reports the loop's end
    leave_the_loops_cpu()
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C stops the loop; this drains, ends
    signal.signal(signal.SIGTERM, signal.SIG_IGN)

    with open(path, "wb") as f, os.fdopen(fd, "rb", buffering=0) as pipe:
        w, ids = _start(f, scenario_text, info)
        log = _Log(w, ids, None if figure_series is None else FigureTap())
        last_flush_ns: int | None = None
        tail: dict[str, Any] | None = None
        for batch in _batches(pipe):
            keeping_up = _waiting_bytes(fd) <= YIELD_BACKLOG_BYTES
            for key, log_ns, pub_ns, payload in batch:
                if key == "close":
                    tail = payload
                    continue
                log.add(key, log_ns, pub_ns, payload, keeping_up)
                # Flush on log time: the wall clock in real time, simulation time in
                # lockstep (faster than the wall, and the same chunks in every run). Log
                # time that goes back (a restarted plant in lockstep) starts the count again.
                if last_flush_ns is None or log_ns < last_flush_ns:
                    last_flush_ns = log_ns
                elif log_ns - last_flush_ns >= FLUSH_PERIOD_NS:
                    w.flush()
                    last_flush_ns = log_ns
        if tail is not None:
            _add_tail(w, tail)
        w.finish()
    if log.tap is not None and figure_series is not None:
        log.tap.save(figure_series)


def _start(f: Any, scenario_text: str, info: dict[str, str]) -> tuple[LogWriter, dict[str, int]]:
    """An MCAP writer (mcap's file, :mod:`companion.log.mcap_writer`) with every channel
    of SPEC 7.4 registered and the run's metadata."""
    w = LogWriter(f, CHUNK_BYTES)
    w.start(profile="", library=f"qball-ftc {info.get('qball-ftc', '')}")
    ids = {}
    for key, (topic, encoding, schema, meta) in CHANNELS.items():
        sid = (
            w.register_schema(schema["title"], "jsonschema", json.dumps(schema).encode())
            if (schema)
            else 0
        )
        ids[key] = w.register_channel(topic, encoding, sid, meta)
    w.add_metadata("scenario", {"toml": scenario_text})
    w.add_metadata("versions", info)
    return w, ids


# The records other than a period's views whose messages the report draws, and their
# topics (a period's views feed it through FigureTap.add_period).
_SERIES_TOPIC = {
    k: c[0] for k, c in CHANNELS.items() if c[0] in SERIES_TOPICS and c[0] not in PERIOD_TOPICS
}


class _Log:
    """The MCAP file being written: mcap's writer, the channels' ids, each channel's
    sequence number, and the figure's series (``tap``) if they are wanted."""

    def __init__(self, w: LogWriter, ids: dict[str, int], tap: FigureTap | None) -> None:
        self.w = w
        self.ids = ids
        self.seq: dict[str, int] = {}
        self.tap = tap
        self.text = PeriodText()

    def add(self, key: str, log_ns: int, pub_ns: int, payload: Any, yield_cpu: bool) -> None:
        """One record as its MCAP messages: a period's numbers as their decoded views, a
        frame byte for byte, anything else as JSON; with ``yield_cpu``, the CPU goes to
        whatever else is runnable after each message (a plant or companion woken
        meanwhile goes first)."""
        if key == "step":  # the views' text from templates (companion/log/view_text.py)
            period, texts = self.text.texts(pub_ns, payload)
            for k, data in texts:
                self._message(k, log_ns, data, pub_ns, yield_cpu)
            if self.tap is not None:
                self.tap.add_period(period)  # the views' numbers as they are
            return
        data = payload if isinstance(payload, bytes) else compact_json(payload).encode()
        self._message(key, log_ns, data, pub_ns, yield_cpu)
        if self.tap is not None and key in _SERIES_TOPIC:
            # As read back (a decision's tuples become lists).
            self.tap.add(_SERIES_TOPIC[key], json.loads(data))

    def _message(self, key: str, log_ns: int, data: bytes, pub_ns: int, yield_cpu: bool) -> None:
        self.seq[key] = self.seq.get(key, 0) + 1
        self.w.add_message(self.ids[key], log_ns, data, pub_ns, self.seq[key])
        if yield_cpu:
            os.sched_yield()


def _batches(pipe: Any) -> Iterator[list[tuple[str, int, int, Any]]]:
    """Every batch the loop sent, up to the one that closes the log; if the loop's process
    is gone first, what arrived (the log is indexed all the same)."""
    while True:
        head = _read_exact(pipe, _LEN.size)
        if head is None:
            return
        body = _read_exact(pipe, _LEN.unpack(head)[0])
        if body is None:
            return
        batch = pickle.loads(body)
        yield batch
        if any(record[0] == "close" for record in batch):
            return


def _waiting_bytes(fd: int) -> int:
    """Bytes the loop has written to the pipe that the writer has not read yet (unknown:
    more than :data:`YIELD_BACKLOG_BYTES`, so a writer that cannot tell never yields)."""
    try:
        return int(struct.unpack("i", fcntl.ioctl(fd, termios.FIONREAD, b"\0\0\0\0"))[0])
    except OSError:
        return YIELD_BACKLOG_BYTES + 1


def _add_tail(w: Any, tail: dict[str, Any]) -> None:
    """The flight's summary and the recorder's own counts, as metadata at the end."""
    if tail["summary"] is not None:
        w.add_metadata("summary", {"json": json.dumps(tail["summary"])})
    w.add_metadata(
        "recorder",
        {
            "dropped_records": str(tail["dropped_records"]),
            **{f"count.{k}": str(v) for k, v in tail["counts"].items()},
        },
    )


def _read_exact(pipe: Any, n: int) -> bytes | None:
    buf = bytearray()
    while len(buf) < n:
        chunk = pipe.read(n - len(buf))
        if not chunk:
            return None
        buf += chunk
    return bytes(buf)
