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
    stream.write(MCAP0_MAGIC)
    builder = RecordBuilder()
    Header("", library).write(builder)
    stream.write(builder.end())

    # the first chunk starts with the schema and channel records, one of each per topic in turn
    schemas, registered = [], []
    for index, (topic, encoding, schema_name, schema) in enumerate(channels, start=1):
        schemas.append(Schema(id=index, name=schema_name, encoding="jsonschema", data=schema))
        registered.append(Channel(id=index, topic=topic, message_encoding=encoding, schema_id=index, metadata={}))
        schemas[-1].write(builder)
        registered[-1].write(builder)
    prefix = builder.end()

    count = len(messages.data)
    log_times = np.asarray(messages.log_times, np.uint64)
    channel_ids = np.asarray(messages.channels, np.uint16)
    sizes = np.fromiter((len(d) for d in messages.data), np.int64, count) + _MESSAGE_HEADER.itemsize
    ends = np.cumsum(sizes)  # offset after message k, counted from the first message's start
    chunk_indexes: list[ChunkIndex] = []
    pending: tuple[bytes, int, int] | None = None  # the last chunk: Writer closes it only in finish()

    def close_chunk(head: bytes, start: int, stop: int) -> None:
        body = head + _message_records(messages, start, stop)
        times = log_times[start:stop]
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
        ids = channel_ids[start:stop]
        _, first_seen = np.unique(ids, return_index=True)
        index_start, index_offsets, written = stream.tell(), {}, 0
        for channel in ids[np.sort(first_seen)].tolist():  # in the order the channels first appear
            mine = ids == channel
            index_offsets[channel] = index_start + written
            record = _message_index(channel, times[mine], offsets[mine])
            stream.write(record)
            written += len(record)
        chunk_indexes.append(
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

    start, head = 0, prefix
    while start < count:
        base = int(ends[start - 1]) if start else 0
        # the first message after which the chunk holds more than chunk_size bytes closes it
        stop = int(np.searchsorted(ends, chunk_size - len(head) + base, side="right")) + 1
        if stop > count:
            pending = (head, start, count)
            break
        close_chunk(head, start, stop)
        start, head = stop, b""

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
    if pending is not None:
        close_chunk(*pending)

    DataEnd(0).write(builder)
    stream.write(builder.end())
    counts: dict[int, int] = {}
    if count:
        first_ids, first_at, per_channel = np.unique(channel_ids, return_index=True, return_counts=True)
        for order in np.argsort(first_at, kind="stable"):
            counts[int(first_ids[order])] = int(per_channel[order])
    statistics = Statistics(
        attachment_count=len(attachment_indexes),
        channel_count=len(registered),
        channel_message_counts=counts,
        chunk_count=len(chunk_indexes),
        message_count=count,
        metadata_count=len(metadata_indexes),
        message_start_time=int(log_times.min()) if count else 0,
        message_end_time=int(log_times.max()) if count else 0,
        schema_count=len(schemas),
    )
    _finish(stream, schemas, registered, statistics, chunk_indexes, attachment_indexes, metadata_indexes)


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
