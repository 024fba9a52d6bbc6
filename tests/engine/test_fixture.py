"""Forbidden regions: the projected tip keeps its distance from tissue and never jumps."""

import numpy as np
import pytest
import trimesh

from telemanip.engine.fixture import DEFAULT_MARGIN, VirtualFixture
from telemanip.errors import ConfigurationError
from telemanip.model.anatomy import build_anatomy
from telemanip.model.distance_grid import GRID_ERROR, default_grid


@pytest.fixture(scope="module")
def anatomy():
    return build_anatomy(0)


@pytest.fixture(scope="module")
def fixture():
    return VirtualFixture(default_grid())


def workspace_targets(rng, count):
    """Random master targets in the master's workspace: insertion 45-160 mm, within 25 deg of the axis."""
    directions = rng.normal(size=(count, 3))
    directions[:, 2] = np.abs(directions[:, 2])
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    directions = directions[directions[:, 2] >= np.cos(np.radians(25.0))]
    return directions * rng.uniform(0.045, 0.16, len(directions))[:, None]


@pytest.fixture(scope="module")
def near_tissue(fixture):
    """Targets closer than the margin to tissue or up to 15 mm inside it (seeded)."""
    points = workspace_targets(np.random.default_rng(11), 60000)
    distance = fixture.grid.sample_many(points)
    return points[(distance < DEFAULT_MARGIN) & (distance > -0.015)][:250]


def test_projected_targets_keep_the_margin_by_the_exact_distance(anatomy, fixture, near_tissue):
    assert len(near_tissue) >= 150
    projected = np.array([fixture.project(p).point for p in near_tissue])
    assert not anatomy.in_tissue(projected).any()
    _, distance, _ = trimesh.proximity.closest_point(anatomy.combined_mesh(), projected)
    assert distance.min() >= DEFAULT_MARGIN - GRID_ERROR
    # and the fixture pushes no farther than it must: at most a millimetre beyond the margin
    assert np.median(distance) < DEFAULT_MARGIN + 1e-3


def test_free_targets_pass_unchanged(fixture):
    points = workspace_targets(np.random.default_rng(12), 2000)
    free = points[fixture.grid.sample_many(points) > DEFAULT_MARGIN + 1e-4][:200]
    for p in free:
        result = fixture.project(p)
        assert not result.acted
        assert np.array_equal(result.point, p)


def test_projection_never_jumps(fixture, near_tissue):
    """Targets 0.1 mm apart give outputs at most L * 0.1 mm apart, L = 10.

    The projection's derivative is I - n n^T + (margin - d) dn/dp, and |dn/dp| is the curvature
    of the distance's level sets, 1 / (their radius). The pushes here are at most 20 mm; the
    tightest level sets they cross (inside the liver's thin free edge, in the creases between
    bowel loops) have radii of 2.5 mm or more at the 2 mm grid's resolution, so L <= 1 + 20/2.5 = 9.
    (Measured: 6.3, deep in the liver's edge.) A jump to another surface would give a ratio in the hundreds.
    """
    rng = np.random.default_rng(13)
    step = 1e-4
    directions = rng.normal(size=near_tissue.shape)
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    a = np.array([fixture.project(p).point for p in near_tissue])
    b = np.array([fixture.project(p).point for p in near_tissue + step * directions])
    assert (np.linalg.norm(a - b, axis=1) / step).max() <= 10.0


def test_sliding_along_a_surface_is_continuous(fixture):
    """A target swept in 0.05 mm steps straight through an organ: the output moves in small steps only."""
    start, end = np.array([0.0, 0.0, 0.11]), np.array([0.0, 0.0, 0.16])
    results = [fixture.project(start + s * (end - start)) for s in np.linspace(0.0, 1.0, 1001)]
    assert sum(r.acted for r in results) > 100  # the sweep does enter the margin
    outputs = np.array([r.point for r in results])
    steps = np.linalg.norm(np.diff(outputs, axis=0), axis=1)
    assert steps.max() <= 4.0 * np.linalg.norm(end - start) / 1000


def test_bad_margin_is_refused(fixture):
    with pytest.raises(ConfigurationError, match="-0.001"):
        VirtualFixture(fixture.grid, margin=-0.001)
