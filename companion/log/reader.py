"""Reading run logs: messages in order, metadata, recovery of a truncated file, tlog export."""

from __future__ import annotations

import json
import struct
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from companion.errors import ConfigError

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


def _open(path: str | Path) -> Any:
    try:
        return open(path, "rb")
    except OSError as exc:
        raise ConfigError(f"{path}: cannot open ({exc.strerror})") from None


def messages(path: str | Path, topics: tuple[str, ...] | None = None) -> Iterator[LogMessage]:
    """Messages of an indexed log in log-time order (``recover`` a truncated one first)."""
    with _open(path) as f:
        try:
            reader = make_reader(f)
            for _, channel, msg in reader.iter_messages(
                topics=list(topics) if topics else None, log_time_order=True
            ):
                yield LogMessage(
                    channel.topic,
                    channel.metadata.get("direction", ""),
                    msg.log_time,
                    msg.publish_time,
                    msg.data,
                )
        except (McapError, struct.error, ValueError, EOFError) as exc:
            raise ConfigError(
                f"{path}: not a readable MCAP log ({exc}); try qball-ftc recover"
            ) from None


def metadata(path: str | Path) -> dict[str, dict[str, str]]:
    with _open(path) as f:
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
    count, last, complete = 0, 0, False
    schemas: dict[int, int] = {}
    channels: dict[int, int] = {}
    with _open(broken) as src, open(fixed, "wb") as dst:
        w = Writer(dst, compression=CompressionType.LZ4)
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
    """MAVLink telemetry log: each frame as an 8-byte big-endian time (us) and its bytes."""
    n = 0
    with open(out, "wb") as f:
        for m in messages(log, RAW_TOPICS):
            f.write(struct.pack(">Q", m.log_ns // 1000) + m.data)
            n += 1
    return n
