"""The viewer's display loop: each state the engine publishes drawn, the engine watched, the heap kept small.

It runs in its own thread beside viser's (:meth:`TelemanipApp.start`): a failure in a frame is logged
and printed on the server's console, and the loop goes on (the display never takes the engine down).
"""

import gc
import threading
import time
import traceback

from telemanip_app.heap import release_free_heap

#: Display update rate [Hz]; plots, trail and event log every third frame.
DISPLAY_HZ = 30.0

#: GIL switch interval while the app runs [s] (see :meth:`TelemanipApp.start`).
SWITCH_INTERVAL_S = 2e-4

#: How often the display loop hands freed heap back to the OS [s] (see :mod:`telemanip_app.heap`).
HEAP_TRIM_PERIOD_S = 10.0

#: Display frames between chart updates (about 6 Hz: the display draws each engine state, 36 a
#: second). Every update redraws all five charts in every page; with the realistic loop's noisy
#: signals a software-rendered page spent its whole main thread on them at 12 Hz (2-3 frames/s,
#: 0.5 s to answer a click).
PLOT_EVERY_FRAMES = 6

#: The charts wait while a drag on the picture is held and this long after it ends [s]. Why (issue 40):
#: with two software-rendered pages in the scope view, the charts' updates (five charts, 30 updates a
#: second) took most of each page's frame: 200-450 ms a frame even at a sixteenth of the pixels, 120-200
#: ms at a quarter without them (tools/bench_scope_drag.py, docs/app.md); the drag went through in
#: 1.4 s (p50) with them and 1.0 s without, and the picture followed the release in 0.7 s and 0.4 s.
#: The charts catch up with the whole window after it.
PLOTS_QUIET_AFTER_DRAG_S = 1.0


def drag_held(app) -> bool:
    """A page holds a drag on the endoscope picture (pan, zoom, roll or an instrument)."""
    return app.steering.dragging


def run_display_loop(app, stop: threading.Event) -> None:
    """Draw each new state as it arrives from a remote engine (or at DISPLAY_HZ from a local one), until ``stop``.

    Args:
        app: the app (its session, its supervisor, ``draw`` and ``log``).
        stop: set to end the loop.
    """
    period = 1.0 / DISPLAY_HZ
    wait_for_state = getattr(app.session, "wait_for_state", None)
    frame = 0
    next_trim = time.monotonic() + HEAP_TRIM_PERIOD_S
    plots_after = 0.0  # [s, monotonic]: no chart updates before (a drag was held until shortly before)
    while not stop.is_set():
        if app.client_left:
            # A closed page's websocket connection, its zlib streams and its panel sit in
            # reference cycles: freed only at a full collection, which may come much later,
            # after new pages have allocated around them. Collect them now, then trim.
            app.client_left = False
            gc.collect()
            release_free_heap()
        if time.monotonic() > next_trim:
            release_free_heap()
            next_trim += HEAP_TRIM_PERIOD_S
        if wait_for_state is not None:
            wait_for_state(2.0 * period)
        else:
            stop.wait(period)
        try:
            app.supervisor.check()
            if drag_held(app):
                plots_after = time.monotonic() + PLOTS_QUIET_AFTER_DRAG_S
            plots = frame % PLOT_EVERY_FRAMES == 0 and time.monotonic() >= plots_after
            app.draw(slow=frame % 3 == 0, plots=plots)
        except Exception as error:  # noqa: BLE001 - the display must never take the control loop down
            app.log("warning", "display", f"{type(error).__name__}: {error}")
            traceback.print_exc()  # where, on the server's console (the page's event line names no file)
        frame += 1
