"""Floats as json.dumps writes them, with and without the fast encoder."""

import json
import math

import numpy as np
import pytest

from telemanip.loop import json_numbers as module
from telemanip.loop.json_numbers import json_numbers

EDGES = [
    0.0,
    -0.0,
    1e-4,
    -1e-4,
    9.999999999999999e-05,
    1e16,
    9999999999999998.0,
    1e-5,
    1e22,
    5e-324,
    1.7976931348623157e308,
]
EDGES += [0.1, 0.30000000000000004, 100.0, 1e15, -2.3730447607361124e-06, math.nan, math.inf, -math.inf]


@pytest.mark.parametrize("fast", [True, False])
def test_numbers_are_json_dumps_text_in_every_magnitude(fast):
    rng = np.random.default_rng(3)
    values = rng.standard_normal(20_001) * 10.0 ** rng.uniform(-30, 30, 20_001)
    values = np.concatenate([values, EDGES]).reshape(-1, 7)  # any shape, read in C order
    expected = [json.dumps(v).encode() for v in values.ravel().tolist()]
    assert json_numbers(values, fast=fast) == expected


def test_the_fast_encoder_is_in_use_here():
    """msgspec comes with viser: the fast path above was the one tested, not only the fallback."""
    assert module._fast_encode is not None
