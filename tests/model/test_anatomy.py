"""The procedural abdomen: reproducible, closed, in the right place, and its distance grid."""

import numpy as np
import pytest
import trimesh

from telemanip.errors import ConfigurationError
from telemanip.model.anatomy import build_anatomy
from telemanip.model.distance_grid import (
    CACHE_PATH,
    GRID_ERROR,
    DistanceGrid,
    anatomy_key,
    closest_points_on_triangles,
    default_grid,
)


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


def test_cached_grid_is_what_a_rebuild_gives(anatomy):
    grid = default_grid()
    with np.load(CACHE_PATH) as stored:
        assert str(stored["key"]) == anatomy_key(anatomy)  # the cache is of these meshes
    rebuilt = DistanceGrid.build(anatomy)
    assert rebuilt.shape == grid.shape
    assert np.array_equal(rebuilt.values.astype(np.float32), grid.values.astype(np.float32))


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
