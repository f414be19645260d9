"""Rayleigh damping's two coefficients as data: C = a·M + b·K.

`Bridge.rayleigh_coefficients` is a property (the pair is computed once from the bridge);
written as a call, ``bridge.rayleigh_coefficients()``, it still gives the pair, with a
DeprecationWarning that says it is data.
"""

from __future__ import annotations

import warnings
from typing import NamedTuple


class RayleighCoefficients(NamedTuple):
    """a (1/s, on the mass) and b (s, on the stiffness) of C = a·M + b·K."""

    a: float
    b: float

    def __call__(self):
        warnings.warn("bridge.rayleigh_coefficients is a property (a, b), not a method: "
                      "drop the ()", DeprecationWarning, stacklevel=2)
        return self
