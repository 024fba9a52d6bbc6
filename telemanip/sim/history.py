"""Fixed-size ring buffers of recent samples, for live plots (constant memory)."""

import threading

import numpy as np


class History:
    """The last ``capacity`` rows of named, fixed-width channels, plus their times.

    Args:
        capacity: rows kept.
        channels: name -> width (values per row).
    """

    def __init__(self, capacity: int, channels: dict[str, int]) -> None:
        self.capacity = capacity
        self._t = np.full(capacity, np.nan)
        self._data = {name: np.full((capacity, width), np.nan) for name, width in channels.items()}
        self._count = 0
        self._lock = threading.Lock()

    def append(self, t: float, **values: np.ndarray | float) -> None:
        """Add one row; channels not given get NaN."""
        with self._lock:
            i = self._count % self.capacity
            self._t[i] = t
            for name, array in self._data.items():
                array[i] = values.get(name, np.nan)
            self._count += 1

    def clear(self) -> None:
        """Forget every row."""
        with self._lock:
            self._t[:] = np.nan
            for array in self._data.values():
                array[:] = np.nan
            self._count = 0

    def __len__(self) -> int:
        return min(self._count, self.capacity)

    @property
    def count(self) -> int:
        """Rows appended since creation or the last clear."""
        return self._count

    def since(self, count: int) -> tuple[int, np.ndarray, dict[str, np.ndarray]]:
        """Rows appended after the first ``count`` (at most the capacity): (new count, times, channels)."""
        with self._lock:
            new = self._count
            n = min(max(new - count, 0), self.capacity, new)
            order = (np.arange(new - n, new)) % self.capacity
            return new, self._t[order].copy(), {name: array[order].copy() for name, array in self._data.items()}

    def extend(self, t: np.ndarray, channels: dict[str, np.ndarray]) -> None:
        """Append rows (e.g. received from another process)."""
        for i in range(len(t)):
            self.append(float(t[i]), **{name: values[i] for name, values in channels.items()})

    def snapshot(self) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Times and channels in time order (copies)."""
        with self._lock:
            n = min(self._count, self.capacity)
            start = self._count - n
            order = (np.arange(n) + start) % self.capacity
            return self._t[order].copy(), {name: array[order].copy() for name, array in self._data.items()}
