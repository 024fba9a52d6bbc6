"""Polling for a condition that another process or thread brings about."""

import time


def wait_until(condition, timeout=15.0, period=0.02):
    """True as soon as ``condition()`` holds, False after ``timeout`` [s]."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(period)
    return False
