"""A two-input fuzzy system tabulated on a grid and read back by bilinear interpolation.

Mamdani inference with COG over a discretised universe costs about a hundred
microseconds per batch (see ``fuzzy.py``); a control loop at 1 kHz cannot afford
it. The control surface of a two-input system is a fixed function u(x, y), so we
evaluate it once on a grid and interpolate: about 10 microseconds for six joints,
and within the interpolation error of the exact inference (tested).
"""

from collections.abc import Callable

import numpy as np

from telemanip.errors import ConfigurationError


class LookupSurface:
    """u(x, y) tabulated on a regular grid; inputs outside the grid are clamped to its edge.

    Args:
        system: the exact two-input system, called with two equal-shape arrays.
        x_range: (low, high) of the first input.
        y_range: (low, high) of the second input.
        points: grid points per axis.
    """

    def __init__(
        self,
        system: Callable[[np.ndarray, np.ndarray], np.ndarray],
        x_range: tuple[float, float],
        y_range: tuple[float, float],
        points: int = 81,
    ) -> None:
        if points < 2:
            raise ConfigurationError(f"a lookup surface needs at least 2 points per axis, got {points!r}")
        self.x = np.linspace(*x_range, points)
        self.y = np.linspace(*y_range, points)
        # one row of the grid per call: a Mamdani batch holds rules x universe values per point,
        # so the whole grid at once would need gigabytes
        self.table = np.array([np.asarray(system(np.full(points, x), self.y), float) for x in self.x])
        self._low = np.array([self.x[0], self.y[0]])
        self._step = np.array([self.x[1] - self.x[0], self.y[1] - self.y[0]])
        self._points = points

    def __call__(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Interpolated u for arrays of x and y of one shape."""
        n = self._points - 1
        fx = np.clip((np.asarray(x, float) - self._low[0]) / self._step[0], 0.0, n)
        fy = np.clip((np.asarray(y, float) - self._low[1]) / self._step[1], 0.0, n)
        i = np.minimum(fx.astype(int), n - 1)
        j = np.minimum(fy.astype(int), n - 1)
        a = fx - i
        b = fy - j
        t = self.table
        return (1 - a) * ((1 - b) * t[i, j] + b * t[i, j + 1]) + a * ((1 - b) * t[i + 1, j] + b * t[i + 1, j + 1])
