"""Floats as ``json.dumps`` spells them, many at once.

``json.dumps`` writes a finite float as its ``repr`` (the shortest text that reads back as the
same double) and the others as ``NaN``, ``Infinity`` and ``-Infinity``. ``repr`` costs about
1 us a float on this machine, and a session log has 65 a row: 4 s for a 10-minute session.
msgspec's JSON encoder (installed with viser) finds the same shortest digits 20 times faster,
and between 1e-4 and 1e16 in magnitude it spells them as ``repr`` does (checked on 2 million
random floats, and by ``tests/loop/test_json_numbers.py`` against ``json.dumps``); outside
that range (exponent notation) and for non-finite numbers :func:`json_numbers` uses ``repr``
itself. Without msgspec every number goes through ``repr``: the text is the same either way.
"""

import json
import math

import numpy as np

try:
    from msgspec.json import encode as _fast_encode
except ImportError:  # only slower: the text is the same
    _fast_encode = None

#: Magnitudes in which the fast encoder's text is ``repr``'s: [low, high).
FAST_RANGE = (1e-4, 1e16)


def json_number(value: float) -> bytes:
    """One float as ``json.dumps`` writes it (ASCII)."""
    if math.isfinite(value):
        return repr(value).encode()
    return b"NaN" if value != value else (b"Infinity" if value > 0 else b"-Infinity")


def json_numbers(values: np.ndarray, fast: bool = True) -> list[bytes]:
    """Every number of ``values`` (in C order) as ``json.dumps`` writes it (ASCII).

    Args:
        values: floats, any shape.
        fast: use msgspec where its text is the same (False: ``repr`` for every number).
    """
    flat = np.asarray(values, float).ravel()
    numbers = flat.tolist()
    if _fast_encode is None or not fast:
        return [json_number(v) for v in numbers]
    texts = _fast_encode(numbers)[1:-1].split(b",") if numbers else []
    magnitude = np.abs(flat)
    # zero is spelled alike; NaN fails both comparisons and so goes to repr with the infinities
    other = ~((magnitude >= FAST_RANGE[0]) & (magnitude < FAST_RANGE[1])) & (flat != 0.0)
    for i in np.flatnonzero(other).tolist():
        texts[i] = json_number(numbers[i])
    return texts


def _fast_encoder_agrees() -> bool:
    """The fast encoder spells a few plain numbers as ``json.dumps`` does (a later msgspec might not)."""
    probe = [0.1, -2.5, 1e-4, 123456.789, 9999999999999998.0, 0.0, -0.0, 1.0, 0.30000000000000004]
    return json_numbers(np.array(probe)) == [json.dumps(v).encode() for v in probe]


if _fast_encode is not None and not _fast_encoder_agrees():
    _fast_encode = None
