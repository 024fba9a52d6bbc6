"""The fuzzy inference engine against hand-computed cases."""

import numpy as np
import pytest

from telemanip.controllers.fuzzy.inference import (
    MamdaniSystem,
    Rule,
    SugenoSystem,
    Variable,
    bell,
    gaussian,
    trapezoidal,
    triangular,
)
from telemanip.errors import ConfigurationError


def test_membership_functions_hand_values():
    tri = triangular(0.0, 1.0, 2.0)
    np.testing.assert_allclose(tri(np.array([-1.0, 0.0, 0.5, 1.0, 1.5, 2.0, 3.0])), [0, 0, 0.5, 1, 0.5, 0, 0])
    assert triangular(0.0, 0.0, 1.0)(0.0) == 1.0  # left shoulder
    np.testing.assert_allclose(trapezoidal(0.0, 1.0, 2.0, 3.0)(np.array([0.5, 1.5, 2.5, 3.5])), [0.5, 1, 0.5, 0])
    assert bell(1.0, 2.0, 0.0)(1.0) == pytest.approx(0.5)  # |x - c| = a gives 1/2 for any slope
    assert bell(1.0, 2.0, 0.0)(2.0) == pytest.approx(1.0 / (1.0 + 2.0**4))
    assert gaussian(0.0, 2.0)(2.0) == pytest.approx(np.exp(-0.5))
    with pytest.raises(ConfigurationError, match=r"\(2.0, 1.0, 3.0\)"):
        triangular(2.0, 1.0, 3.0)
    with pytest.raises(ConfigurationError, match="sigma"):
        gaussian(0.0, 0.0)


def two_rule_system(aggregation="max", defuzzifier="cog"):
    x = Variable("x", {"A": triangular(0.0, 0.0, 1.0), "B": triangular(0.0, 1.0, 1.0)}, (0.0, 1.0))
    # rectangles (vertical sides) make the exact centroid easy to compute by hand
    y = Variable("y", {"LOW": trapezoidal(0, 0, 4, 4), "HIGH": trapezoidal(6, 6, 10, 10)}, (0.0, 10.0), 1001)
    rules = [Rule((("x", "A"),), "LOW"), Rule((("x", "B"),), "HIGH")]
    return MamdaniSystem([x], y, rules, aggregation=aggregation, defuzzifier=defuzzifier)


def test_mamdani_centroid_of_two_clipped_sets():
    system = two_rule_system()
    # x = 0.75: A fires 0.25, B fires 0.75; centroid (0.25*4*2 + 0.75*4*8) / (0.25*4 + 0.75*4) = 6.5
    np.testing.assert_allclose(system.firing_strengths(np.array(0.75)), [0.25, 0.75])
    assert system(np.array(0.75)) == pytest.approx(6.5, abs=1e-12)


def test_mamdani_centre_of_area_splits_the_area():
    system = two_rule_system(defuzzifier="coa")
    # area 1 under LOW, 3 under HIGH: the half (2) is reached 1 / 0.75 into HIGH, at 7.333
    assert system(np.array(0.75)) == pytest.approx(6.0 + 1.0 / 0.75, abs=0.01)  # grid step 0.01


def test_max_min_and_sum_min_aggregation_differ_on_overlap():
    x = Variable("x", {"A": triangular(0.0, 0.0, 1.0), "B": triangular(0.0, 1.0, 1.0)}, (0.0, 1.0))
    y = Variable("y", {"MID": triangular(0.0, 5.0, 10.0)}, (0.0, 10.0), 101)
    rules = [Rule((("x", "A"),), "MID"), Rule((("x", "B"),), "MID")]
    peak = {}
    for aggregation in ("max", "sum"):
        system = MamdaniSystem([x], y, rules, aggregation=aggregation)
        peak[aggregation] = system.aggregate(np.array(0.25)).max()
    assert peak["max"] == pytest.approx(0.75)  # max(0.75, 0.25)
    assert peak["sum"] == pytest.approx(1.0)  # 0.75 + 0.25


@pytest.mark.parametrize(
    ("and_operator", "or_operator", "expected_and", "expected_or"),
    [("min", "max", 0.4, 0.7), ("product", "probabilistic_sum", 0.28, 0.82)],
)
def test_and_or_operators(and_operator, or_operator, expected_and, expected_or):
    a = Variable("a", {"HI": triangular(0.0, 1.0, 1.0)}, (0.0, 1.0))
    b = Variable("b", {"HI": triangular(0.0, 1.0, 1.0)}, (0.0, 1.0))
    rules = [Rule((("a", "HI"), ("b", "HI")), 1.0, "and"), Rule((("a", "HI"), ("b", "HI")), 1.0, "or")]
    system = SugenoSystem([a, b], rules, and_operator=and_operator, or_operator=or_operator)
    strengths = system.firing_strengths(np.array(0.7), np.array(0.4))
    np.testing.assert_allclose(strengths, [expected_and, expected_or])


def test_sugeno_zero_and_first_order():
    x = Variable("x", {"A": triangular(0.0, 0.0, 1.0), "B": triangular(0.0, 1.0, 1.0)}, (0.0, 1.0))
    zero = SugenoSystem([x], [Rule((("x", "A"),), 2.0), Rule((("x", "B"),), 10.0)])
    assert zero(np.array(0.75)) == pytest.approx(0.25 * 2.0 + 0.75 * 10.0)
    first = SugenoSystem([x], [Rule((("x", "A"),), (1.0, 2.0)), Rule((("x", "B"),), (0.0, -4.0))])
    # z_A = 1 + 2 x = 2.5, z_B = -4 x = -3 at x = 0.75
    assert first(np.array(0.75)) == pytest.approx(0.25 * 2.5 + 0.75 * -3.0)


def test_batch_evaluation_equals_one_at_a_time():
    e = Variable("s", {"N": triangular(-1, -1, 0), "Z": triangular(-1, 0, 1), "P": triangular(0, 1, 1)}, (-1, 1))
    d = Variable("ds", {"N": gaussian(-1, 0.5), "Z": gaussian(0, 0.5), "P": gaussian(1, 0.5)}, (-1, 1))
    u = Variable("u", {"N": triangular(-1, -1, 0), "Z": triangular(-1, 0, 1), "P": triangular(0, 1, 1)}, (-1, 1))
    table = {("N", "N"): "N", ("N", "Z"): "N", ("N", "P"): "Z", ("Z", "N"): "N", ("Z", "Z"): "Z"}
    table |= {("Z", "P"): "P", ("P", "N"): "Z", ("P", "Z"): "P", ("P", "P"): "P"}
    rules = [Rule((("s", a), ("ds", b)), out) for (a, b), out in table.items()]
    system = MamdaniSystem([e, d], u, rules, defuzzifier="coa")
    rng = np.random.default_rng(7)
    s, ds = rng.uniform(-1, 1, 6), rng.uniform(-1, 1, 6)
    batch = system(s, ds)
    single = np.array([system(np.array(a), np.array(b)) for a, b in zip(s, ds, strict=True)])
    np.testing.assert_allclose(batch, single, atol=1e-12)
    # odd-symmetric rule table and sets: the output is odd in (s, ds)
    np.testing.assert_allclose(system(-s, -ds), -batch, atol=1e-9)


def test_rule_errors_name_the_problem():
    x = Variable("x", {"A": triangular(0.0, 0.0, 1.0)}, (0.0, 1.0))
    with pytest.raises(ConfigurationError, match="'C'"):
        SugenoSystem([x], [Rule((("x", "C"),), 1.0)])
    with pytest.raises(ConfigurationError, match="'z'"):
        SugenoSystem([x], [Rule((("z", "A"),), 1.0)])
    with pytest.raises(ConfigurationError, match="'median'"):
        MamdaniSystem([x], x, [Rule((("x", "A"),), "A")], defuzzifier="median")


def test_vectorised_fuzzification_equals_the_membership_functions():
    terms = {
        "left": triangular(-1.0, -1.0, 0.0),
        "mid": triangular(-0.5, 0.0, 0.5),
        "plateau": trapezoidal(0.0, 0.2, 0.6, 0.8),
        "wall": trapezoidal(0.5, 0.5, 1.0, 1.0),
    }
    variable = Variable("x", terms, (-1.0, 1.0))
    x = np.concatenate([np.random.default_rng(3).uniform(-1.2, 1.2, 200), [-1.0, -0.5, 0.0, 0.2, 0.5, 0.6, 0.8, 1.0]])
    expected = np.stack([mf(x) for mf in terms.values()], axis=-1)
    np.testing.assert_allclose(variable.fuzzify(x), expected, atol=1e-15)
