"""Unit conversions used at the edges of the package.

Everything inside vbi-mc is SI (m, s, kg, N, Pa, rad). The paper quotes forces and stiffnesses in
kilogram-force; they are converted once, where the data is read, with standard gravity.
"""

G = 9.80665
"""Standard gravity in m/s² (also the number of newtons in one kilogram-force)."""

KGF = G
"""One kilogram-force in newtons."""


def kmh(speed_kmh: float) -> float:
    """Convert a speed from km/h to m/s."""
    return speed_kmh / 3.6


def kgf_per_cm2(value: float) -> float:
    """Convert a stress or modulus from kgf/cm² to Pa."""
    return value * KGF * 1.0e4
