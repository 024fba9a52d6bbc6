"""Polling for a condition that another process or thread brings about, and a step rate measured the same way."""

import time


def wait_until(condition, timeout=15.0, period=0.02):
    """True as soon as ``condition()`` holds, False after ``timeout`` [s]."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(period)
    return False


def keeps_stepping(steps, count=1000, timeout=30.0):
    """True as soon as ``steps()`` has grown by ``count``, False after ``timeout`` [s].

    Liveness, not speed: a real-time engine makes 1000 steps in 1 s, and even at a tenth of
    real time on a loaded 2-core machine it gets there in 10 s; only an engine that stopped or
    stalled (under 33 steps/s) misses 30 s. The speed itself is measured by the benchmarks
    (tools/bench_app.py prints the achieved control rate and the late steps).
    """
    start = steps()
    return wait_until(lambda: steps() >= start + count, timeout)


def best_step_rate(steps, threshold, windows=3, seconds=1.5):
    """The best rate of ``steps()`` over up to ``windows`` windows of ``seconds`` [steps/s].

    Stops at the first window above ``threshold``. A stopped or slowed engine is slow in every
    window; a 2-core machine running the browser, the server, the engine and pytest can hold a
    real-time loop back by a few hundred ms in one window (measured once: 874 steps/s over 1.5 s),
    and a stall over 0.25 s is resynchronised, not caught up.
    """
    best = 0.0
    for _ in range(windows):
        before, t0 = steps(), time.monotonic()
        time.sleep(seconds)
        best = max(best, (steps() - before) / (time.monotonic() - t0))
        if best > threshold:
            break
    return best
