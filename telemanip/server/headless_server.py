"""``telemanip serve --headless``: the engine and its API without the browser app.

The session runs in this process as it runs in the app's engine process (:func:`start_engine`:
real-time priority where granted, the GIL's switch interval, the frozen heap), and programs
drive it over the API. A status line every :data:`STATUS_PERIOD_S` says how the loop keeps time
and who holds control.
"""

import signal
import threading
import time
from collections.abc import Callable

from telemanip.errors import ConfigurationError
from telemanip.server.engine_process import EngineSettings, start_engine

#: Seconds between two status lines [s].
STATUS_PERIOD_S = 30.0


def serve_headless(
    settings: EngineSettings,
    say: Callable[[str], None] = lambda line: print(line, flush=True),
    stop: threading.Event | None = None,
) -> int:
    """Run the engine and its API until Ctrl-C or SIGTERM (or ``stop`` is set); returns the exit status.

    Args:
        settings: the engine's settings, ``api_endpoint`` among them.
        say: where the lines go.
        stop: set it to stop (tests); signals set it too when called from the main thread.
    """
    if settings.api_endpoint is None:
        raise ConfigurationError("a headless engine needs an API endpoint: nothing else could drive it")
    stop = stop or threading.Event()
    signalled: list[int] = []  # a handler only appends: Event.set() there could deadlock with the wait it interrupts
    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, lambda number, frame: signalled.append(number))
    session, api, note = start_engine(settings)
    if api is None:
        session.stop()
        say(f"telemanip: error: {note}")
        return 2
    say(f"telemanip: engine running headless, {session.controller_name}; {note} (Ctrl-C stops)")
    say(f"telemanip: {session.runner.priority_note}")

    def status() -> str:
        stats = session.runner.stats()
        holder = session.control.holder
        return (
            f"telemanip: t = {session.simulation.plant.t:.0f} s, {stats.control_rate_hz:.0f} Hz, "
            f"{100 * stats.late_fraction:.2f} % of steps late, {stats.resyncs} resyncs; "
            f"control: {holder.name if holder else 'free'}"
        )

    try:
        next_status = time.monotonic() + STATUS_PERIOD_S
        while not signalled and not stop.is_set():
            time.sleep(0.1)
            if time.monotonic() >= next_status:
                next_status += STATUS_PERIOD_S
                say(status())
    finally:
        say(status())
        api.stop()
        session.stop()
        say("telemanip: stopped")
    return 0
