"""Reading run logs: messages in order, metadata, recovery of a truncated file, tlog export."""

from __future__ import annotations

import contextlib
import json
import os
import struct
from collections.abc import Collection, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO

from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, get_chunk_data_stream
from mcap.writer import CompressionType, Writer
from zstandard import ZstdError

from companion.errors import ConfigError

# What a damaged chunk raises: mcap's own errors, struct's, zstd's and lz4's (RuntimeError),
# and a damaged length field, which has the reader allocate or read absurd sizes.
UNREADABLE = (
    McapError, struct.error, ValueError, EOFError, ZstdError, RuntimeError, OverflowError,
    MemoryError,
)  # fmt: skip

RAW_TOPICS = ("/mavlink/plant_to_companion", "/mavlink/companion_to_plant", "/mavlink/gcs")


@dataclass(frozen=True)
class LogMessage:
    topic: str
    direction: str
    log_ns: int
    publish_ns: int
    data: bytes

    def json(self) -> Any:
        return json.loads(self.data)

    @classmethod
    def of(cls, channel: Channel, msg: Message) -> LogMessage:
        return cls(
            channel.topic,
            channel.metadata.get("direction", ""),
            msg.log_time,
            msg.publish_time,
            msg.data,
        )


MCAP_MAGIC = b"\x89MCAP0\r\n"  # at both ends of a complete MCAP file


def _open(path: str | Path) -> Any:
    try:
        return open(path, "rb")
    except OSError as exc:
        raise ConfigError(f"{path}: cannot open ({exc.strerror})") from None


def _open_log(path: str | Path) -> Any:
    """Open an MCAP log for reading, refusing in one line what cannot be read as one: not
    MCAP at all, or MCAP without its end (the writer was killed: ``recover`` helps)."""
    f = _open(path)
    head = f.read(len(MCAP_MAGIC))
    size = f.seek(0, 2)
    tail = b""
    if size >= 2 * len(MCAP_MAGIC):
        f.seek(-len(MCAP_MAGIC), 2)
        tail = f.read()
    f.seek(0)
    if head != MCAP_MAGIC:
        f.close()
        raise ConfigError(f"{path}: not an MCAP log (no MCAP magic at its start)")
    if tail != MCAP_MAGIC:
        f.close()
        raise ConfigError(
            f"{path}: truncated MCAP log (no end: was its writer killed?); "
            f"qball-ftc recover {path} FIXED.mcap rewrites its readable part"
        )
    return f


def messages(path: str | Path, topics: tuple[str, ...] | None = None) -> Iterator[LogMessage]:
    """Messages of an indexed log in log-time order (``recover`` a truncated one first).

    Chunk by chunk: mcap 1.6's file-order reading (``log_time_order=False``) reads every
    chunk before it yields a message, 160 MB for a 200 s flight against 35 MB."""
    with _open_log(path) as f:
        try:
            reader = make_reader(f)
            for _, channel, msg in reader.iter_messages(
                topics=list(topics) if topics else None, log_time_order=True
            ):
                yield LogMessage.of(channel, msg)
        except UNREADABLE as exc:
            raise _unreadable(path, exc) from None


def messages_as_written(path: str | Path, topics: tuple[str, ...]) -> Iterator[LogMessage]:
    """Messages of ``topics`` in the order written (each topic's own order), chunk by
    chunk: no merge by log time (the report's series need none), and memory bounded where
    mcap 1.6's own file-order reading reads every chunk before it yields a message (160 MB
    for a 200 s flight against 35 MB). Each chunk's records are scanned in place
    (:func:`_chunk_messages`): a third of the report's reading was mcap building a record
    object for every raw frame it then skipped."""
    with _open_log(path) as f:
        try:
            summary = make_reader(f).get_summary()
            if summary is None or not summary.chunk_indexes:
                yield from messages(path, topics)
                return
            wanted = {i: c for i, c in summary.channels.items() if c.topic in topics}
            for index in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
                f.seek(index.chunk_start_offset + 1 + 8)  # past the opcode and the length
                stream, size = get_chunk_data_stream(Chunk.read(ReadDataStream(f)))
                for channel_id, log_ns, publish_ns, data in _chunk_messages(
                    stream.read(size), wanted.keys()
                ):
                    channel = wanted[channel_id]
                    yield LogMessage(
                        channel.topic,
                        channel.metadata.get("direction", ""),
                        log_ns,
                        publish_ns,
                        data,
                    )
        except UNREADABLE as exc:
            raise _unreadable(path, exc) from None


_MESSAGE = int(Opcode.MESSAGE)
_RECORD_HEAD = struct.Struct("<BQ")  # opcode, length of what follows
_MESSAGE_HEAD = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time


def _chunk_messages(
    records: bytes, channels: Collection[int]
) -> Iterator[tuple[int, int, int, bytes]]:
    """``(channel id, log ns, publish ns, data)`` of the Message records (opcode 0x05) of
    ``channels`` in a chunk's uncompressed records, in order (the MCAP spec's layout: a
    record is opcode u8, length u64, then its fields; a message's are channel id u16,
    sequence u32, log time u64, publish time u64, then the data)."""
    offset, end = 0, len(records)
    while offset < end:
        opcode, length = _RECORD_HEAD.unpack_from(records, offset)
        body = offset + _RECORD_HEAD.size
        offset = body + length
        if offset > end:
            raise ValueError(f"a record of {length} bytes runs past the end of its chunk")
        if opcode == _MESSAGE:
            if length < _MESSAGE_HEAD.size:
                raise ValueError(f"a message record of {length} bytes is shorter than its fields")
            channel_id, _, log_ns, publish_ns = _MESSAGE_HEAD.unpack_from(records, body)
            if channel_id in channels:
                yield channel_id, log_ns, publish_ns, records[body + _MESSAGE_HEAD.size : offset]


def _unreadable(path: str | Path, exc: Exception) -> ConfigError:
    return ConfigError(f"{path}: not a readable MCAP log ({exc}); try qball-ftc recover")


def message_counts(path: str | Path) -> dict[str, int]:
    """Messages per topic, from the log's summary (nothing read but the index)."""
    with _open_log(path) as f:
        try:
            summary = make_reader(f).get_summary()
        except (McapError, struct.error, ValueError, EOFError) as exc:
            raise ConfigError(f"{path}: not a readable MCAP log ({exc})") from None
    if summary is None or summary.statistics is None:
        return {}
    counts = summary.statistics.channel_message_counts
    out: dict[str, int] = {}
    for channel_id, channel in summary.channels.items():
        out[channel.topic] = out.get(channel.topic, 0) + counts.get(channel_id, 0)
    return out


def metadata(path: str | Path) -> dict[str, dict[str, str]]:
    with _open_log(path) as f:
        try:
            return {m.name: dict(m.metadata) for m in make_reader(f).iter_metadata()}
        except (McapError, struct.error, ValueError, EOFError) as exc:
            raise ConfigError(f"{path}: not a readable MCAP log ({exc})") from None


@dataclass(frozen=True)
class Recovery:
    messages: int
    last_log_ns: int
    complete: bool  # the input had its footer: nothing was lost


def recover(broken: str | Path, fixed: str | Path) -> Recovery:
    """Rewrite the readable part of a (truncated) log into a valid, indexed MCAP file."""
    with _open(broken) as src:
        if src.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
            raise ConfigError(f"{broken}: not an MCAP log (no MCAP magic at its start)")
        src.seek(0)
        return _rewrite(src, fixed)


def _rewrite(src: BinaryIO, fixed: str | Path) -> Recovery:
    count, last, complete = 0, 0, False
    schemas: dict[int, int] = {}
    channels: dict[int, int] = {}
    with atomic_output(fixed) as dst:
        w = Writer(dst, compression=CompressionType.ZSTD)
        w.start(profile="", library="qball-ftc recover")
        try:
            for rec in StreamReader(src, skip_magic=False).records:
                if isinstance(rec, Schema):
                    schemas[rec.id] = w.register_schema(rec.name, rec.encoding, rec.data)
                elif isinstance(rec, Channel):
                    channels[rec.id] = w.register_channel(
                        rec.topic,
                        rec.message_encoding,
                        schemas.get(rec.schema_id, 0),
                        dict(rec.metadata),
                    )
                elif isinstance(rec, Message) and rec.channel_id in channels:
                    w.add_message(
                        channels[rec.channel_id],
                        rec.log_time,
                        rec.data,
                        rec.publish_time,
                        rec.sequence,
                    )
                    count += 1
                    last = max(last, rec.log_time)
                elif isinstance(rec, Metadata):
                    w.add_metadata(rec.name, dict(rec.metadata))
            complete = True
        except (McapError, struct.error, ValueError, EOFError, KeyError):
            pass  # the truncated tail: everything before it is kept
        w.finish()
    return Recovery(count, last, complete)


def export_tlog(log: str | Path, out: str | Path) -> int:
    """MAVLink telemetry log: each frame as an 8-byte big-endian time (us) and its bytes.
    Written beside ``out`` and renamed at the end: a failure leaves no half file."""
    n = 0
    with atomic_output(out) as f:
        for m in messages(log, RAW_TOPICS):
            f.write(struct.pack(">Q", m.log_ns // 1000) + m.data)
            n += 1
    return n


@contextlib.contextmanager
def atomic_output(path: str | Path) -> Iterator[BinaryIO]:
    """A file that appears at ``path`` whole, or not at all."""
    path = Path(path)
    partial = path.with_name(f".{path.name}.partial")
    try:
        with open(partial, "wb") as f:
            yield f
        os.replace(partial, path)
    except OSError as exc:
        raise ConfigError(f"{path}: cannot write ({exc.strerror})") from None
    finally:
        partial.unlink(missing_ok=True)
