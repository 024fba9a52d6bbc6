"""A signed-distance grid of the anatomy, for distance queries inside the 1 kHz loop.

The signed distance of a point is its distance to the nearest tissue surface [m],
positive in the gas-filled space of the cavity and negative inside tissue (an organ or
beyond the abdominal wall). It is sampled once on a regular grid over the tip's
workspace and then interpolated trilinearly, together with its gradient (central
differences of the samples, interpolated the same way, so the direction out of the
tissue is continuous).

How the samples are computed: the exact distance to the triangles that bound the free
space (triangles hidden inside another tissue are left out, so the distance is right on
both sides of the boundary where organs interpenetrate), the nearest triangle found
among the ``candidates`` nearest triangle centroids of a k-d tree (exact near the
surface for meshes of even triangle size), and the sign from the tissues' exact inside
tests.
"""

import hashlib
import json
import os
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from telemanip.errors import ConfigurationError
from telemanip.model.anatomy import SPHERE_SUBDIVISIONS, Anatomy, build_anatomy
from telemanip.model.asset_files import ASSET_ROOT, is_source_checkout

#: The cached grid of the default anatomy (seed 0); ``python -m telemanip.model.distance_grid`` rebuilds it.
CACHE_PATH = ASSET_ROOT / "anatomy" / "distance_grid_seed0.npz"

#: Bound on how much the grid over-states the distance to tissue in the free space, within 12 mm
#: of a surface [m]. Measured: 0.12 mm at most over 4000 random free points against trimesh's
#: exact distance (2 mm spacing); the bound leaves a factor of two for points not sampled.
#: Under-statements (up to 0.86 mm, in the creases between organs) err on the safe side.
GRID_ERROR = 0.00025

#: The default grid: the master's workspace (insertion 45-160 mm within 25 deg of the trocar
#: axis) plus a margin, in the trocar frame [m], and its spacing [m].
WORKSPACE_LOW = np.array([-0.080, -0.080, 0.030])
WORKSPACE_HIGH = np.array([0.080, 0.080, 0.176])
GRID_SPACING = 0.002

#: Distance from tissue within which the samples are exact rather than a coarse estimate [m].
NARROW_BAND = 0.020


def closest_points_on_triangles(points: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Closest point of triangle (a, b, c) to each point, all arrays (n, 3) [m].

    The Voronoi-region case analysis of Ericson, *Real-Time Collision Detection* (2005),
    §5.1.5, vectorised: vertex regions, edge regions, then the face.
    """
    ab, ac, ap = b - a, c - a, points - a
    d1 = np.einsum("ij,ij->i", ab, ap)
    d2 = np.einsum("ij,ij->i", ac, ap)
    bp = points - b
    d3 = np.einsum("ij,ij->i", ab, bp)
    d4 = np.einsum("ij,ij->i", ac, bp)
    cp = points - c
    d5 = np.einsum("ij,ij->i", ab, cp)
    d6 = np.einsum("ij,ij->i", ac, cp)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        denominator = va + vb + vc
        v_face = vb / denominator
        w_face = vc / denominator
        result = a + v_face[:, None] * ab + w_face[:, None] * ac
        # edge bc
        w_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        mask = (va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0)
        result[mask] = (b + w_bc[:, None] * (c - b))[mask]
        # edge ac
        w_ac = d2 / (d2 - d6)
        mask = (vb <= 0) & (d2 >= 0) & (d6 <= 0)
        result[mask] = (a + w_ac[:, None] * ac)[mask]
        # edge ab
        v_ab = d1 / (d1 - d3)
        mask = (vc <= 0) & (d1 >= 0) & (d3 <= 0)
        result[mask] = (a + v_ab[:, None] * ab)[mask]
    # vertex regions last: they override the edge tests at the corners
    mask = (d6 >= 0) & (d5 <= d6)
    result[mask] = c[mask]
    mask = (d3 >= 0) & (d4 <= d3)
    result[mask] = b[mask]
    mask = (d1 <= 0) & (d2 <= 0)
    result[mask] = a[mask]
    return result


def unsigned_distance(anatomy: Anatomy, points: np.ndarray, candidates: int = 12) -> np.ndarray:
    """Distance of each point to the boundary of the free space [m] (:meth:`Anatomy.boundary_triangles`).

    Args:
        anatomy: the tissues.
        points: (n, 3) points, trocar frame [m].
        candidates: nearest triangle centroids examined per point.
    """
    triangles = anatomy.boundary_triangles()
    tree = cKDTree(triangles.mean(axis=1))
    points = np.asarray(points, float).reshape(-1, 3)
    best = np.empty(len(points))
    for start in range(0, len(points), 20000):
        chunk = points[start : start + 20000]
        _, index = tree.query(chunk, k=candidates)
        tri = triangles[index.ravel()]
        repeated = np.repeat(chunk, candidates, axis=0)
        closest = closest_points_on_triangles(repeated, tri[:, 0], tri[:, 1], tri[:, 2])
        distance = np.linalg.norm(repeated - closest, axis=1).reshape(len(chunk), candidates)
        best[start : start + 20000] = distance.min(axis=1)
    return best


@dataclass(frozen=True, eq=False)
class DistanceGrid:
    """Signed distance to tissue sampled on a regular grid (positive in the free space) [m].

    Attributes:
        origin: (3,) position of sample (0, 0, 0), trocar frame [m].
        spacing: distance between samples [m].
        values: (nx, ny, nz) signed distances [m].
        gradient: (nx, ny, nz, 3) central-difference gradient of ``values`` (unitless, |g| ~ 1);
            None on a grid used for values only.
        build_seconds: wall time the samples took [s].
    """

    origin: np.ndarray
    spacing: float
    values: np.ndarray
    gradient: np.ndarray | None
    build_seconds: float = 0.0

    @property
    def shape(self) -> tuple[int, int, int]:
        """Samples along x, y and z."""
        return self.values.shape

    @property
    def upper(self) -> np.ndarray:
        """(3,) position of the last sample [m]."""
        upper = self.__dict__.get("_upper_cache")
        if upper is None:  # computed once: the fixture asks twice a control step
            upper = self.origin + self.spacing * (np.array(self.shape) - 1)
            object.__setattr__(self, "_upper_cache", upper)
        return upper.copy()

    def node_positions(self) -> np.ndarray:
        """(nx * ny * nz, 3) sample positions, C order [m]."""
        return self._nodes(self.origin, self.spacing, self.shape)

    @classmethod
    def build(
        cls,
        anatomy: Anatomy,
        low: np.ndarray = WORKSPACE_LOW,
        high: np.ndarray = WORKSPACE_HIGH,
        spacing: float = GRID_SPACING,
    ) -> "DistanceGrid":
        """Sample the anatomy's signed distance between ``low`` and ``high`` (trocar frame) [m]."""
        low, high = np.asarray(low, float), np.asarray(high, float)
        if not (np.isfinite(spacing) and spacing > 0.0) or np.any(high <= low + 2 * spacing):
            raise ConfigurationError(f"grid from {low} to {high} m with spacing {spacing!r} m has no interior")
        start = time.perf_counter()
        shape = tuple(int(np.floor((high[k] - low[k]) / spacing + 1e-9)) + 1 for k in range(3))
        nodes = cls._nodes(low, spacing, shape)
        sign = np.where(anatomy.in_tissue(nodes), -1.0, 1.0)
        # narrow band: exact distances on a grid 4x coarser, then exact fine samples only where
        # the coarse estimate is within NARROW_BAND of a surface; elsewhere the coarse estimate
        # stands (it only has to say "far": the fixture acts a few millimetres from tissue)
        coarse_spacing = 4.0 * spacing
        coarse_shape = tuple(int(np.ceil((high[k] - low[k]) / coarse_spacing)) + 1 for k in range(3))
        coarse_nodes = cls._nodes(low, coarse_spacing, coarse_shape)
        coarse = cls(low.copy(), coarse_spacing, unsigned_distance(anatomy, coarse_nodes).reshape(coarse_shape), None)
        distance = coarse.sample_many(nodes)
        band = distance < NARROW_BAND
        distance[band] = unsigned_distance(anatomy, nodes[band])
        values = (sign * distance).reshape(shape)
        gradient = np.stack(np.gradient(values, spacing), axis=-1)
        return cls(low.copy(), float(spacing), values, gradient, time.perf_counter() - start)

    @staticmethod
    def _nodes(low: np.ndarray, spacing: float, shape: tuple[int, int, int]) -> np.ndarray:
        axes = [low[k] + spacing * np.arange(shape[k]) for k in range(3)]
        return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)

    def contains(self, p: np.ndarray) -> bool:
        """The point lies inside the sampled box."""
        if self.__dict__.get("_upper_cache") is None:
            self.upper  # noqa: B018 - fills the cache
        return bool((p >= self.origin).all() and (p <= self._upper_cache).all())

    def sample(self, p: np.ndarray) -> tuple[float, np.ndarray]:
        """Trilinear signed distance [m] and gradient at one point (clamped to the box).

        Written for one point at a time, as the control loop asks (a few microseconds):
        the eight corners of the cell hold distance and gradient side by side, and are
        blended axis by axis.
        """
        s = (np.asarray(p, float) - self.origin) / self.spacing
        nx, ny, nz = self.values.shape
        i = min(max(int(s[0]), 0), nx - 2)
        j = min(max(int(s[1]), 0), ny - 2)
        k = min(max(int(s[2]), 0), nz - 2)
        fx = min(max(s[0] - i, 0.0), 1.0)
        fy = min(max(s[1] - j, 0.0), 1.0)
        fz = min(max(s[2] - k, 0.0), 1.0)
        cell = self._packed[i : i + 2, j : j + 2, k : k + 2]
        plane = cell[0] + fx * (cell[1] - cell[0])
        line = plane[0] + fy * (plane[1] - plane[0])
        blended = line[0] + fz * (line[1] - line[0])
        return float(blended[0]), blended[1:]

    @property
    def _packed(self) -> np.ndarray:
        """(nx, ny, nz, 4): distance and gradient per sample, built on first use."""
        packed = self.__dict__.get("_packed_cache")
        if packed is None:
            packed = np.concatenate([self.values[..., None], self.gradient], axis=-1)
            object.__setattr__(self, "_packed_cache", packed)
        return packed

    def sample_many(self, points: np.ndarray) -> np.ndarray:
        """(n,) trilinear signed distances [m] for (n, 3) points (clamped to the box)."""
        s = (np.asarray(points, float).reshape(-1, 3) - self.origin) / self.spacing
        upper = np.array(self.values.shape) - 2
        base = np.clip(np.floor(s).astype(int), 0, upper)
        f = np.clip(s - base, 0.0, 1.0)
        result = np.zeros(len(s))
        for corner in range(8):
            offset = np.array([(corner >> 2) & 1, (corner >> 1) & 1, corner & 1])
            weight = np.prod(np.where(offset, f, 1.0 - f), axis=1)
            index = base + offset
            result += weight * self.values[index[:, 0], index[:, 1], index[:, 2]]
        return result


#: Version of the grid's arithmetic (this module's sampling, narrow band and candidate search, and
#: :func:`telemanip.model.anatomy.build_anatomy`'s shapes): bump it whenever either changes what a
#: grid holds, so a cache made by the old code is never taken for the new one.
GENERATOR_VERSION = 2

#: Nearest triangle centroids examined by the load-time check of a cached grid: far more than the
#: build's 12, so the check's distance is the exact one (a test compares it with a brute-force
#: search over every boundary triangle) and judges the cache, not the build's own shortcut.
CHECK_CANDIDATES = 256

#: Free-space samples a cached grid is checked at on load, and as many tissue samples.
CHECK_SAMPLES = 48

#: Distance from tissue within which a cached grid's samples are checked [m]: the region where
#: :data:`GRID_ERROR` is stated.
CHECK_BAND = 0.012


def grid_key(
    seed: int, low: np.ndarray = WORKSPACE_LOW, high: np.ndarray = WORKSPACE_HIGH, spacing: float = GRID_SPACING
) -> str:
    """The key of a grid: a hash of what made it, never of float results.

    The inputs are the anatomy's seed, the generator's version and constants, and the grid's
    box and spacing; they are the same decimal literals on every machine, so the key is too
    (a hash of the meshes' vertices was not: OpenBLAS picks its kernels by CPU and the last
    bits of the vertices differ from one x86-64 machine to another).
    """
    inputs = {
        "generator_version": GENERATOR_VERSION,
        "anatomy_seed": int(seed),
        "sphere_subdivisions": SPHERE_SUBDIVISIONS,
        "narrow_band_m": repr(float(NARROW_BAND)),
        "low_m": [repr(float(x)) for x in np.asarray(low, float)],
        "high_m": [repr(float(x)) for x in np.asarray(high, float)],
        "spacing_m": repr(float(spacing)),
    }
    return hashlib.sha256(json.dumps(inputs, sort_keys=True).encode()).hexdigest()


def grid_mismatch(grid: DistanceGrid, anatomy: Anatomy, samples: int = CHECK_SAMPLES) -> float:
    """Largest difference between the grid's samples and the exact distances of ``anatomy`` [m].

    Checked at ``samples`` nodes drawn (seed 0) from the free space within :data:`CHECK_BAND`
    of tissue, where :data:`GRID_ERROR` is stated, and at as many tissue nodes, whose sign must
    agree with the meshes' inside tests (inside tissue the build's nearest-triangle shortcut
    may be up to 0.9 mm off the exact depth, measured; the fixture only needs the sign there).
    A node on the wrong side gives ``inf``.
    """
    values = grid.values.ravel()
    rng = np.random.default_rng(0)
    free = np.flatnonzero((values > 0.0) & (values < CHECK_BAND))
    tissue = np.flatnonzero((values < 0.0) & (values > -CHECK_BAND))
    if len(free) == 0 or len(tissue) == 0:
        return float("inf")
    free = rng.choice(free, min(samples, len(free)), replace=False)
    tissue = rng.choice(tissue, min(samples, len(tissue)), replace=False)
    nodes = grid.node_positions()
    if not anatomy.in_tissue(nodes[tissue]).all() or anatomy.in_tissue(nodes[free]).any():
        return float("inf")
    exact = unsigned_distance(anatomy, nodes[free], candidates=CHECK_CANDIDATES)
    return float(np.abs(values[free] - exact).max())


def user_cache_dir() -> Path:
    """Where rebuilt grids are kept: ``$TELEMANIP_CACHE_DIR``, else ``$XDG_CACHE_HOME/telemanip``,
    else ``~/.cache/telemanip`` (never inside the installed package)."""
    if os.environ.get("TELEMANIP_CACHE_DIR"):
        return Path(os.environ["TELEMANIP_CACHE_DIR"]).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base).expanduser() / "telemanip"


def user_cache_path(seed: int) -> Path:
    """The user-cache file of the default grid of the anatomy of ``seed``."""
    return user_cache_dir() / f"distance_grid_seed{int(seed)}_{grid_key(seed)[:16]}.npz"


def save_grid(grid: DistanceGrid, key: str, path: Path = CACHE_PATH) -> None:
    """Write the grid's samples (float32) and key; the gradient is recomputed on load."""
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(
        path,
        key=np.array(key),
        origin=grid.origin,
        spacing=np.array(grid.spacing),
        values=grid.values.astype(np.float32),
    )


def _read_grid(path: Path, key: str) -> DistanceGrid | None:
    """The grid stored at ``path`` if its key is ``key``, else None."""
    start = time.perf_counter()
    with np.load(path) as stored:
        if str(stored["key"]) != key:
            return None
        values = stored["values"].astype(np.float64)
        spacing = float(stored["spacing"])
        origin = stored["origin"].copy()
    gradient = np.stack(np.gradient(values, spacing), axis=-1)
    return DistanceGrid(origin, spacing, values, gradient, time.perf_counter() - start)


def _say_on_stderr(line: str) -> None:
    print(f"telemanip: {line}", file=sys.stderr, flush=True)


def load_grid(anatomy: Anatomy, path: Path = CACHE_PATH, say: Callable[[str], None] = _say_on_stderr) -> DistanceGrid:
    """The grid of ``anatomy``: from a cache made by the same inputs and checked against the meshes.

    The caches looked at are ``path`` (shipped with the package, seed 0) and the user's cache
    folder (:func:`user_cache_dir`). A cache is taken only when its key (:func:`grid_key`) is
    this anatomy's and its narrow-band samples match the meshes within :data:`GRID_ERROR`
    (:func:`grid_mismatch`); otherwise the grid is built now (about 5 s) and written to the
    user's cache folder, and ``say`` is told why.

    Args:
        anatomy: the tissues (from :func:`build_anatomy`, whose seed keys the cache).
        path: the shipped cache file.
        say: receives one line per cache refused or written.
    """
    key = grid_key(anatomy.seed)
    for candidate in (path, user_cache_path(anatomy.seed)):
        if not candidate.exists():
            continue
        grid = _read_grid(candidate, key)
        if grid is None:
            continue
        start = time.perf_counter()
        mismatch = grid_mismatch(grid, anatomy)
        if mismatch <= GRID_ERROR:
            return DistanceGrid(
                grid.origin, grid.spacing, grid.values, grid.gradient, grid.build_seconds + time.perf_counter() - start
            )
        why = (
            "has samples on the wrong side of the tissue"
            if mismatch == float("inf")
            else f"is {1e3 * mismatch:.3f} mm off the anatomy's meshes (allowed {1e3 * GRID_ERROR:.2f} mm)"
        )
        say(f"the cached distance grid {candidate.name} {why}: rebuilding it")
    grid = DistanceGrid.build(anatomy)
    target = user_cache_path(anatomy.seed)
    try:
        save_grid(grid, key, target)
        say(f"built the distance grid of anatomy seed {anatomy.seed} in {grid.build_seconds:.1f} s; cached in {target}")
    except OSError as error:
        say(
            f"built the distance grid of anatomy seed {anatomy.seed} in {grid.build_seconds:.1f} s; "
            f"could not cache it ({error})"
        )
    return grid


def default_grid() -> DistanceGrid:
    """The grid of the default anatomy (seed 0), from the cache shipped with the package."""
    return load_grid(build_anatomy(0))


if __name__ == "__main__":
    anatomy = build_anatomy(0)
    grid = DistanceGrid.build(anatomy)
    # the shipped cache is rewritten only in a checkout; an installed package is never written to
    target = CACHE_PATH if is_source_checkout(ASSET_ROOT) else user_cache_path(0)
    save_grid(grid, grid_key(anatomy.seed), target)
    print(f"wrote {target}: {grid.shape} samples, {grid.spacing * 1e3:g} mm apart, built in {grid.build_seconds:.1f} s")
