"""Run a control loop against the wall clock: a background thread paced to real time.

Each control step k is due at ``t0 + k dt``. The thread sleeps until the next step is
due, drains the command queue (GUI callbacks submit plain callables, so that every
change to the simulation happens in this thread), and runs the step. A step that
starts more than one period after its due time counts as *late*. If the loop falls
more than ``resync_after`` behind (the machine was suspended, a debugger stopped it),
it resynchronises instead of racing to catch up.
"""

import bisect
import os
import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from telemanip.errors import ConfigurationError

#: Upper edges of the start-lag histogram's bins [ms]; one more bin holds everything above.
LAG_BINS_MS = (0.1, 0.25, 0.5, 1.0, 2.0, 5.0, 10.0)


@dataclass(frozen=True)
class LoopStats:
    """How the loop keeps time.

    Attributes:
        steps: control steps run since start.
        late_steps: steps that started more than one period after their due time.
        late_fraction: late_steps / steps.
        control_rate_hz: steps per wall-clock second over the last window [Hz].
        real_time_factor: simulated time over wall time over the last window.
        resyncs: times the loop gave up catching up.
        running: the thread is alive and not paused.
        lag_histogram: steps by start lag, bins of :data:`LAG_BINS_MS` (the last bin is open).
        max_lag_ms: largest start lag seen [ms].
    """

    steps: int
    late_steps: int
    late_fraction: float
    control_rate_hz: float
    real_time_factor: float
    resyncs: int
    running: bool
    lag_histogram: tuple[int, ...] = ()
    max_lag_ms: float = 0.0


class RealTimeRunner:
    """A background thread that calls ``step()`` every ``dt`` seconds of wall time.

    Args:
        step: one control period of the simulation.
        dt: control period [s].
        on_error: called with an exception raised by a step or a command; the loop pauses on step errors.
        resync_after: lag after which the loop resynchronises [s].
        window: length of the window for the rate statistics [s].

    Set :attr:`realtime_priority` before :meth:`start` to ask for real-time scheduling.
    """

    def __init__(
        self,
        step: Callable[[], None],
        dt: float,
        on_error: Callable[[BaseException], None] = lambda error: None,
        resync_after: float = 0.25,
        window: float = 1.0,
    ) -> None:
        if not (dt > 0.0):
            raise ConfigurationError(f"control period {dt!r} s must be positive")
        self._step = step
        self.dt = dt
        self._on_error = on_error
        self._resync_after = resync_after
        self._window = window
        self._commands: queue.SimpleQueue[Callable[[], None]] = queue.SimpleQueue()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.paused = False
        self.steps = 0
        self.late_steps = 0
        self.resyncs = 0
        self._rate = 0.0
        self._rtf = 0.0
        self._lag_histogram = [0] * (len(LAG_BINS_MS) + 1)
        self.realtime_priority = False
        self.priority_note = "control loop runs at normal priority"
        self._max_lag = 0.0

    def submit(self, command: Callable[[], None]) -> None:
        """Run ``command`` in the loop's thread before its next step (thread safe)."""
        self._commands.put(command)

    def drain(self) -> None:
        """Run the queued commands now (the loop does this every tick; tests call it directly)."""
        while True:
            try:
                command = self._commands.get_nowait()
            except queue.Empty:
                return
            try:
                command()
            except Exception as error:  # a bad command must not kill the loop
                self._on_error(error)

    def start(self) -> None:
        """Start the thread (once)."""
        if self._thread is not None:
            raise ConfigurationError("the real-time loop is already running")
        self._thread = threading.Thread(target=self._run, name="telemanip-control-loop", daemon=True)
        self._thread.start()

    def stop(self, timeout: float = 2.0) -> None:
        """Stop the thread and wait for it."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout)

    @property
    def alive(self) -> bool:
        """The thread is running."""
        return self._thread is not None and self._thread.is_alive()

    def stats(self) -> LoopStats:
        """The current statistics (thread safe enough: plain reads of numbers)."""
        steps = self.steps
        return LoopStats(
            steps=steps,
            late_steps=self.late_steps,
            late_fraction=self.late_steps / steps if steps else 0.0,
            control_rate_hz=self._rate,
            real_time_factor=self._rtf,
            resyncs=self.resyncs,
            running=self.alive and not self.paused,
            lag_histogram=tuple(self._lag_histogram),
            max_lag_ms=1e3 * self._max_lag,
        )

    def request_realtime_priority(self, priority: int = 10) -> str:
        """Ask the OS to schedule the calling thread first-in-first-out at ``priority`` (Linux).

        Granted to root or to users with an rtprio limit; otherwise the loop runs at
        normal priority. Returns a one-line account of what happened.
        """
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
            return f"control loop runs with real-time priority (SCHED_FIFO {priority})"
        except (AttributeError, PermissionError, OSError) as error:
            return f"control loop runs at normal priority (real-time scheduling refused: {error})"

    def _run(self) -> None:
        if self.realtime_priority:
            self.priority_note = self.request_realtime_priority()
        clock, dt = time.perf_counter, self.dt
        due = clock()
        window_start, window_steps = due, 0
        while not self._stop.is_set():
            self.drain()
            if self.paused:
                time.sleep(0.01)
                due = clock()
                window_start, window_steps = due, 0
                self._rate = self._rtf = 0.0
                continue
            now = clock()
            if now < due:
                time.sleep(due - now)
                now = clock()
            lag = now - due
            self._lag_histogram[bisect.bisect_left(LAG_BINS_MS, 1e3 * lag)] += 1
            self._max_lag = max(self._max_lag, lag)
            if lag > self._resync_after:
                self.resyncs += 1
                due = now
            elif lag > dt:
                self.late_steps += 1
            try:
                self._step()
            except Exception as error:
                self.paused = True
                self._on_error(error)
                continue
            self.steps += 1
            window_steps += 1
            due += dt
            elapsed = now - window_start
            if elapsed >= self._window:
                self._rate = window_steps / elapsed
                self._rtf = self._rate * dt
                window_start, window_steps = now, 0
