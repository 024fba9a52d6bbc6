"""The joint references of N trials as arrays, one sample per control step.

Each trial names a :class:`~telemanip.sim.reference.ReferenceSource`; trials that share
a source (the same circle) share its samples. The samples are solved through the trocar
by the sources themselves (the same cached samples the single runs use) and copied once
into a (steps, sources, 21) table, so a step's lookup is one gather for the whole batch,
or none when every trial follows the same reference.
"""

from collections.abc import Callable, Sequence

import numpy as np

from telemanip.errors import ConfigurationError
from telemanip.model.signals import JointReference
from telemanip.sim.reference import ReferenceSource

#: Columns of one sample in the table: q, qd, qdd (6 each), tip (3).
_WIDTH = 21


class BatchReference:
    """Per-trial joint references for a batch.

    Args:
        sources: one reference source per trial; the same object may serve several trials.
    """

    def __init__(self, sources: Sequence[ReferenceSource]) -> None:
        sources = list(sources)
        if not sources:
            raise ConfigurationError("a batch needs at least one trial's reference")
        unique: dict[int, int] = {}
        for source in sources:
            unique.setdefault(id(source), len(unique))
        self.sources = list({id(s): s for s in sources}.values())
        self.index = np.array([unique[id(s)] for s in sources])
        self.size = len(sources)
        self._shared = len(self.sources) == 1
        self._table = np.empty((0, len(self.sources), _WIDTH))
        self._last_step = -1
        self._last: JointReference | None = None

    @property
    def initial_q(self) -> np.ndarray:
        """(6, N) joint angles the trials start at [rad]."""
        return np.asfortranarray(np.column_stack([self.sources[i].initial_q for i in self.index]))

    @property
    def prepared(self) -> int:
        """Steps whose samples are in the table."""
        return len(self._table)

    def prepare(self, steps: int, progress: Callable[[float], None] | None = None) -> None:
        """Solve (through each source) and tabulate the samples of steps 0 .. ``steps``."""
        start = len(self._table)
        if steps + 1 <= start:
            return
        for source in self.sources:
            source.prepare(steps, progress)
        rows = np.empty((steps + 1 - start, len(self.sources), _WIDTH))
        for r, source in enumerate(self.sources):
            for k in range(start, steps + 1):
                sample = source.at(k)
                rows[k - start, r] = np.concatenate([sample.q, sample.qd, sample.qdd, sample.tip])
        self._table = np.concatenate([self._table, rows]) if start else rows

    def at(self, step: int) -> JointReference:
        """The reference of every trial at control step ``step``: (6, N) arrays, or (6, 1) if all share it."""
        if step == self._last_step:  # the loop asks for k + 1 after a step, then for k again
            return self._last
        if step >= len(self._table):
            self.prepare(max(step, 2 * len(self._table)))
        if self._shared:
            row = self._table[step, 0][:, None]
        else:
            row = self._table[step][self.index].T  # (21, N), trial-major memory: column-major views
        self._last_step = step
        self._last = JointReference(row[0:6], row[6:12], row[12:18], row[18:21])
        return self._last
