"""Forbidden regions (a virtual fixture): the tip target is kept a set distance from tissue.

Before the trocar IK, a tip target closer than ``margin`` to a tissue surface (or inside
tissue) is pushed out along the signed-distance gradient,

    p <- p + (margin - d(p)) * g(p) / |g(p)|,

repeated until the grid's distance reaches the margin (one step on a flat surface, two
or three near curved ones). ``d`` and ``g`` are the trilinear interpolants of the
anatomy's signed-distance grid (:class:`telemanip.model.distance_grid.DistanceGrid`),
so the pushed target moves continuously with the requested one: the gradient is
interpolated rather than differenced per cell, and a target that slides along a
surface slides along the margin without jumps. Targets in the free space, farther
than the margin, pass unchanged at the cost of one grid query.

Guarantee, with its stated error: the exact distance from the returned point to the
tissue meshes is at least ``margin - GRID_ERROR`` (``GRID_ERROR`` is measured for the
default grid in :mod:`telemanip.model.distance_grid`). Outside the grid's box the
fixture does nothing; the master's own depth and cone limits keep the tip inside it.
"""

from typing import NamedTuple

import numpy as np

from telemanip.errors import ConfigurationError
from telemanip.model.distance_grid import DistanceGrid

#: Default distance kept from tissue [m].
DEFAULT_MARGIN = 0.005


class FixtureResult(NamedTuple):
    """One query of the fixture.

    Attributes:
        point: the target to use, trocar frame [m].
        acted: the target was moved.
        distance: grid signed distance of the *requested* target to tissue [m] (negative inside).
        normal: unit direction out of the tissue at the returned point (zeros where the fixture did not act).
    """

    point: np.ndarray
    acted: bool
    distance: float
    normal: np.ndarray


class VirtualFixture:
    """Keeps tip targets ``margin`` away from the anatomy.

    Args:
        grid: the anatomy's signed-distance grid (trocar frame).
        margin: distance to keep from tissue [m].
        iterations: most projection steps per query.
        tolerance: accepted shortfall below the margin in the grid's own distance [m].
    """

    def __init__(
        self, grid: DistanceGrid, margin: float = DEFAULT_MARGIN, iterations: int = 8, tolerance: float = 1e-6
    ) -> None:
        if not (np.isfinite(margin) and 0.0 <= margin <= 0.03):
            raise ConfigurationError(f"fixture margin {margin!r} m must lie in [0, 0.03]")
        if iterations < 1:
            raise ConfigurationError(f"fixture iterations {iterations!r} must be >= 1")
        self.grid = grid
        self.margin = float(margin)
        self.iterations = int(iterations)
        self.tolerance = float(tolerance)
        self.enabled = True

    def distance(self, p: np.ndarray) -> float:
        """Grid signed distance of ``p`` to tissue [m] (positive in the free space)."""
        return self.grid.sample(p)[0]

    def project(self, p: np.ndarray) -> FixtureResult:
        """The nearest admissible target to ``p`` (trocar frame [m])."""
        p = np.asarray(p, float)
        grid = self.grid
        if not self.enabled or not grid.contains(p):
            return FixtureResult(p.copy(), False, np.inf, np.zeros(3))
        d, g = grid.sample(p)
        first = d
        if d >= self.margin - self.tolerance:
            return FixtureResult(p.copy(), False, first, np.zeros(3))
        q = p.copy()
        normal = np.zeros(3)
        for _ in range(self.iterations):
            norm = float(np.sqrt(g @ g))
            if norm < 1e-6:  # on a ridge of the distance field inside tissue: no direction out
                break
            normal = g / norm
            q = q + (self.margin - d) * normal
            d, g = grid.sample(q)
            if d >= self.margin - self.tolerance:
                break
        return FixtureResult(q, True, first, normal)
