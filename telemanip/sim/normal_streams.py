"""Per-trial Gaussian noise for a batch, drawn ahead in blocks.

A single-trial run draws ``rng.normal(0, sigma, 6)`` from its own seeded generator
every step. numpy's ``Generator`` yields the same numbers whether they are drawn one
call at a time or as one block, so a batch can draw each trial's next ``block`` steps
in one call per trial and then hand out one (width, N) slice per step: a Python loop
over trials once per block, none per step, and every trial sees exactly the numbers
its single run would.
"""

from collections.abc import Sequence

import numpy as np

#: Steps drawn ahead per refill.
BLOCK = 256


class NormalStreams:
    """Standard normal numbers, ``width`` per step and trial, from one generator per trial.

    Args:
        generators: one generator per trial (consumed in order, as the single run consumes it).
        widths: how many numbers each trial draws per step (0 for none); at most ``width``.
        width: rows of the per-step array; a trial drawing fewer fills rows ``offsets[n]`` onward.
        offsets: first row each trial's numbers go to (the rest stay 0).
        block: steps drawn ahead per refill.
    """

    def __init__(
        self,
        generators: Sequence[np.random.Generator],
        widths: Sequence[int],
        width: int,
        offsets: Sequence[int] | None = None,
        block: int = BLOCK,
    ) -> None:
        self._generators = list(generators)
        self._widths = list(widths)
        self._offsets = list(offsets) if offsets is not None else [0] * len(self._generators)
        self._block = block
        # trial-major rows, so that each step's (width, N) view is column-major like the plant's state
        self._buffer = np.zeros((block, len(self._generators), width))
        self._next = block  # empty: the first call refills

    def _refill(self) -> None:
        for n, (rng, count, offset) in enumerate(zip(self._generators, self._widths, self._offsets, strict=True)):
            if count:
                self._buffer[:, n, offset : offset + count] = rng.standard_normal((self._block, count))
        self._next = 0

    def next(self) -> np.ndarray:
        """The next step's (width, N) numbers (a view, valid until the next call)."""
        if self._next == self._block:
            self._refill()
        row = self._buffer[self._next].T
        self._next += 1
        return row
