"""The normalised Gaussian basis, the tabulated rule base, and the fuzzy SMC's rule table."""

import numpy as np
import pytest

from telemanip.controllers.fuzzy.basis import NormalisedGaussianBasis, symmetric_centres, widths_from_spacing
from telemanip.controllers.fuzzy.surface import LookupSurface
from telemanip.controllers.fuzzy_smc_ctc import sliding_rule_base
from telemanip.errors import ConfigurationError


def test_basis_is_a_partition_of_unity_matching_its_definition(rng):
    centres = np.tile(symmetric_centres(0.01, 3.0, 3), (6, 1))
    sigmas = widths_from_spacing(centres)
    basis = NormalisedGaussianBasis([centres], [sigmas])
    x = rng.normal(scale=0.1, size=6)
    xi = basis(x)
    np.testing.assert_allclose(xi.sum(axis=1), 1.0, atol=1e-15)
    raw = np.exp(-0.5 * ((x[:, None] - centres) / sigmas) ** 2)  # the definition, written out
    np.testing.assert_allclose(xi, raw / raw.sum(axis=1, keepdims=True), rtol=1e-12)


def test_two_input_basis_is_the_normalised_product(rng):
    c1, c2 = np.array([[-1.0, 0.0, 1.0]]), np.array([[-2.0, 2.0]])
    s1, s2 = np.full((1, 3), 0.7), np.full((1, 2), 1.5)
    basis = NormalisedGaussianBasis([c1, c2], [s1, s2])
    x, y = rng.normal(size=1), rng.normal(size=1)
    g1 = np.exp(-0.5 * ((x[0] - c1[0]) / s1[0]) ** 2)
    g2 = np.exp(-0.5 * ((y[0] - c2[0]) / s2[0]) ** 2)
    product = np.outer(g1, g2).ravel()
    np.testing.assert_allclose(basis(x, y)[0], product / product.sum(), rtol=1e-12)
    assert basis.size == 6


def test_basis_far_from_every_centre_stays_finite_and_picks_the_outer_set():
    centres = np.tile(symmetric_centres(0.01, 3.0, 3), (6, 1))
    basis = NormalisedGaussianBasis([centres], [widths_from_spacing(centres)])
    xi = basis(np.full(6, 1e3))
    assert np.all(np.isfinite(xi))
    np.testing.assert_allclose(xi[:, -1], 1.0)


def test_basis_refuses_bad_widths():
    with pytest.raises(ConfigurationError, match="sigmas"):
        NormalisedGaussianBasis([np.zeros((1, 3))], [np.array([[1.0, 0.0, 1.0]])])


def test_lookup_surface_is_exact_on_the_grid_and_close_between(rng):
    system = sliding_rule_base()
    surface = LookupSurface(system, (-1.0, 1.0), (-1.0, 1.0), 81)
    i, j = rng.integers(0, 81, size=(2, 20))
    np.testing.assert_allclose(surface(surface.x[i], surface.y[j]), system(surface.x[i], surface.y[j]), atol=1e-12)
    x, y = rng.uniform(-1, 1, size=(2, 500))
    # bilinear interpolation on a 0.025 grid of a piecewise-smooth surface with |u| <= 1
    assert np.abs(surface(x, y) - system(x, y)).max() < 0.02
    # clamped outside the grid
    np.testing.assert_allclose(surface(np.array([5.0]), np.array([0.0])), system(np.array([1.0]), np.array([0.0])))


def test_sliding_rule_table_is_odd_zero_at_the_origin_and_monotone_in_s():
    system = sliding_rule_base()
    x, y = np.linspace(-1, 1, 41), np.linspace(-1, 1, 41)
    gx, gy = np.meshgrid(x, y, indexing="ij")
    u = system(gx, gy)
    np.testing.assert_allclose(u, -u[::-1, ::-1], atol=1e-12)  # u(-s, -s') = -u(s, s')
    assert abs(system(np.array([0.0]), np.array([0.0]))[0]) < 1e-12
    # more s, more push along s' = 0 (off the axes max-min COG has dips of up to 0.018, a known
    # property of centroid defuzzification of clipped sets, not checked here)
    assert np.all(np.diff(system(x, np.zeros_like(x))) > 0.0)
    assert u.max() > 0.7 and u.min() < -0.7
