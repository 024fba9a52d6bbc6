"""MCAP from many messages at once: the same bytes as mcap's Writer for the same messages."""

import io

import numpy as np
import pytest
from mcap.writer import CompressionType, Writer

from telemanip.loop.mcap_bulk import Messages, write_mcap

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
