"""MCAP from many messages at once: the same bytes as mcap's Writer for the same messages."""

import io

import numpy as np
import pytest
from mcap.writer import CompressionType, Writer

from telemanip.loop.mcap_bulk import BulkMcapWriter, Messages, write_mcap

CHANNELS = [("/a", "json", "A", b'{"type": "object"}'), ("/b", "json", "B", b"{}"), ("/c", "json", "C", b"{}")]


def messages(count: int, seed: int) -> Messages:
    """Messages of varied sizes on three channels, some out of time order (as events are)."""
    rng = np.random.default_rng(seed)
    channels = rng.choice([1, 2, 3], count, p=[0.5, 0.3, 0.2])
    times = np.sort(rng.integers(0, 10**12, count))
    times[-5:] = rng.integers(0, 10**12, min(5, count))
    data = [bytes(rng.integers(32, 127, int(rng.integers(1, 900)), dtype=np.uint8)) for _ in range(count)]
    return Messages(channels.astype(np.uint16), times.astype(np.uint64), data)


def with_mcap_writer(batch: Messages, metadata, attachments, chunk_size: int) -> bytes:
    stream = io.BytesIO()
    writer = Writer(stream, chunk_size=chunk_size, compression=CompressionType.ZSTD)
    writer.start(profile="", library="telemanip")
    for topic, encoding, name, schema in CHANNELS:
        writer.register_channel(topic, encoding, writer.register_schema(name, "jsonschema", schema))
    for channel, time, data in zip(batch.channels.tolist(), batch.log_times.tolist(), batch.data, strict=True):
        writer.add_message(channel, log_time=time, publish_time=time, data=data)
    for name, values in metadata:
        writer.add_metadata(name, values)
    for name, media_type, content in attachments:
        writer.add_attachment(0, 0, name, media_type, content)
    writer.finish()
    return stream.getvalue()


@pytest.mark.parametrize(
    ("count", "chunk_size", "metadata", "attachments"),
    [
        (3000, 20_000, [("telemanip", {"configuration": "{}"})], [("path.csv", "text/csv", b"t,x\n0,1\n")]),
        (3000, 20_000, [], []),
        (1, 1024 * 1024, [("m", {"k": "v"})], []),  # one message, one chunk closed only at the end
        (0, 1024 * 1024, [], []),  # no chunk at all
        (500, 1, [], []),  # every message closes its chunk
    ],
)
def test_the_file_is_mcaps_writers_byte_for_byte(count, chunk_size, metadata, attachments):
    batch = messages(count, seed=count + chunk_size)
    stream = io.BytesIO()
    write_mcap(stream, CHANNELS, batch, metadata=metadata, attachments=attachments, chunk_size=chunk_size)
    assert stream.getvalue() == with_mcap_writer(batch, metadata, attachments, chunk_size)


def _part(batch: Messages, start: int, stop: int) -> Messages:
    return Messages(batch.channels[start:stop], batch.log_times[start:stop], batch.data[start:stop])


@pytest.mark.parametrize(("count", "chunk_size"), [(3000, 20_000), (3000, 1), (40, 1024 * 1024)])
def test_a_file_written_a_part_at_a_time_is_the_file_of_all_at_once_and_a_finished_copy_the_file_so_far(
    count, chunk_size
):
    """Seeded random cuts, some of zero messages; a copy finished after each part is the file of the messages so far,
    and taking it leaves the writer as it was."""
    metadata, attachments = [("telemanip", {"configuration": "{}"})], [("path.csv", "text/csv", b"t,x\n0,1\n")]
    batch = messages(count, seed=7)
    cuts = np.sort(np.random.default_rng(3).integers(0, count + 1, 12)).tolist()
    stream = io.BytesIO()
    writer = BulkMcapWriter(stream, CHANNELS, chunk_size=chunk_size)
    for start, stop in zip([0, *cuts], [*cuts, count], strict=True):
        writer.add(_part(batch, start, stop))
        copy = writer.finished_copy(None, metadata, attachments)
        assert copy == with_mcap_writer(_part(batch, 0, stop), metadata, attachments, chunk_size), stop
    # a copy with messages of its own: the file of all of them, the writer still without them
    cut = count // 2
    writer = BulkMcapWriter(io.BytesIO(), CHANNELS, chunk_size=chunk_size)
    writer.add(_part(batch, 0, cut))
    expected = with_mcap_writer(batch, metadata, attachments, chunk_size)
    assert writer.finished_copy(_part(batch, cut, count), metadata, attachments) == expected
    assert writer.message_count == cut
    writer.add(_part(batch, cut, count))
    assert writer.finished_copy(None, metadata, attachments) == expected
    stream = io.BytesIO()
    writer = BulkMcapWriter(stream, CHANNELS, chunk_size=chunk_size)
    for start, stop in zip([0, *cuts], [*cuts, count], strict=True):
        writer.add(_part(batch, start, stop))
    writer.finish(metadata, attachments)
    assert stream.getvalue() == with_mcap_writer(batch, metadata, attachments, chunk_size)
