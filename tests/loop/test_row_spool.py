"""The row spool: rows read back exactly across blocks, a reader during appends sees a prefix, memory stays flat."""

import threading
import tracemalloc

import numpy as np
import pytest

from telemanip.errors import ConfigurationError
from telemanip.loop.row_spool import RowSpool


def test_rows_read_back_exactly_across_blocks_and_the_limit_holds():
    rows = np.random.default_rng(7).standard_normal((53, 5))
    spool = RowSpool(5, max_rows=50, block_rows=7)  # 7 blocks on disk and one in memory
    taken = [spool.append(row) for row in rows]
    assert taken == [True] * 50 + [False] * 3
    assert len(spool) == 50 and spool.full
    np.testing.assert_array_equal(spool.array(), rows[:50])  # bit for bit
    spool.clear()
    assert len(spool) == 0 and spool.array().shape == (0, 5)
    spool.append(rows[0])
    np.testing.assert_array_equal(spool.array(), rows[:1])
    spool.close()


def test_a_reader_during_appends_always_sees_a_prefix_of_the_rows():
    spool = RowSpool(3, block_rows=64)
    count = 20_000
    # Every 997 rows (never a block boundary) the writer waits for one read, so reads in the
    # middle of a block are certain however the threads are scheduled; between those pauses
    # the reader runs free against the appends. (Run free only, a loaded 2-core CI machine
    # once let the writer finish all 20 000 rows before the reader's first read.)
    pause_every = 997
    paused = threading.Event()
    read_while_paused = threading.Event()
    writer_failed = []
    seen = []

    def append_all():
        for k in range(count):
            spool.append(np.array([k, 2.0 * k, -k]))
            if (k + 1) % pause_every == 0:
                read_while_paused.clear()
                paused.set()
                if not read_while_paused.wait(timeout=30.0):
                    writer_failed.append(f"no read within 30 s at row {k + 1}")
                    return

    writer = threading.Thread(target=append_all)
    writer.start()
    while writer.is_alive():
        pausing = paused.is_set()
        if pausing:
            paused.clear()
        seen.append(spool.array())
        if pausing:
            read_while_paused.set()
    writer.join()
    seen.append(spool.array())
    assert not writer_failed, writer_failed
    for rows in seen:
        k = np.arange(len(rows))
        np.testing.assert_array_equal(rows, np.column_stack([k, 2.0 * k, -k]))
    lengths = {len(rows) for rows in seen}
    assert len(seen[-1]) == count
    pause_lengths = set(range(pause_every, count + 1, pause_every))
    assert pause_lengths <= lengths, sorted(pause_lengths - lengths)


def test_memory_stays_at_one_block_while_the_rows_grow():
    spool = RowSpool(37, block_rows=1000)
    row = np.ones(37)
    tracemalloc.start()
    try:
        before = tracemalloc.get_traced_memory()[0]
        for _ in range(50_000):  # 14.8 MB of rows (a 100 Hz session log of 8.3 minutes)
            spool.append(row)
        grown = tracemalloc.get_traced_memory()[0] - before
    finally:
        tracemalloc.stop()
    assert len(spool) == 50_000
    assert grown < 100_000, grown  # [bytes]: under 1 % of the rows


@pytest.mark.parametrize(("width", "max_rows", "block_rows"), [(0, None, 10), (3, -1, 10), (3, None, 0)])
def test_a_bad_shape_is_refused_with_its_values(width, max_rows, block_rows):
    with pytest.raises(ConfigurationError, match=str(width)):
        RowSpool(width, max_rows=max_rows, block_rows=block_rows)


def test_another_reader_reads_the_rows_through_its_own_descriptor_from_a_bounded_extent():
    """What the engine hands the viewer: the extent (a count and at most one block of rows) and the file."""
    import os
    import pickle

    from telemanip.loop.row_spool import read_rows

    rows = np.random.default_rng(8).standard_normal((5000, 37))
    spool = RowSpool(37, block_rows=64)
    for row in rows:
        spool.append(row)
    extent = spool.extent()
    assert extent.rows_on_file + len(extent.recent) == 5000 and len(extent.recent) < 64
    # its size is that of the block in memory, not of the session: 5000 rows are 1.48 MB
    assert len(pickle.dumps(extent)) < 64 * 37 * 8 + 1000
    reader = os.dup(spool.fileno())  # a descriptor of its own, as one passed to another process
    try:
        spool.append(np.zeros(37))  # the writer goes on: the extent still reads as it was taken
        np.testing.assert_array_equal(read_rows(reader, pickle.loads(pickle.dumps(extent))), rows)
        # from a row on: inside the file, at its end, inside the block in memory, at the very end
        for start in (1, 63, extent.rows_on_file, extent.rows_on_file + 1, 5000):
            np.testing.assert_array_equal(read_rows(reader, extent, start), rows[start:])
        with pytest.raises(ValueError, match="row 5001 is not in a spool of 5000 rows"):
            read_rows(reader, extent, 5001)
        spool.clear()
        with pytest.raises(OSError, match="returned 0 of"):
            read_rows(reader, extent)
    finally:
        os.close(reader)
        spool.close()
