"""An MCAP writer whose messages cost a few microseconds each: the file ``mcap.writer.Writer``
writes (chunked, zstd, every index, repeated schemas and channels, statistics, summary offsets,
summary CRC; no data-section CRC), byte for byte, for the calls LogWriter makes.

Why not the library's Writer: it builds a ``Message`` dataclass and a ``MessageIndex`` entry and
makes five small stream writes per message, about 20 µs. A compiled 300 s run records ~350 000
messages, so the writer alone took longer than the physics. Here a message is one struct pack
and two appends to the open chunk; the rare records (header, schemas, channels, metadata, chunk
and summary records) are still written by ``mcap.records``. ``test_mcap_writer`` holds the
output to the library Writer's, byte for byte.
"""

from __future__ import annotations

import struct
import zlib
from collections import defaultdict

import numpy as np
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (Channel, Chunk, ChunkIndex, DataEnd, Footer, Header, Metadata,
                          MetadataIndex, Schema, Statistics, SummaryOffset)
from mcap.writer import MCAP0_MAGIC

_MESSAGE = struct.Struct("<BQHIQQ")  # opcode, record length, channel, sequence, log, publish time
_MESSAGE_INDEX = struct.Struct("<BQHI")  # opcode, record length, channel, entries' length
_FOOTER_HEAD = struct.Struct("<BQQQ")


class ChunkWriter:
    """Writes an MCAP to ``stream`` (anything with ``write`` and ``tell``), chunks of more than
    ``chunk_size`` uncompressed bytes compressed with zstd. The same calls as the library's
    Writer: ``start``, ``register_schema``, ``register_channel``, ``add_message``,
    ``add_metadata``, ``finish``; and ``add_messages`` for many at once."""

    def __init__(self, stream, chunk_size: int = 1024 * 1024):
        self._stream = stream
        self._chunk_size = chunk_size
        self._chunk = bytearray()
        self._index: dict[int, list[int]] = {}  # channel -> [log time, offset, log time, ...]
        self._chunk_start = self._chunk_end = 0
        self._in_chunk = 0
        self._schemas: dict[int, Schema] = {}
        self._channels: dict[int, Channel] = {}
        self._chunk_indexes: list[ChunkIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._counts: defaultdict[int, int] = defaultdict(int)
        self._messages = self._metadata = self._chunks = 0
        self.chunked = 0  # messages in finished chunks
        self._start = self._end = 0

    def start(self, profile: str = "", library: str = "") -> None:
        self._stream.write(MCAP0_MAGIC)
        self._records(Header(profile, library))

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        sid = len(self._schemas) + 1
        self._schemas[sid] = schema = Schema(id=sid, data=data, encoding=encoding, name=name)
        self._chunk += _record_bytes(schema)
        self._maybe_finish_chunk()
        return sid

    def register_channel(self, topic: str, message_encoding: str, schema_id: int,
                         metadata: dict | None = None) -> int:
        cid = len(self._channels) + 1
        self._channels[cid] = channel = Channel(id=cid, topic=topic, schema_id=schema_id,
                                                message_encoding=message_encoding,
                                                metadata=metadata or {})
        self._chunk += _record_bytes(channel)
        self._maybe_finish_chunk()
        return cid

    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int,
                    sequence: int = 0) -> None:
        self.add_messages([(channel_id, log_time, data, publish_time, sequence)])

    def add_messages(self, messages) -> None:
        """``add_message`` of each (channel, log time, data, publish time, sequence) in turn."""
        counts, index, pack, size = self._counts, self._index, _MESSAGE.pack, self._chunk_size
        chunk = self._chunk
        for channel_id, log_time, data, publish_time, sequence in messages:
            if self._messages == 0 or log_time < self._start:
                self._start = log_time
            if log_time > self._end:
                self._end = log_time
            counts[channel_id] += 1
            self._messages += 1
            if self._in_chunk == 0 or log_time < self._chunk_start:
                self._chunk_start = log_time
            if log_time > self._chunk_end:
                self._chunk_end = log_time
            self._in_chunk += 1
            entries = index.get(channel_id)
            if entries is None:
                entries = index[channel_id] = []
            entries += (log_time, len(chunk))
            chunk += pack(Opcode.MESSAGE, 22 + len(data), channel_id, sequence, log_time,
                          publish_time)
            chunk += data
            if len(chunk) > size:
                self._finish_chunk()
                chunk, index = self._chunk, self._index

    def add_metadata(self, name: str, data: dict) -> None:
        offset = self._stream.tell()
        self._metadata += 1
        record = _record_bytes(Metadata(name=name, metadata=data))
        self._stream.write(record)
        self._metadata_indexes.append(MetadataIndex(offset=offset, length=len(record), name=name))

    def finish(self) -> None:
        """The open chunk, the data end, the summary (schemas, channels, statistics, chunk,
        attachment and metadata indexes, each group's offset), the footer and the magic."""
        self._finish_chunk()
        self._records(DataEnd(0))
        summary_start = self._stream.tell()
        rb = RecordBuilder()
        offsets = []
        stats = Statistics(attachment_count=0, channel_count=len(self._channels),
                           channel_message_counts=self._counts, chunk_count=self._chunks,
                           message_count=self._messages, metadata_count=self._metadata,
                           message_start_time=self._start, message_end_time=self._end,
                           schema_count=len(self._schemas))
        groups = ((Opcode.SCHEMA, self._schemas.values()), (Opcode.CHANNEL, self._channels.values()),
                  (Opcode.STATISTICS, [stats]), (Opcode.CHUNK_INDEX, self._chunk_indexes),
                  (Opcode.ATTACHMENT_INDEX, []), (Opcode.METADATA_INDEX, self._metadata_indexes))
        for opcode, records in groups:
            group_start = rb.count
            for record in records:
                record.write(rb)
            offsets.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + group_start,
                                         group_length=rb.count - group_start))
        offset_start = summary_start + rb.count
        for offset in offsets:
            offset.write(rb)
        summary = rb.end()
        crc = zlib.crc32(_FOOTER_HEAD.pack(Opcode.FOOTER, 20, summary_start, offset_start),
                         zlib.crc32(summary))
        self._stream.write(summary)
        self._records(Footer(summary_start=summary_start, summary_offset_start=offset_start,
                             summary_crc=crc))
        self._stream.write(MCAP0_MAGIC)

    def _records(self, *records) -> None:
        for record in records:
            self._stream.write(_record_bytes(record))

    def _maybe_finish_chunk(self) -> None:
        if len(self._chunk) > self._chunk_size:
            self._finish_chunk()

    def _finish_chunk(self) -> None:
        """The open chunk (if it holds a message), then its message indexes, one per channel in
        the order the chunk first saw them."""
        if self._in_chunk == 0:
            return
        self._chunks += 1
        self.chunked = self._messages
        data = bytes(self._chunk)
        compressed = zstandard.compress(data)
        chunk = _record_bytes(Chunk(compression="zstd", data=compressed,
                                    message_start_time=self._chunk_start,
                                    message_end_time=self._chunk_end,
                                    uncompressed_crc=zlib.crc32(data), uncompressed_size=len(data)))
        chunk_offset = self._stream.tell()
        self._stream.write(chunk)
        index_start = self._stream.tell()
        indexes, offsets = bytearray(), {}
        for cid, entries in self._index.items():
            offsets[cid] = index_start + len(indexes)
            body = np.asarray(entries, dtype="<u8").tobytes()
            indexes += _MESSAGE_INDEX.pack(Opcode.MESSAGE_INDEX, 6 + len(body), cid, len(body))
            indexes += body
        self._stream.write(bytes(indexes))
        self._chunk_indexes.append(ChunkIndex(
            message_start_time=self._chunk_start, message_end_time=self._chunk_end,
            chunk_start_offset=chunk_offset, chunk_length=len(chunk),
            message_index_offsets=offsets, message_index_length=len(indexes), compression="zstd",
            compressed_size=len(compressed), uncompressed_size=len(data)))
        self._chunk = bytearray()
        self._index = {}
        self._in_chunk = 0
        self._chunk_start = self._chunk_end = 0


def _record_bytes(record) -> bytes:
    rb = RecordBuilder()
    record.write(rb)
    return rb.end()
