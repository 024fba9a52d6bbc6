"""The fuzzy engine against scikit-fuzzy (a test-only dependency), on membership functions and a Mamdani system."""

import os

import numpy as np
import pytest

from telemanip.controllers.fuzzy.inference import MamdaniSystem, Rule, Variable, bell, gaussian, trapezoidal, triangular

# scikit-fuzzy 0.5 calls np.maximum with three positional arguments, which numpy 2 deprecates
pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")

try:
    import skfuzzy
    from skfuzzy import control
except ImportError:  # part of the test extra: a failure in CI, a skip elsewhere
    if os.environ.get("CI", "").lower() == "true":
        raise
    pytest.skip("scikit-fuzzy is not installed (pip install -e '.[test]')", allow_module_level=True)


def test_membership_functions_match_scikit_fuzzy(rng):
    x = rng.uniform(-3.0, 13.0, 400)
    np.testing.assert_allclose(triangular(1.0, 4.0, 9.0)(x), skfuzzy.trimf(x, [1.0, 4.0, 9.0]), atol=1e-12)
    np.testing.assert_allclose(trapezoidal(0.0, 2.0, 5.0, 8.0)(x), skfuzzy.trapmf(x, [0.0, 2.0, 5.0, 8.0]), atol=1e-12)
    np.testing.assert_allclose(bell(2.0, 3.0, 5.0)(x), skfuzzy.gbellmf(x, 2.0, 3.0, 5.0), atol=1e-12)
    np.testing.assert_allclose(gaussian(5.0, 1.5)(x), skfuzzy.gaussmf(x, 5.0, 1.5), atol=1e-12)


def _systems(resolution=251):
    """The same two-input, nine-rule Mamdani system in both libraries (ours on ``resolution`` output points)."""
    terms_in = {"low": (0.0, 0.0, 5.0), "mid": (0.0, 5.0, 10.0), "high": (5.0, 10.0, 10.0)}
    terms_out = {"small": (0.0, 0.0, 12.5), "medium": (0.0, 12.5, 25.0), "large": (12.5, 25.0, 25.0)}
    table = {
        ("low", "low"): "small",
        ("low", "mid"): "small",
        ("low", "high"): "medium",
        ("mid", "low"): "small",
        ("mid", "mid"): "medium",
        ("mid", "high"): "large",
        ("high", "low"): "medium",
        ("high", "mid"): "large",
        ("high", "high"): "large",
    }
    ours = {}
    for defuzzifier in ("cog", "coa"):
        x = Variable("x", {k: triangular(*v) for k, v in terms_in.items()}, (0.0, 10.0))
        y = Variable("y", {k: triangular(*v) for k, v in terms_in.items()}, (0.0, 10.0))
        u = Variable("u", {k: triangular(*v) for k, v in terms_out.items()}, (0.0, 25.0), resolution=resolution)
        rules = [Rule((("x", a), ("y", b)), c) for (a, b), c in table.items()]
        ours[defuzzifier] = MamdaniSystem([x, y], u, rules, defuzzifier=defuzzifier)
    theirs = {}
    for method in ("centroid", "bisector"):
        x = control.Antecedent(np.linspace(0.0, 10.0, 101), "x")
        y = control.Antecedent(np.linspace(0.0, 10.0, 101), "y")
        u = control.Consequent(np.linspace(0.0, 25.0, 251), "u", defuzzify_method=method)
        for variable, terms in ((x, terms_in), (y, terms_in), (u, terms_out)):
            for name, params in terms.items():
                variable[name] = skfuzzy.trimf(variable.universe, list(params))
        rules = [control.Rule(x[a] & y[b], u[c]) for (a, b), c in table.items()]
        theirs[method] = control.ControlSystemSimulation(control.ControlSystem(rules))
    return ours, theirs


@pytest.mark.parametrize("resolution", [251, 2501])
def test_mamdani_centroid_and_bisector_match_scikit_fuzzy(rng, resolution):
    """Our defuzzified output is within one output grid step of scikit-fuzzy's, on two grids.

    scikit-fuzzy inserts the exact clip points into the output universe before it integrates
    (it approaches the continuous answer); ours works on the grid of the output variable.
    The difference must therefore shrink with the grid step: 0.1 on 251 points, 0.01 on 2501.
    """
    ours, theirs = _systems(resolution)
    step = 25.0 / (resolution - 1)
    points = rng.uniform(0.0, 10.0, size=(25, 2))
    for ours_name, their_name in (("cog", "centroid"), ("coa", "bisector")):
        simulation = theirs[their_name]
        expected = []
        for px, py in points:
            simulation.input["x"], simulation.input["y"] = px, py
            simulation.compute()
            expected.append(simulation.output["u"])
        got = ours[ours_name](points[:, 0], points[:, 1])
        np.testing.assert_allclose(got, expected, atol=step, rtol=0.0, err_msg=ours_name)
