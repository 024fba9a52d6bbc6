"""An MCAP file from many messages at once: byte for byte what ``mcap``'s own ``Writer`` writes.

``mcap.writer.Writer.add_message`` builds each message record in Python, a dozen calls a
message: 8 us a message on this machine, 1.9 s for the 240 000 messages of a 10-minute
session log. :func:`write_mcap` takes every message at once and builds the records with
numpy (one 31-byte header a message, the message indexes as arrays); everything else (chunk
boundaries at the same 1 MiB, zstd at the same level, the indexes, statistics and summary)
is what ``Writer`` does, in the same order, through ``mcap``'s own record classes, so the file
is the same file (``tests/loop/test_mcap_bulk.py`` compares the bytes).

The call corresponds to ``Writer(stream)`` (zstd chunks, all indexes, CRCs), ``start``, each
schema registered before its channel, every message (``publish_time`` = ``log_time``,
``sequence`` 0), then each metadata record and each attachment, and ``finish``.
"""

import io
import struct
import zlib
from collections.abc import Sequence
from dataclasses import dataclass
from typing import BinaryIO

import numpy as np
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    AttachmentIndex,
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

#: ``Writer``'s default chunk size [bytes of uncompressed records].
CHUNK_SIZE = 1024 * 1024

#: A message record's fixed part: opcode, record length, channel, sequence, log and publish time.
_MESSAGE_HEADER = np.dtype(
    [("opcode", "u1"), ("length", "<u8"), ("channel", "<u2"), ("sequence", "<u4"), ("log", "<u8"), ("publish", "<u8")]
)


@dataclass(frozen=True)
class Messages:
    """Messages in file order.

    Attributes:
        channels: channel id of each, ``(m,)``.
        log_times: log time of each [ns], ``(m,)``.
        data: the encoded messages, ``m`` of them.
    """

    channels: np.ndarray
    log_times: np.ndarray
    data: Sequence[bytes]

    @staticmethod
    def join(parts: "Sequence[Messages]") -> "Messages":
        """``parts``' messages, one after the other."""
        return Messages(
            np.concatenate([np.asarray(p.channels, np.uint16) for p in parts]),
            np.concatenate([np.asarray(p.log_times, np.uint64) for p in parts]),
            [d for p in parts for d in p.data],
        )


def _message_records(messages: Messages, start: int, stop: int) -> bytes:
    """The message records of messages ``start:stop``, concatenated as the chunk holds them."""
    data = messages.data[start:stop]
    headers = np.zeros(stop - start, _MESSAGE_HEADER)
    headers["opcode"] = Opcode.MESSAGE
    headers["length"] = [22 + len(d) for d in data]  # channel, sequence, two times, the data
    headers["channel"] = messages.channels[start:stop]
    headers["log"] = headers["publish"] = messages.log_times[start:stop]
    raw = headers.tobytes()
    size = _MESSAGE_HEADER.itemsize
    parts = [b""] * (2 * len(data))
    parts[0::2] = [raw[k : k + size] for k in range(0, len(raw), size)]
    parts[1::2] = data
    return b"".join(parts)


def _message_index(channel: int, log_times: np.ndarray, offsets: np.ndarray) -> bytes:
    """One MESSAGE_INDEX record: (log time, offset in the chunk) of each message of ``channel``."""
    entries = np.column_stack([log_times, offsets]).astype("<u8").tobytes()
    return struct.pack("<BQHI", Opcode.MESSAGE_INDEX, 2 + 4 + len(entries), channel, len(entries)) + entries


def write_mcap(
    stream: BinaryIO,
    channels: Sequence[tuple[str, str, str, bytes]],
    messages: Messages,
    metadata: Sequence[tuple[str, dict[str, str]]] = (),
    attachments: Sequence[tuple[str, str, bytes]] = (),
    library: str = "telemanip",
    chunk_size: int = CHUNK_SIZE,
) -> None:
    """Write an MCAP file to ``stream`` (its position must be where the file starts: ``tell()`` is used).

    Args:
        stream: a seekable binary stream open for writing.
        channels: (topic, message encoding, schema name, schema) for each channel, the schema's
            encoding ``jsonschema``; channel and schema ids count from 1 in this order.
        messages: every message, in the order to write them.
        metadata: (name, key-value strings) records, written after the messages.
        attachments: (name, media type, content), written after the metadata, times 0.
        library: the header's library field.
        chunk_size: a chunk closes after the message that takes it over this size [bytes].
    """
    writer = BulkMcapWriter(stream, channels, library, chunk_size)
    writer.add(messages)
    writer.finish(metadata, attachments)


class BulkMcapWriter:
    """:func:`write_mcap` a part at a time: the messages come in several :meth:`add` calls.

    Each full chunk is written as soon as its messages are in (the file is the one
    :func:`write_mcap` writes of all the messages at once); the rest wait for the next call.
    :meth:`finished_copy` gives the file as it would be finished now and leaves this writer as
    it was, so a long session's file can be built as the session goes and handed out at any
    time for the cost of its last chunk.

    Args:
        stream: a seekable binary stream open for writing (and reading, for :meth:`finished_copy`),
            at the file's start.
        channels, library, chunk_size: as :func:`write_mcap`.
    """

    def __init__(
        self,
        stream: BinaryIO,
        channels: Sequence[tuple[str, str, str, bytes]],
        library: str = "telemanip",
        chunk_size: int = CHUNK_SIZE,
    ) -> None:
        self.stream = stream
        self.chunk_size = chunk_size
        stream.write(MCAP0_MAGIC)
        builder = RecordBuilder()
        Header("", library).write(builder)
        stream.write(builder.end())
        # the first chunk starts with the schema and channel records, one of each per topic in turn
        self.schemas: list[Schema] = []
        self.channels: list[Channel] = []
        for index, (topic, encoding, schema_name, schema) in enumerate(channels, start=1):
            self.schemas.append(Schema(id=index, name=schema_name, encoding="jsonschema", data=schema))
            self.channels.append(
                Channel(id=index, topic=topic, message_encoding=encoding, schema_id=index, metadata={})
            )
            self.schemas[-1].write(builder)
            self.channels[-1].write(builder)
        self._head = builder.end()  # the records that open the next chunk (the first chunk's only)
        self._pending = Messages(np.zeros(0, np.uint16), np.zeros(0, np.uint64), [])  # not in a chunk yet
        self.chunk_indexes: list[ChunkIndex] = []
        #: messages per channel, in the order the channels first appeared (as ``Writer`` counts them)
        self.channel_counts: dict[int, int] = {}
        self.message_count = 0
        self._times: tuple[int, int] | None = None  # earliest and latest log time so far [ns]

    def add(self, messages: Messages) -> None:
        """Append ``messages`` (in file order) and write every chunk they fill."""
        count = len(messages.data)
        if count == 0:
            return
        channel_ids = np.asarray(messages.channels, np.uint16)
        log_times = np.asarray(messages.log_times, np.uint64)
        first_ids, first_at, per_channel = np.unique(channel_ids, return_index=True, return_counts=True)
        for order in np.argsort(first_at, kind="stable"):
            channel = int(first_ids[order])
            self.channel_counts[channel] = self.channel_counts.get(channel, 0) + int(per_channel[order])
        self.message_count += count
        earliest, latest = int(log_times.min()), int(log_times.max())
        if self._times is not None:
            earliest, latest = min(earliest, self._times[0]), max(latest, self._times[1])
        self._times = (earliest, latest)

        pending = Messages.join([self._pending, Messages(channel_ids, log_times, messages.data)])
        total = len(pending.data)
        sizes = np.fromiter((len(d) for d in pending.data), np.int64, total) + _MESSAGE_HEADER.itemsize
        ends = np.cumsum(sizes)  # offset after message k, counted from the first pending message's start
        start, head = 0, self._head
        while start < total:
            base = int(ends[start - 1]) if start else 0
            # the first message after which the chunk holds more than chunk_size bytes closes it
            stop = int(np.searchsorted(ends, self.chunk_size - len(head) + base, side="right")) + 1
            if stop > total:
                break  # Writer closes a chunk that is not full only in finish()
            self._close_chunk(head, pending, start, stop, ends)
            start, head = stop, b""
        self._pending = Messages(pending.channels[start:], pending.log_times[start:], pending.data[start:])
        self._head = head

    def finish(
        self, metadata: Sequence[tuple[str, dict[str, str]]] = (), attachments: Sequence[tuple[str, str, bytes]] = ()
    ) -> None:
        """Write the metadata, the attachments, the last chunk and the summary (as :func:`write_mcap`)."""
        stream, builder = self.stream, RecordBuilder()
        metadata_indexes = []
        for name, values in metadata:
            offset = stream.tell()
            Metadata(name=name, metadata=values).write(builder)
            record = builder.end()
            stream.write(record)
            metadata_indexes.append(MetadataIndex(offset=offset, length=len(record), name=name))
        attachment_indexes = []
        for name, media_type, content in attachments:
            offset = stream.tell()
            Attachment(create_time=0, log_time=0, name=name, media_type=media_type, data=content).write(builder)
            record = builder.end()
            stream.write(record)
            attachment_indexes.append(
                AttachmentIndex(
                    offset=offset,
                    length=len(record),
                    create_time=0,
                    log_time=0,
                    data_size=len(content),
                    name=name,
                    media_type=media_type,
                )
            )
        pending = self._pending
        if pending.data:
            sizes = np.fromiter((len(d) for d in pending.data), np.int64, len(pending.data))
            ends = np.cumsum(sizes + _MESSAGE_HEADER.itemsize)
            self._close_chunk(self._head, pending, 0, len(pending.data), ends)

        DataEnd(0).write(builder)
        stream.write(builder.end())
        earliest, latest = self._times if self._times is not None else (0, 0)
        statistics = Statistics(
            attachment_count=len(attachment_indexes),
            channel_count=len(self.channels),
            channel_message_counts=dict(self.channel_counts),
            chunk_count=len(self.chunk_indexes),
            message_count=self.message_count,
            metadata_count=len(metadata_indexes),
            message_start_time=earliest,
            message_end_time=latest,
            schema_count=len(self.schemas),
        )
        _finish(
            stream, self.schemas, self.channels, statistics, self.chunk_indexes, attachment_indexes, metadata_indexes
        )

    def finished_copy(
        self,
        messages: Messages | None = None,
        metadata: Sequence[tuple[str, dict[str, str]]] = (),
        attachments: Sequence[tuple[str, str, bytes]] = (),
    ) -> bytes:
        """The file as :meth:`add` of ``messages`` and :meth:`finish` would end it now [bytes].

        This writer stays open, as it was (``messages`` are not added to it).
        """
        self.stream.flush()
        self.stream.seek(0)
        written = self.stream.read()  # the chunks so far: their offsets in the file are the copy's
        copy = BulkMcapWriter.__new__(BulkMcapWriter)
        copy.__dict__.update(self.__dict__)
        copy.stream = io.BytesIO(written)
        copy.stream.seek(0, io.SEEK_END)
        copy.chunk_indexes = list(self.chunk_indexes)
        copy.channel_counts = dict(self.channel_counts)
        if messages is not None:
            copy.add(messages)
        copy.finish(metadata, attachments)
        return copy.stream.getvalue()

    def _close_chunk(self, head: bytes, pending: Messages, start: int, stop: int, ends: np.ndarray) -> None:
        """Write the chunk of ``head`` and pending messages ``start:stop``, and its message indexes."""
        stream, builder = self.stream, RecordBuilder()
        body = head + _message_records(pending, start, stop)
        times = np.asarray(pending.log_times[start:stop], np.uint64)
        compressed = zstandard.compress(body)  # the level Writer uses (zstd's default, 3)
        chunk = Chunk(
            compression="zstd",
            data=compressed,
            message_start_time=int(times.min()),
            message_end_time=int(times.max()),
            uncompressed_crc=zlib.crc32(body),
            uncompressed_size=len(body),
        )
        chunk_start = stream.tell()
        chunk.write(builder)
        chunk_record = builder.end()
        stream.write(chunk_record)
        # each message's offset in the chunk: its record's start, after the head
        base = int(ends[start - 1]) if start else 0
        offsets = len(head) + np.concatenate([[base], ends[start : stop - 1]]) - base
        ids = np.asarray(pending.channels[start:stop], np.uint16)
        _, first_seen = np.unique(ids, return_index=True)
        index_start, index_offsets, written = stream.tell(), {}, 0
        for channel in ids[np.sort(first_seen)].tolist():  # in the order the channels first appear
            mine = ids == channel
            index_offsets[channel] = index_start + written
            record = _message_index(channel, times[mine], offsets[mine])
            stream.write(record)
            written += len(record)
        self.chunk_indexes.append(
            ChunkIndex(
                message_start_time=chunk.message_start_time,
                message_end_time=chunk.message_end_time,
                chunk_start_offset=chunk_start,
                chunk_length=len(chunk_record),
                message_index_offsets=index_offsets,
                message_index_length=written,
                compression=chunk.compression,
                compressed_size=len(compressed),
                uncompressed_size=chunk.uncompressed_size,
            )
        )


def _finish(
    stream: BinaryIO,
    schemas: list[Schema],
    channels: list[Channel],
    statistics: Statistics,
    chunk_indexes: list[ChunkIndex],
    attachment_indexes: list[AttachmentIndex],
    metadata_indexes: list[MetadataIndex],
) -> None:
    """The summary section, its offsets, the footer and the closing magic, as ``Writer.finish``."""
    summary_start = stream.tell()
    summary = RecordBuilder()
    offsets = []
    groups = (
        (Opcode.SCHEMA, schemas),
        (Opcode.CHANNEL, channels),
        (Opcode.STATISTICS, [statistics]),
        (Opcode.CHUNK_INDEX, chunk_indexes),
        (Opcode.ATTACHMENT_INDEX, attachment_indexes),
        (Opcode.METADATA_INDEX, metadata_indexes),
    )
    for opcode, records in groups:
        group_start = summary.count
        for record in records:
            record.write(summary)
        offsets.append(
            SummaryOffset(
                group_opcode=opcode, group_start=summary_start + group_start, group_length=summary.count - group_start
            )
        )
    summary_offset_start = summary_start + summary.count
    for offset in offsets:
        offset.write(summary)
    data = summary.end()
    crc = zlib.crc32(data)
    crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 8 + 8 + 4, summary_start, summary_offset_start), crc)
    stream.write(data)
    footer = RecordBuilder()
    Footer(summary_start=summary_start, summary_offset_start=summary_offset_start, summary_crc=crc).write(footer)
    stream.write(footer.end())
    stream.write(MCAP0_MAGIC)
