"""Polling for a condition that another process or thread brings about, and a step rate measured the same way.

Every wait's bound is a margin over what the wait was measured to take: with ``TELEMANIP_WAIT_LOG=FILE``
set, each :func:`wait_until` appends a line to FILE (where it was called, how long it waited, its bound
[s]); ``python tests/waiting.py FILE`` prints the slowest wait of each call site beside its bound.
The bounds the tests use are named here and in ``tests/browser_support.py``, with those measurements.
"""

import json
import os
import sys
import time
import traceback

#: What a loopback API message or an engine's answer to a query waits for, at most [s]: the slowest
#: such wait 0.03 s in three contended suite runs (two workers, a browser test beside; 2026-12-25,
#: ``python tests/waiting.py``); Zenoh's one-way latency is 0.2 ms and queries are answered every 10 ms.
#: 2 s is 60x the slowest seen (CI's machine ran the suite 2x slower than this one).
API_ANSWER_S = 2.0

#: What a real-time engine in another process takes to do what a test asked (a law switch, a few hundred
#: steps, a move's first millimetres) [s]: the slowest 0.47 s in the same three runs; 15 s is 30x that.
ENGINE_ANSWER_S = 15.0


def wait_until(condition, timeout=ENGINE_ANSWER_S, period=0.02):
    """True as soon as ``condition()`` holds, False after ``timeout`` [s]."""
    started = time.monotonic()
    deadline = started + timeout
    held = False
    while time.monotonic() < deadline:
        if condition():
            held = True
            break
        time.sleep(period)
    _note(time.monotonic() - started, timeout, held)
    return held


def log_page_waits(locator_class) -> None:
    """With the wait log on, note Playwright's waits on a page element too (``Locator.wait_for``, its bound in ms)."""
    if not os.environ.get("TELEMANIP_WAIT_LOG") or getattr(locator_class, "_waits_logged", False):
        return
    wait_for = locator_class.wait_for

    def logged(self, *args, timeout=None, **kwargs):
        started = time.monotonic()
        try:
            result = wait_for(self, *args, timeout=timeout, **kwargs)
        except Exception:
            _note(time.monotonic() - started, (timeout or 30_000) / 1e3, False)
            raise
        _note(time.monotonic() - started, (timeout or 30_000) / 1e3, True)
        return result

    locator_class.wait_for = logged
    locator_class._waits_logged = True


def _note(waited: float, timeout: float, held: bool) -> None:
    log = os.environ.get("TELEMANIP_WAIT_LOG")
    if not log:
        return
    frames = [f for f in traceback.extract_stack()[:-2] if os.path.basename(f.filename) not in ("waiting.py",)]
    caller = next((f for f in reversed(frames) if os.path.basename(f.filename).startswith("test_")), frames[-1])
    site = f"{os.path.relpath(caller.filename)}:{caller.lineno}"
    with open(log, "a") as stream:
        stream.write(json.dumps({"site": site, "waited_s": waited, "timeout_s": timeout, "held": held}) + "\n")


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


def report(path: str) -> None:
    """The slowest wait of each call site in a wait log, beside its bound, slowest share first."""
    sites: dict[str, dict] = {}
    with open(path) as stream:
        for line in stream:
            row = json.loads(line)
            site = sites.setdefault(row["site"], {"waited_s": 0.0, "timeout_s": row["timeout_s"], "n": 0, "missed": 0})
            site["waited_s"] = max(site["waited_s"], row["waited_s"])
            site["n"] += 1
            site["missed"] += not row["held"]
    for name, site in sorted(sites.items(), key=lambda kv: -kv[1]["waited_s"] / kv[1]["timeout_s"]):
        share = site["waited_s"] / site["timeout_s"]
        print(
            f"{site['waited_s']:8.2f} s of {site['timeout_s']:7.1f} s ({100 * share:5.1f} %), {site['n']:4d} waits, "
            f"{site['missed']} missed  {name}"
        )


if __name__ == "__main__":
    report(sys.argv[1])
