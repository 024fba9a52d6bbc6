"""Rows of numbers recorded in real time, with flat memory however long the session.

A :class:`RowSpool` keeps one block of fixed-width float64 rows in memory and, each time the
block fills, writes it to an anonymous temporary file (no name on disk: the operating system
removes it when the spool is closed or the process ends). Kept as Python lists of small numpy
arrays, a 100 Hz session log grew the engine process by 7.9 MiB a minute; spooled, its memory
is one block (37 columns x 1000 rows = 296 kB) and the disk holds 1.8 MB a minute.

One thread appends (the control loop), any other may read: blocks on disk never change once
written and are read by offset (``os.pread``), so only the copy of the block in memory is
taken under the lock. A reader in another process needs no more than that either:
:meth:`RowSpool.extent` (the rows on file and a copy of the block in memory, at most
``block_rows`` rows whatever the session's length) and a descriptor of the file
(:meth:`RowSpool.fileno`, passed to the other process), and :func:`read_rows` reads the rest
itself. That is how the app's viewer reads the engine's session log without the engine
copying it.
"""

import os
import tempfile
import threading
from dataclasses import dataclass

import numpy as np

from telemanip.errors import ConfigurationError


@dataclass(frozen=True)
class SpoolExtent:
    """The rows of a :class:`RowSpool` at one instant, all but the block in memory left on its file.

    Attributes:
        width: numbers per row.
        rows_on_file: rows written to the file so far (they never change until a clear).
        recent: the rows still in memory, after those on file, a copy, ``(k, width)`` with
            ``k < block_rows``.
    """

    width: int
    rows_on_file: int
    recent: np.ndarray

    def __len__(self) -> int:
        return self.rows_on_file + len(self.recent)


def read_rows(fd: int, extent: SpoolExtent, start: int = 0) -> np.ndarray:
    """The rows of ``extent`` from row ``start`` on, as a new ``(rows, width)`` array.

    Args:
        fd: a descriptor of the spool's file (its own, or one passed from the spool's process);
            only read, by offset.
        extent: what :meth:`RowSpool.extent` returned.
        start: the first row to read (0: all of them).

    Raises:
        OSError: the file holds fewer rows than ``extent`` says (it was cleared meanwhile).
        ValueError: ``start`` is not a row of ``extent`` (nor its end).
    """
    if not 0 <= start <= len(extent):
        raise ValueError(f"row {start} is not in a spool of {len(extent)} rows")
    first = min(start, extent.rows_on_file)
    size = (extent.rows_on_file - first) * extent.width * 8
    stored = os.pread(fd, size, first * extent.width * 8) if size else b""
    if len(stored) != size:
        raise OSError(f"the row spool's file returned {len(stored)} of {size} bytes")
    older = np.frombuffer(stored, dtype=np.float64).reshape(extent.rows_on_file - first, extent.width)
    return np.concatenate([older, extent.recent[start - first :]])


class RowSpool:
    """Append-only table of ``width`` float64 columns, spilled to disk a block at a time.

    Args:
        width: numbers per row.
        max_rows: most rows kept; :meth:`append` refuses more (None: no limit).
        block_rows: rows held in memory before they go to the file.
    """

    def __init__(self, width: int, max_rows: int | None = None, block_rows: int = 1000) -> None:
        if width < 1 or block_rows < 1 or (max_rows is not None and max_rows < 0):
            raise ConfigurationError(f"row spool of width {width!r}, {block_rows!r} rows a block, most {max_rows!r}")
        self.width = int(width)
        self.max_rows = max_rows
        self._block = np.empty((int(block_rows), self.width))
        self._in_block = 0
        self._spilled_rows = 0
        self._file = tempfile.TemporaryFile()  # noqa: SIM115 - closed by close() or at exit
        self._lock = threading.Lock()

    def __len__(self) -> int:
        return self._spilled_rows + self._in_block

    @property
    def full(self) -> bool:
        """No more rows are taken."""
        return self.max_rows is not None and len(self) >= self.max_rows

    def append(self, row: np.ndarray) -> bool:
        """Add one row (``width`` numbers); False, and nothing added, once ``max_rows`` are kept."""
        if self.full:
            return False
        with self._lock:
            self._block[self._in_block] = row
            self._in_block += 1
            if self._in_block == len(self._block):
                # written before the count moves on: a reader never sees rows the file lacks
                os.pwrite(self._file.fileno(), self._block.tobytes(), self._spilled_rows * self.width * 8)
                self._spilled_rows += self._in_block
                self._in_block = 0
        return True

    def extent(self) -> SpoolExtent:
        """The rows so far: how many are on file, and a copy of those in memory (at most one block)."""
        with self._lock:
            return SpoolExtent(self.width, self._spilled_rows, self._block[: self._in_block].copy())

    def fileno(self) -> int:
        """The descriptor of the spool's file (for :func:`read_rows`, here or in another process)."""
        return self._file.fileno()

    def array(self) -> np.ndarray:
        """Every row so far, as a new ``(rows, width)`` array."""
        return read_rows(self.fileno(), self.extent())

    def clear(self) -> None:
        """Drop every row (the file is truncated)."""
        with self._lock:
            self._file.truncate(0)
            self._spilled_rows = 0
            self._in_block = 0

    def close(self) -> None:
        """Release the file."""
        self._file.close()
