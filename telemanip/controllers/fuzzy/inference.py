"""A general, vectorised fuzzy inference engine (paper section 2.5, eq. 25-32).

Membership functions (triangular, trapezoidal, generalised bell, Gaussian), Mamdani
and Sugeno (zero and first order) rule bases, AND as min or product, OR as max or
probabilistic sum, max-min and sum-min aggregation, and COG / COA defuzzification
over a discretised output universe.

Every evaluation takes a *batch* of crisp inputs (e.g. the six joints of a robot at
once), so a control step costs one pass of numpy over small arrays.

Defuzzification names:

* ``"cog"``: centre of gravity of the aggregated output set, sum(u mu) / sum(mu).
* ``"coa"``: centre of area, the point that splits the area under the aggregated set
  in two equal halves (the "bisector").
* ``"centre_of_sums"``: the paper's eq. 31, the centroid of the *sum* of the rule
  outputs, whatever the aggregation.
"""

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from telemanip.errors import ConfigurationError

AND_OPERATORS = ("min", "product")
OR_OPERATORS = ("max", "probabilistic_sum")
AGGREGATIONS = ("max", "sum")
DEFUZZIFIERS = ("cog", "coa", "centre_of_sums")


@dataclass(frozen=True)
class MembershipFunction:
    """A membership function mu(x) in [0, 1].

    Attributes:
        kind: ``"triangular"`` (a, b, c), ``"trapezoidal"`` (a, b, c, d), ``"bell"``
            (width a, slope b, centre c: 1 / (1 + |(x - c) / a|^(2b))) or ``"gaussian"``
            (mean, sigma).
        params: the parameters in that order; the feet of triangles and trapezoids may
            coincide with their peaks (shoulders), e.g. (a, a, c).
    """

    kind: str
    params: tuple[float, ...]

    _ARITY = {"triangular": 3, "trapezoidal": 4, "bell": 3, "gaussian": 2}

    def __post_init__(self) -> None:
        if self.kind not in self._ARITY:
            raise ConfigurationError(f"membership function {self.kind!r} is not one of {', '.join(self._ARITY)}")
        params = tuple(float(p) for p in self.params)
        object.__setattr__(self, "params", params)
        if len(params) != self._ARITY[self.kind] or not all(np.isfinite(params)):
            raise ConfigurationError(
                f"{self.kind} membership needs {self._ARITY[self.kind]} finite parameters, got {self.params!r}"
            )
        if self.kind in ("triangular", "trapezoidal") and list(params) != sorted(params):
            raise ConfigurationError(f"{self.kind} parameters {params!r} must be non-decreasing")
        if self.kind == "bell" and not (params[0] > 0 and params[1] > 0):
            raise ConfigurationError(f"bell width and slope {params[:2]!r} must be positive")
        if self.kind == "gaussian" and not params[1] > 0:
            raise ConfigurationError(f"gaussian sigma {params[1]!r} must be positive")

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """Membership grades of ``x`` (any shape)."""
        x = np.asarray(x, float)
        p = self.params
        if self.kind == "triangular":
            return _trapezoid(x, p[0], p[1], p[1], p[2])
        if self.kind == "trapezoidal":
            return _trapezoid(x, *p)
        if self.kind == "bell":
            return 1.0 / (1.0 + np.abs((x - p[2]) / p[0]) ** (2.0 * p[1]))
        return np.exp(-0.5 * ((x - p[0]) / p[1]) ** 2)


def _trapezoid(x: np.ndarray, a: float, b: float, c: float, d: float) -> np.ndarray:
    """Trapezoid with feet a, d and shoulders b, c; a == b or c == d give vertical sides."""
    with np.errstate(divide="ignore", invalid="ignore"):
        rising = np.where(x >= b, 1.0, (x - a) / (b - a)) if b > a else np.where(x >= a, 1.0, 0.0)
        falling = np.where(x <= c, 1.0, (d - x) / (d - c)) if d > c else np.where(x <= d, 1.0, 0.0)
    return np.clip(np.minimum(rising, falling), 0.0, 1.0)


def triangular(a: float, b: float, c: float) -> MembershipFunction:
    """Triangle with feet a, c and peak b."""
    return MembershipFunction("triangular", (a, b, c))


def trapezoidal(a: float, b: float, c: float, d: float) -> MembershipFunction:
    """Trapezoid with feet a, d and shoulders b, c."""
    return MembershipFunction("trapezoidal", (a, b, c, d))


def bell(width: float, slope: float, centre: float) -> MembershipFunction:
    """Generalised bell 1 / (1 + |(x - centre) / width|^(2 slope))."""
    return MembershipFunction("bell", (width, slope, centre))


def gaussian(mean: float, sigma: float) -> MembershipFunction:
    """Gaussian exp(-(x - mean)^2 / (2 sigma^2))."""
    return MembershipFunction("gaussian", (mean, sigma))


@dataclass(frozen=True)
class Variable:
    """A linguistic variable: named terms over a universe.

    Attributes:
        name: variable name.
        terms: term name -> membership function, in order.
        universe: (low, high) of the universe of discourse.
        resolution: points of the discretised universe (used for outputs).
    """

    name: str
    terms: dict[str, MembershipFunction]
    universe: tuple[float, float]
    resolution: int = 201

    def __post_init__(self) -> None:
        low, high = self.universe
        if not (np.isfinite(low) and np.isfinite(high) and low < high):
            raise ConfigurationError(f"variable {self.name!r}: universe {self.universe!r} must have low < high")
        if not self.terms:
            raise ConfigurationError(f"variable {self.name!r} has no terms")
        if self.resolution < 3:
            raise ConfigurationError(f"variable {self.name!r}: resolution {self.resolution!r} must be >= 3")

    @property
    def grid(self) -> np.ndarray:
        """The discretised universe."""
        return np.linspace(self.universe[0], self.universe[1], self.resolution)

    def term_index(self, term: str) -> int:
        """Position of a term, with a clear error for an unknown one."""
        try:
            return list(self.terms).index(term)
        except ValueError:
            raise ConfigurationError(
                f"variable {self.name!r} has no term {term!r}; its terms are {', '.join(self.terms)}"
            ) from None

    def fuzzify(self, x: np.ndarray) -> np.ndarray:
        """Grades of every term: shape ``x.shape + (n_terms,)``."""
        x = np.asarray(x, float)
        corners = self._corners
        if corners is None:
            return np.stack([mf(x) for mf in self.terms.values()], axis=-1)
        # All terms piecewise linear: one broadcast over the terms instead of a loop.
        a, b, c, d, rise, fall = corners
        xe = x[..., None]
        safe_rise = np.where(rise > 0.0, rise, 1.0)
        safe_fall = np.where(fall > 0.0, fall, 1.0)
        rising = np.where(rise > 0.0, (xe - a) / safe_rise, np.where(xe >= a, 1.0, 0.0))
        rising = np.where(xe >= b, 1.0, rising)
        falling = np.where(fall > 0.0, (d - xe) / safe_fall, np.where(xe <= d, 1.0, 0.0))
        falling = np.where(xe <= c, 1.0, falling)
        return np.clip(np.minimum(rising, falling), 0.0, 1.0)

    @property
    def _corners(self) -> tuple[np.ndarray, ...] | None:
        """Trapezoid corners (a, b, c, d, b - a, d - c) of every term, if all are piecewise linear."""
        cached = self.__dict__.get("_corner_cache", False)
        if cached is not False:
            return cached
        corners = None
        if all(mf.kind in ("triangular", "trapezoidal") for mf in self.terms.values()):
            rows = [
                (p[0], p[1], p[1], p[2]) if mf.kind == "triangular" else p
                for mf, p in ((mf, mf.params) for mf in self.terms.values())
            ]
            a, b, c, d = (np.array(column) for column in zip(*rows, strict=True))
            corners = (a, b, c, d, b - a, d - c)
        object.__setattr__(self, "_corner_cache", corners)
        return corners


@dataclass(frozen=True)
class Rule:
    """IF <antecedent> THEN <consequent>.

    Attributes:
        antecedent: (variable name, term name) pairs.
        consequent: a term name of the output (Mamdani), or Sugeno coefficients: one
            number (zero order) or ``(c0, c1, ..., cn)`` for ``c0 + sum ci xi`` over
            the inputs in order (first order).
        connective: ``"and"`` or ``"or"`` between the antecedent's parts.
        weight: rule weight in [0, 1].
    """

    antecedent: tuple[tuple[str, str], ...]
    consequent: str | float | tuple[float, ...]
    connective: str = "and"
    weight: float = 1.0

    def __post_init__(self) -> None:
        if self.connective not in ("and", "or"):
            raise ConfigurationError(f"rule connective {self.connective!r} must be 'and' or 'or'")
        if not 0.0 <= self.weight <= 1.0:
            raise ConfigurationError(f"rule weight {self.weight!r} must lie in [0, 1]")
        if not self.antecedent:
            raise ConfigurationError("a rule needs at least one antecedent")


class _RuleBase:
    """What Mamdani and Sugeno systems share: inputs, antecedent evaluation, operators."""

    def __init__(self, inputs: Sequence[Variable], rules: Sequence[Rule], and_operator: str, or_operator: str) -> None:
        if and_operator not in AND_OPERATORS:
            raise ConfigurationError(f"AND operator {and_operator!r} is not one of {', '.join(AND_OPERATORS)}")
        if or_operator not in OR_OPERATORS:
            raise ConfigurationError(f"OR operator {or_operator!r} is not one of {', '.join(OR_OPERATORS)}")
        if not rules:
            raise ConfigurationError("a rule base needs at least one rule")
        self.inputs = list(inputs)
        self.rules = list(rules)
        self.and_operator = and_operator
        self.or_operator = or_operator
        names = [v.name for v in self.inputs]
        # (rule, input) -> term index, or -1 where the rule does not mention the input
        self._terms = np.full((len(rules), len(names)), -1, int)
        for r, rule in enumerate(rules):
            for variable_name, term in rule.antecedent:
                if variable_name not in names:
                    raise ConfigurationError(f"rule {r + 1} names input {variable_name!r}; inputs are {names}")
                i = names.index(variable_name)
                self._terms[r, i] = self.inputs[i].term_index(term)
        self._is_and = np.array([rule.connective == "and" for rule in rules])
        self._weights = np.array([rule.weight for rule in rules])

    def _stack_inputs(self, values: Sequence[np.ndarray]) -> list[np.ndarray]:
        if len(values) != len(self.inputs):
            raise ConfigurationError(f"expected {len(self.inputs)} inputs, got {len(values)}")
        return [np.asarray(v, float) for v in values]

    def firing_strengths(self, *values: np.ndarray) -> np.ndarray:
        """Degree of fulfilment of every rule: shape ``batch + (n_rules,)``.

        Args:
            *values: one crisp array per input, all of the same (batch) shape.
        """
        arrays = self._stack_inputs(values)
        batch = np.broadcast_shapes(*(a.shape for a in arrays))
        grades = []  # per input: batch + (n_rules,), 1 (AND) / 0 (OR) where not mentioned
        for i, (variable, x) in enumerate(zip(self.inputs, arrays, strict=True)):
            memberships = variable.fuzzify(np.broadcast_to(x, batch))
            terms = self._terms[:, i]
            mentioned = terms >= 0
            g = memberships[..., np.where(mentioned, terms, 0)]
            neutral = np.where(self._is_and, 1.0, 0.0)
            grades.append(np.where(mentioned, g, neutral))
        stacked = np.stack(grades, axis=-1)  # batch + (n_rules, n_inputs)
        if self.and_operator == "min":
            conj = stacked.min(axis=-1)
        else:
            conj = stacked.prod(axis=-1)
        if self.or_operator == "max":
            disj = stacked.max(axis=-1)
        else:
            disj = 1.0 - np.prod(1.0 - stacked, axis=-1)  # probabilistic sum a + b - ab, folded
        return self._weights * np.where(self._is_and, conj, disj)


class MamdaniSystem(_RuleBase):
    """Mamdani inference: min implication, max or sum aggregation, COG / COA defuzzification.

    Args:
        inputs: input variables.
        output: output variable (its grid is the discretised universe).
        rules: rules whose consequents name output terms.
        and_operator: ``"min"`` or ``"product"``.
        or_operator: ``"max"`` or ``"probabilistic_sum"``.
        aggregation: ``"max"`` (max-min) or ``"sum"`` (sum-min, clipped to 1).
        defuzzifier: ``"cog"``, ``"coa"`` or ``"centre_of_sums"``.
    """

    def __init__(
        self,
        inputs: Sequence[Variable],
        output: Variable,
        rules: Sequence[Rule],
        and_operator: str = "min",
        or_operator: str = "max",
        aggregation: str = "max",
        defuzzifier: str = "cog",
    ) -> None:
        super().__init__(inputs, rules, and_operator, or_operator)
        if aggregation not in AGGREGATIONS:
            raise ConfigurationError(f"aggregation {aggregation!r} is not one of {', '.join(AGGREGATIONS)}")
        if defuzzifier not in DEFUZZIFIERS:
            raise ConfigurationError(f"defuzzifier {defuzzifier!r} is not one of {', '.join(DEFUZZIFIERS)}")
        for r, rule in enumerate(rules):
            if not isinstance(rule.consequent, str):
                raise ConfigurationError(f"Mamdani rule {r + 1} needs an output term, got {rule.consequent!r}")
        self.output = output
        self.aggregation = aggregation
        self.defuzzifier = defuzzifier
        self._grid = output.grid
        terms = output.fuzzify(self._grid).T  # (n_terms, n_grid)
        self._consequents = terms[[output.term_index(rule.consequent) for rule in rules]]  # (n_rules, n_grid)

    def aggregate(self, *values: np.ndarray) -> np.ndarray:
        """The aggregated output set over the grid: shape ``batch + (n_grid,)``."""
        strengths = self.firing_strengths(*values)
        clipped = np.minimum(strengths[..., None], self._consequents)  # min implication
        if self.aggregation == "max":
            return clipped.max(axis=-2)
        return np.minimum(clipped.sum(axis=-2), 1.0)

    def __call__(self, *values: np.ndarray) -> np.ndarray:
        """Crisp output for a batch of crisp inputs; 0 where no rule fires.

        Args:
            *values: one array per input, broadcastable to a common batch shape.
        """
        grid = self._grid
        if self.defuzzifier == "centre_of_sums":
            strengths = self.firing_strengths(*values)
            mu = np.minimum(strengths[..., None], self._consequents).sum(axis=-2)
        else:
            mu = self.aggregate(*values)
        area = mu.sum(axis=-1)
        safe = np.where(area > 0.0, area, 1.0)
        if self.defuzzifier in ("cog", "centre_of_sums"):
            return np.where(area > 0.0, (mu * grid).sum(axis=-1) / safe, 0.0)
        return np.where(area > 0.0, _bisector(grid, mu), 0.0)


def _bisector(grid: np.ndarray, mu: np.ndarray) -> np.ndarray:
    """Abscissa splitting the area under ``mu`` (trapezoidal rule on ``grid``) in two halves."""
    step = np.diff(grid)
    pieces = 0.5 * (mu[..., 1:] + mu[..., :-1]) * step  # batch + (n_grid - 1,)
    cumulative = np.cumsum(pieces, axis=-1)
    half = 0.5 * cumulative[..., -1:]
    k = np.argmax(cumulative >= half, axis=-1)  # first piece that reaches half the area
    flat_pieces = pieces.reshape(-1, pieces.shape[-1])
    flat_cum = cumulative.reshape(-1, pieces.shape[-1])
    flat_mu = mu.reshape(-1, mu.shape[-1])
    flat_k = k.reshape(-1)
    flat_half = half.reshape(-1)
    out = np.empty(flat_k.shape)
    for n, j in enumerate(flat_k):
        before = flat_cum[n, j] - flat_pieces[n, j]
        need = flat_half[n] - before  # area still needed inside piece j
        m0, m1, h = flat_mu[n, j], flat_mu[n, j + 1], step[j]
        # area from grid[j] to grid[j] + s under the linear segment: m0 s + (m1 - m0) s^2 / (2 h)
        slope = (m1 - m0) / h
        if abs(slope) < 1e-15:
            s = need / m0 if m0 > 0.0 else 0.0
        else:
            s = (-m0 + np.sqrt(max(m0 * m0 + 2.0 * slope * need, 0.0))) / slope
        out[n] = grid[j] + s
    return out.reshape(k.shape)


class SugenoSystem(_RuleBase):
    """Takagi-Sugeno inference: weighted average of constant or linear rule outputs.

    Args:
        inputs: input variables.
        rules: rules whose consequents are a constant (zero order) or
            ``(c0, c1, ..., cn)`` (first order, ``c0 + sum ci xi``).
        and_operator: ``"min"`` or ``"product"``.
        or_operator: ``"max"`` or ``"probabilistic_sum"``.
    """

    def __init__(
        self, inputs: Sequence[Variable], rules: Sequence[Rule], and_operator: str = "product", or_operator: str = "max"
    ) -> None:
        super().__init__(inputs, rules, and_operator, or_operator)
        n = len(self.inputs)
        coefficients = np.zeros((len(rules), n + 1))
        for r, rule in enumerate(rules):
            c = np.atleast_1d(np.asarray(rule.consequent, float)) if not isinstance(rule.consequent, str) else None
            if c is None or c.size not in (1, n + 1) or not np.all(np.isfinite(c)):
                raise ConfigurationError(
                    f"Sugeno rule {r + 1} needs one constant or {n + 1} coefficients, got {rule.consequent!r}"
                )
            coefficients[r, : c.size] = c
        self._coefficients = coefficients

    def __call__(self, *values: np.ndarray) -> np.ndarray:
        """Crisp output for a batch of crisp inputs; 0 where no rule fires."""
        arrays = self._stack_inputs(values)
        batch = np.broadcast_shapes(*(a.shape for a in arrays))
        x = np.stack([np.ones(batch)] + [np.broadcast_to(a, batch) for a in arrays], axis=-1)
        rule_outputs = x @ self._coefficients.T  # batch + (n_rules,)
        w = self.firing_strengths(*values)
        total = w.sum(axis=-1)
        return np.where(total > 0.0, (w * rule_outputs).sum(axis=-1) / np.where(total > 0.0, total, 1.0), 0.0)
