"""The log's MCAP writer: the ``mcap`` package's ``Writer``, byte for byte, faster per message.

mcap's ``Writer`` builds every Message record field by field in Python (a call and a
``struct.pack`` per field, 2.7 us a message) and, when a chunk closes, every entry of its
Message Index records likewise: with the chunk's zstd, one ~480 us stretch that a plant
polling beside the writer waits through (docs/BENCHMARKS.md, issue 13's fifteenth
session). :class:`LogWriter` writes the same file (64 KiB zstd chunks, every index, the
statistics, the summary with its offsets and CRC) with one ``struct`` call a message and
one per index; every other record is mcap's own class. It offers what the recorder uses
of mcap's ``Writer``: ``start``, ``register_schema``, ``register_channel``,
``add_metadata``, ``add_message``, ``flush``, ``finish``.
tests/companion/log/test_mcap_writer.py holds its bytes to mcap's ``Writer``.
"""

from __future__ import annotations

import struct
import sys
import zlib
from array import array
from typing import Any

import zstandard
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)
from mcap.writer import MCAP0_MAGIC

_MESSAGE = struct.Struct("<BQHIQQ")  # opcode, length, channel, sequence, log, publish time
_MESSAGE_FIELDS = 2 + 4 + 8 + 8
_INDEX_HEAD = struct.Struct("<BQHI")  # opcode, length, channel, entries' byte length
_FOOTER_CRC_HEAD = struct.Struct("<BQQQ")  # what the summary CRC covers of the footer


class LogWriter:
    """An MCAP file on ``stream`` with ``chunk_size``-byte zstd chunks (mcap's ``Writer``
    with ``compression=ZSTD`` and its other defaults)."""

    def __init__(self, stream: Any, chunk_size: int) -> None:
        self._stream = stream
        self._chunk_size = chunk_size
        self._records = RecordBuilder()  # records outside chunks, until written out
        self._chunk = bytearray()
        self._chunk_messages = 0
        self._chunk_start_ns = 0
        self._chunk_end_ns = 0
        # mcap's zstandard.compress, with one compressor kept: the same frames (its defaults),
        # without a new context per chunk (a 41 KB chunk 183 -> 151 us).
        self._zstd = zstandard.ZstdCompressor()
        self._index: dict[int, array[int]] = {}  # channel -> (log time, offset) pairs
        self._schemas: dict[int, Schema] = {}
        self._channels: dict[int, Channel] = {}
        self._chunk_indexes: list[ChunkIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._stats = Statistics(
            attachment_count=0,
            channel_count=0,
            channel_message_counts={},
            chunk_count=0,
            message_count=0,
            metadata_count=0,
            message_start_time=0,
            message_end_time=0,
            schema_count=0,
        )

    def start(self, profile: str, library: str) -> None:
        self._stream.write(MCAP0_MAGIC)
        Header(profile, library).write(self._records)
        self._write_records()

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        schema = Schema(id=len(self._schemas) + 1, data=data, encoding=encoding, name=name)
        self._schemas[schema.id] = schema
        self._stats.schema_count += 1
        self._in_chunk(schema)
        return schema.id

    def register_channel(
        self, topic: str, message_encoding: str, schema_id: int, metadata: dict[str, str]
    ) -> int:
        channel = Channel(
            id=len(self._channels) + 1,
            topic=topic,
            message_encoding=message_encoding,
            schema_id=schema_id,
            metadata=metadata,
        )
        self._channels[channel.id] = channel
        self._stats.channel_count += 1
        self._in_chunk(channel)
        return channel.id

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        self._write_records()
        offset = self._stream.tell()
        self._stats.metadata_count += 1
        Metadata(name=name, metadata=data).write(self._records)
        self._metadata_indexes.append(
            MetadataIndex(offset=offset, length=self._records.count, name=name)
        )
        self._write_records()

    def add_message(
        self, channel_id: int, log_time: int, data: bytes, publish_time: int, sequence: int
    ) -> None:
        stats = self._stats
        if stats.message_count == 0 or log_time < stats.message_start_time:
            stats.message_start_time = log_time
        if log_time > stats.message_end_time:
            stats.message_end_time = log_time
        counts = stats.channel_message_counts
        counts[channel_id] = counts.get(channel_id, 0) + 1
        stats.message_count += 1
        if self._chunk_messages == 0 or log_time < self._chunk_start_ns:
            self._chunk_start_ns = log_time
        if log_time > self._chunk_end_ns:
            self._chunk_end_ns = log_time
        index = self._index.get(channel_id)
        if index is None:
            index = self._index[channel_id] = array("Q")
        index.append(log_time)
        index.append(len(self._chunk))
        self._chunk_messages += 1
        chunk = self._chunk
        chunk += _MESSAGE.pack(
            Opcode.MESSAGE,
            _MESSAGE_FIELDS + len(data),
            channel_id,
            sequence,
            log_time,
            publish_time,
        )
        chunk += data
        if len(chunk) > self._chunk_size:
            self._finish_chunk()

    def flush(self) -> None:
        """The chunk in progress (if it has a message) and everything else to the file."""
        self._finish_chunk()
        self._write_records()
        self._stream.flush()

    def finish(self) -> None:
        """The last chunk, the data end, the summary and the footer (the stream stays open)."""
        self._finish_chunk()
        DataEnd(0).write(self._records)
        self._write_records()
        start = self._stream.tell()
        summary = RecordBuilder()
        offsets: list[SummaryOffset] = []
        groups: list[tuple[Opcode, list[Any]]] = [
            (Opcode.SCHEMA, list(self._schemas.values())),
            (Opcode.CHANNEL, list(self._channels.values())),
            (Opcode.STATISTICS, [self._stats]),
            (Opcode.CHUNK_INDEX, self._chunk_indexes),
            (Opcode.ATTACHMENT_INDEX, []),
            (Opcode.METADATA_INDEX, self._metadata_indexes),
        ]
        for opcode, records in groups:
            group_start = summary.count
            for record in records:
                record.write(summary)
            offsets.append(SummaryOffset(opcode, start + group_start, summary.count - group_start))
        offset_start = start + summary.count
        for offset in offsets:
            offset.write(summary)
        data = summary.end()
        summary_start = 0 if not data else start
        crc = zlib.crc32(
            _FOOTER_CRC_HEAD.pack(Opcode.FOOTER, 8 + 8 + 4, summary_start, offset_start),
            zlib.crc32(data),
        )
        self._stream.write(data)
        Footer(summary_start, offset_start, crc).write(self._records)
        self._write_records()
        self._stream.write(MCAP0_MAGIC)

    def _in_chunk(self, record: Schema | Channel) -> None:
        """A schema or channel record goes in the chunk being built, as mcap puts it."""
        builder = RecordBuilder()
        record.write(builder)
        self._chunk += builder.end()
        if len(self._chunk) > self._chunk_size:
            self._finish_chunk()

    def _finish_chunk(self) -> None:
        """The chunk, compressed, then its Message Index records (none without a message:
        its schemas and channels wait for the next)."""
        if self._chunk_messages == 0:
            return
        self._stats.chunk_count += 1
        data = bytes(self._chunk)
        compressed = self._zstd.compress(data)
        self._write_records()
        chunk_start = self._stream.tell()
        Chunk(
            compression="zstd",
            data=compressed,
            message_start_time=self._chunk_start_ns,
            message_end_time=self._chunk_end_ns,
            uncompressed_crc=zlib.crc32(data),
            uncompressed_size=len(data),
        ).write(self._records)
        chunk_length = self._records.count
        self._write_records()
        index_start = self._stream.tell()
        offsets = {}
        indexes = bytearray()
        for channel_id, entries in self._index.items():
            offsets[channel_id] = index_start + len(indexes)
            if sys.byteorder != "little":
                entries.byteswap()  # MCAP is little-endian
            body = entries.tobytes()
            indexes += _INDEX_HEAD.pack(
                Opcode.MESSAGE_INDEX, 2 + 4 + len(body), channel_id, len(body)
            )
            indexes += body
        self._stream.write(indexes)
        self._chunk_indexes.append(
            ChunkIndex(
                message_start_time=self._chunk_start_ns,
                message_end_time=self._chunk_end_ns,
                chunk_start_offset=chunk_start,
                chunk_length=chunk_length,
                message_index_offsets=offsets,
                message_index_length=len(indexes),
                compression="zstd",
                compressed_size=len(compressed),
                uncompressed_size=len(data),
            )
        )
        self._chunk = bytearray()
        self._chunk_messages = 0
        self._chunk_start_ns = 0
        self._chunk_end_ns = 0
        self._index = {}

    def _write_records(self) -> None:
        self._stream.write(self._records.end())
