"""Fuzzy logic for the control laws: a general inference engine, a normalised basis, a lookup surface.

* :mod:`~telemanip.controllers.fuzzy.inference`: membership functions, Mamdani and Sugeno
  rule bases, AND/OR operators, aggregation and defuzzification (paper section 2.5).
* :mod:`~telemanip.controllers.fuzzy.basis`: the normalised Gaussian basis xi(x) of the
  adaptive law (paper eq. 38/41).
* :mod:`~telemanip.controllers.fuzzy.surface`: a two-input system tabulated once and read
  back by bilinear interpolation, so a Mamdani law fits a 1 kHz loop.
"""

from telemanip.controllers.fuzzy.basis import NormalisedGaussianBasis, symmetric_centres, widths_from_spacing
from telemanip.controllers.fuzzy.inference import (
    AGGREGATIONS,
    AND_OPERATORS,
    DEFUZZIFIERS,
    OR_OPERATORS,
    MamdaniSystem,
    MembershipFunction,
    Rule,
    SugenoSystem,
    Variable,
    bell,
    gaussian,
    trapezoidal,
    triangular,
)
from telemanip.controllers.fuzzy.surface import LookupSurface

__all__ = [
    "AGGREGATIONS",
    "AND_OPERATORS",
    "DEFUZZIFIERS",
    "OR_OPERATORS",
    "LookupSurface",
    "MamdaniSystem",
    "MembershipFunction",
    "NormalisedGaussianBasis",
    "Rule",
    "SugenoSystem",
    "Variable",
    "bell",
    "gaussian",
    "symmetric_centres",
    "trapezoidal",
    "triangular",
    "widths_from_spacing",
]
