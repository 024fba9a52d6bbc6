"""Progress of a long run: every few seconds of wall time, a line with the share done and the simulated time."""

import time
from collections.abc import Callable

#: Wall time between two progress lines [s].
PROGRESS_EVERY_S = 2.0


class SimulatedTimeProgress:
    """Says ``t =  12.30 / 33.20 s simulated (37 %)`` through ``say``, at most once every ``every_s``.

    Call it with the simulated time as often as is cheap (a clock read per call); the first
    line comes ``every_s`` after construction, so a short run prints none.

    Args:
        say: where a line goes (None: nowhere).
        end_s: simulated time at which the run ends [s].
        start_s: simulated time at which it starts [s].
        label: put before each line, e.g. ``"replay: "``.
        every_s: wall time between two lines [s] (:data:`PROGRESS_EVERY_S` if None).
    """

    def __init__(
        self,
        say: Callable[[str], None] | None,
        end_s: float,
        start_s: float = 0.0,
        label: str = "",
        every_s: float | None = None,
    ) -> None:
        self.say = say
        self.end_s = float(end_s)
        self.start_s = float(start_s)
        self.label = label
        self.every_s = PROGRESS_EVERY_S if every_s is None else every_s
        self._last = time.perf_counter()

    def line(self, t_s: float) -> str:
        """The line for simulated time ``t_s`` [s]."""
        span = self.end_s - self.start_s
        share = 100.0 * (t_s - self.start_s) / span if span > 0.0 else 100.0
        return f"{self.label}t = {t_s:6.2f} / {self.end_s:.2f} s simulated ({share:3.0f} %)"

    def __call__(self, t_s: float) -> None:
        """Say the line for ``t_s`` [s] if ``every_s`` has passed since the last one."""
        if self.say is None:
            return
        now = time.perf_counter()
        if now - self._last >= self.every_s:
            self._last = now
            self.say(self.line(t_s))
