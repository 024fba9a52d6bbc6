"""How long a drag takes to show: from its first handle (or picture) message to the first frame with the arm moved.

``tools/bench_app.py`` reports these; the page's feel is this figure plus the browser's own frame.
"""

import time

import numpy as np

#: Latencies kept (the newest).
KEPT = 10_000


class DragLatency:
    """A probe armed at each drag's start, fired by its first move, read by the frame that shows the arm moved.

    Args:
        session: the session (its latest published state gives the joints the drag starts from).
    """

    def __init__(self, session) -> None:
        self.session = session
        self.armed = False
        self._started: tuple[float, np.ndarray] | None = None
        #: per drag: wall time from its first move message to the first drawn frame with the arm moved [s]
        self.latencies: list[float] = []

    def moved(self) -> None:
        """The drag moved the master: time it to the first frame that shows the arm moved (once a drag)."""
        if self.armed and self.session.latest is not None:
            self.armed = False
            self._started = (time.perf_counter(), self.session.latest.snapshot.q.copy())

    def drawn(self, q: np.ndarray, at: float) -> None:
        """A frame showing joints ``q`` [rad] was drawn at wall time ``at`` [s]."""
        started = self._started
        if started is not None and np.abs(q - started[1]).max() > 1e-6:
            self.latencies.append(at - started[0])
            del self.latencies[:-KEPT]
            self._started = None
