"""The procedural abdomen: reproducible, closed, in the right place, and its distance grid."""

import numpy as np
import pytest
import trimesh

from telemanip.errors import ConfigurationError
from telemanip.model import distance_grid
from telemanip.model.anatomy import build_anatomy
from telemanip.model.distance_grid import (
    CACHE_PATH,
    CHECK_CANDIDATES,
    GRID_ERROR,
    DistanceGrid,
    closest_points_on_triangles,
    default_grid,
    grid_key,
    grid_mismatch,
    load_grid,
    save_grid,
    unsigned_distance,
)

#: A grid cached on one x86-64 machine against one rebuilt on another [m]: the meshes' vertices
#: differ in their last bits between CPUs (OpenBLAS picks its kernels by CPU), so the distances do
#: by ~1e-17 m, and rounded to the cache's float32 two such doubles land at most one float32 step
#: apart: one ulp at the largest distance in the box (0.2 m: 1.5e-8 m). A node whose coarse
#: estimate sat within that of the narrow band's edge could switch arithmetic and fail this; none
#: did on the machines tried (0 of 485 514 samples differed by anything).
CROSS_MACHINE = float(np.spacing(np.float32(0.2)))


@pytest.fixture(scope="module")
def anatomy():
    return build_anatomy(0)


def test_same_seed_same_meshes_and_another_seed_differs(anatomy):
    again = build_anatomy(0)
    other = build_anatomy(1)
    assert [t.name for t in again.tissues] == [t.name for t in anatomy.tissues]
    for a, b, c in zip(anatomy.tissues, again.tissues, other.tissues, strict=True):
        assert np.array_equal(a.mesh.vertices, b.mesh.vertices)
        assert np.array_equal(a.mesh.faces, b.mesh.faces)
        assert np.array_equal(a.mesh.visual.vertex_colors, b.mesh.visual.vertex_colors)
        assert not np.allclose(a.mesh.vertices, c.mesh.vertices)


def test_every_tissue_is_closed_and_consistently_wound(anatomy):
    names = {t.name for t in anatomy.tissues}
    assert {"abdominal_wall", "liver", "gallbladder", "stomach"} <= names
    assert sum(name.startswith("bowel_") for name in names) >= 3
    for tissue in anatomy.tissues:
        mesh = tissue.mesh
        assert mesh.is_watertight, tissue.name
        assert mesh.is_winding_consistent, tissue.name
        # organs face outwards (positive volume), the wall faces into the cavity
        assert (mesh.volume < 0.0) == tissue.cavity, tissue.name


def test_inside_tests_agree_with_the_meshes(anatomy):
    """The closed-form inside test of each surface against trimesh's ray-parity test of its mesh."""
    rng = np.random.default_rng(3)
    for tissue in anatomy.tissues:
        low, high = tissue.mesh.bounds
        points = rng.uniform(low, high, (300, 3))
        closed = tissue.mesh.copy()
        if tissue.cavity:
            closed.invert()
        # stay clear of the surface, where the tessellation and the surface differ by < 0.2 mm
        _, distance, _ = trimesh.proximity.closest_point(closed, points)
        points = points[distance > 0.5e-3]
        assert np.array_equal(tissue.contains(points), closed.contains(points)), tissue.name


def test_the_cavity_lies_under_the_port_with_room_for_the_scope(anatomy):
    # the incision is above the cavity's roof, the home target inside the gas space
    assert anatomy.in_tissue(np.array([[0.0, 0.0, 0.005]]))[0]
    assert not anatomy.in_tissue(np.array([[0.0, 0.0, 0.10], [0.0, 0.0, 0.045]])).any()
    _, distance, _ = trimesh.proximity.closest_point(anatomy.combined_mesh(), np.array([[0.0, 0.0, 0.10]]))
    assert distance[0] > 0.02


def test_bad_seed_is_refused():
    with pytest.raises(ConfigurationError, match="-1"):
        build_anatomy(-1)


def test_closest_point_on_triangle_against_a_dense_sampling():
    rng = np.random.default_rng(0)
    a, b, c = rng.normal(size=(3, 200, 3))
    points = 2.0 * rng.normal(size=(200, 3))
    closest = closest_points_on_triangles(points, a, b, c)
    u, v = np.meshgrid(np.linspace(0, 1, 201), np.linspace(0, 1, 201))
    keep = (u + v) <= 1.0
    u, v = u[keep], v[keep]
    for i in range(0, 200, 10):
        samples = a[i] + u[:, None] * (b[i] - a[i]) + v[:, None] * (c[i] - a[i])
        dense = np.linalg.norm(samples - points[i], axis=1).min()
        exact = np.linalg.norm(closest[i] - points[i])
        assert exact <= dense + 1e-12
        assert dense - exact < 0.02 * max(1.0, np.linalg.norm(b[i] - a[i]))  # the grid's resolution


@pytest.fixture(scope="module")
def rebuilt(anatomy):
    return DistanceGrid.build(anatomy)


@pytest.fixture
def user_cache(tmp_path, monkeypatch):
    """An empty user cache folder, so no test reads or writes the real one."""
    folder = tmp_path / "user-cache"
    monkeypatch.setenv("TELEMANIP_CACHE_DIR", str(folder))
    return folder


def test_the_grid_key_is_made_of_the_generators_inputs(monkeypatch):
    with np.load(CACHE_PATH) as stored:
        shipped_key = str(stored["key"])
    assert shipped_key == grid_key(0)  # the shipped cache is of these inputs
    assert grid_key(1) != grid_key(0)
    assert grid_key(0, spacing=0.003) != grid_key(0)
    assert grid_key(0, high=distance_grid.WORKSPACE_HIGH + 0.01) != grid_key(0)
    monkeypatch.setattr(distance_grid, "GENERATOR_VERSION", distance_grid.GENERATOR_VERSION + 1)
    assert grid_key(0) != grid_key(1) and shipped_key != grid_key(0)


def test_the_shipped_cache_is_taken_without_a_word(anatomy, user_cache):
    said = []
    grid = load_grid(anatomy, say=said.append)
    assert said == []
    with np.load(CACHE_PATH) as stored:
        assert np.array_equal(grid.values, stored["values"].astype(np.float64))
    assert not user_cache.exists()  # nothing was rebuilt or written


def test_cached_grid_is_what_a_rebuild_gives(anatomy, rebuilt):
    grid = default_grid()
    assert rebuilt.shape == grid.shape
    np.testing.assert_allclose(rebuilt.values.astype(np.float32), grid.values, rtol=0.0, atol=CROSS_MACHINE)
    assert grid_mismatch(rebuilt, anatomy) <= GRID_ERROR


def test_a_cache_whose_samples_no_longer_match_the_meshes_is_rebuilt_not_used(
    anatomy, rebuilt, tmp_path, user_cache, monkeypatch
):
    """A cache with the right key but free-space samples 0.5 mm off (meshes changed, version not bumped)."""
    shipped = default_grid()
    stale = DistanceGrid(shipped.origin, shipped.spacing, shipped.values + 0.0005 * (shipped.values > 0), None)
    stale_path = tmp_path / "stale.npz"
    save_grid(stale, grid_key(anatomy.seed), stale_path)
    builds = []

    def counted_build(_cls, *args, **kwargs):
        builds.append(args)
        return rebuilt

    monkeypatch.setattr(DistanceGrid, "build", classmethod(counted_build))
    said = []
    grid = load_grid(anatomy, stale_path, say=said.append)
    assert len(builds) == 1
    assert grid is rebuilt
    assert "0.500 mm off" in said[0] and "rebuilding" in said[0]
    assert "cached in" in said[1] and list(user_cache.glob("distance_grid_seed0_*.npz"))
    # the next start refuses the stale file again but takes the user cache: no second build
    said.clear()
    again = load_grid(anatomy, stale_path, say=said.append)
    assert len(builds) == 1 and len(said) == 1 and "rebuilding" in said[0]
    np.testing.assert_array_equal(again.values, rebuilt.values.astype(np.float32))


def test_a_grid_of_other_meshes_fails_the_check(anatomy):
    assert grid_mismatch(default_grid(), build_anatomy(1)) > GRID_ERROR


def test_the_checks_distance_is_the_exact_one():
    """256 nearest centroids against a brute-force search over every boundary triangle."""
    anatomy = build_anatomy(0)
    triangles = anatomy.boundary_triangles()
    grid = default_grid()
    values = grid.values.ravel()
    free = np.flatnonzero((values > 0) & (values < distance_grid.CHECK_BAND))
    points = grid.node_positions()[np.random.default_rng(7).choice(free, 12, replace=False)]
    brute = np.empty(len(points))
    for i, p in enumerate(points):
        repeated = np.broadcast_to(p, (len(triangles), 3))
        closest = closest_points_on_triangles(repeated, triangles[:, 0], triangles[:, 1], triangles[:, 2])
        brute[i] = np.linalg.norm(repeated - closest, axis=1).min()
    # the same triangle found: equal up to the rounding of one closest-point computation
    np.testing.assert_allclose(unsigned_distance(anatomy, points, CHECK_CANDIDATES), brute, rtol=0, atol=1e-15)


def test_grid_against_exact_distances(anatomy):
    grid = default_grid()
    rng = np.random.default_rng(5)
    points = rng.uniform(grid.origin, grid.upper, (3000, 3))
    approx = grid.sample_many(points)
    points, approx = points[np.abs(approx) < 0.012], approx[np.abs(approx) < 0.012]
    _, distance, _ = trimesh.proximity.closest_point(anatomy.combined_mesh(), points)
    free = ~anatomy.in_tissue(points)
    # in the free space the union's nearest triangle is on the boundary: the exact signed distance
    over = approx[free] - distance[free]
    assert over.max() <= GRID_ERROR
    assert np.abs(over).max() < 1e-3
    # single-point lookups (the loop's) equal the vectorised ones
    for p, value in zip(points[:50], approx[:50], strict=True):
        assert grid.sample(p)[0] == pytest.approx(value, abs=1e-15)
