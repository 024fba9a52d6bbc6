"""One assertion for "a batched trial equals its single run in every metric"."""

import numpy as np

from telemanip.sim.metrics import RunMetrics

#: Fields that measure the computer, not the run.
TIMING_FIELDS = ("wall_time_s", "real_time_factor")


def assert_same_metrics(batched: RunMetrics, single: RunMetrics, rtol: float = 1e-9, label: str = "") -> None:
    """Every metric but the timing fields agrees to ``rtol`` (relative; exact where the single one is 0)."""
    for name, value in single.to_dict().items():
        if name in TIMING_FIELDS:
            continue
        np.testing.assert_allclose(getattr(batched, name), value, rtol=rtol, atol=0.0, err_msg=f"{label} metric {name}")
