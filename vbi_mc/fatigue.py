"""Fatigue: rainflow counting, S-N curves, Miner damage and fatigue life.

Counting follows ASTM E1049-85 with the `rainflow` package: §5.4.4 (open history, the residue
counted as half cycles, the default) or §5.4.5 (a repeating history: the record is rotated to
start and end at its largest absolute reversal, so that every cycle closes). Damage is Miner's
sum D = Σ n_i / N(Δσ_i) on an `SNCurve`; traffic turns damage per passage into annual damage
and a fatigue life in years.

S-N curves are data (`CURVES`), each with its source and a status: EN 1993-1-9 detail
categories (slope 3 to 5e6 cycles, slope 5 to 1e8, no damage below the cut-off) and EN 1992-1-1
§6.8.4 reinforcing and prestressing steel (N*, k1, k2, Δσ_Rsk, no cut-off). Stresses in Pa.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import rainflow

MPA = 1.0e6

# ----------------------------------------------------------------------------- counting

RESIDUE = ("half", "repeat")


def reversals(series):
    """Turning points of a history (ASTM's peaks and valleys), as an array."""
    return np.array([v for _, v in rainflow.reversals(np.asarray(series, dtype=float))])


def _repeating(series):
    rev = reversals(series)
    if rev.size < 2:
        return rev
    i = int(np.argmax(np.abs(rev)))
    closed = np.concatenate([rev[i:], rev[:i], rev[i:i + 1]])
    return reversals(closed)  # the joins may leave points that are not reversals


def cycles(series, residue="half"):
    """Rainflow cycles of a history: arrays (ranges, means, counts).

    Parameters
    ----------
    series : array_like
        The history (e.g. a stress in Pa).
    residue : {"half", "repeat"}
        ``"half"``: ASTM E1049-85 §5.4.4, the unclosed residue counted as half cycles;
        ``"repeat"``: §5.4.5, the history taken as repeating, all cycles full.
    """
    if residue not in RESIDUE:
        raise ValueError(f"residue = {residue!r} is unknown: allowed {', '.join(RESIDUE)}")
    s = np.asarray(series, dtype=float)
    if s.ndim != 1:
        raise ValueError("series must be one history (1-D)")
    if residue == "repeat":
        s = _repeating(s)
    if s.size < 2:
        return np.zeros(0), np.zeros(0), np.zeros(0)
    out = np.array([(r, m, c) for r, m, c, _, _ in rainflow.extract_cycles(s)]).reshape(-1, 3)
    return out[:, 0], out[:, 1], out[:, 2]


def histogram(series, residue="half"):
    """Counts per distinct range: dict range → cycles (ranges rounded to 12 significant digits)."""
    ranges, _, counts = cycles(series, residue)
    out = {}
    for r, c in zip(ranges, counts, strict=True):
        key = float(f"{r:.12g}")
        out[key] = out.get(key, 0.0) + c
    return dict(sorted(out.items()))


def range_mean_matrix(series, range_bins, mean_bins, residue="half"):
    """Cycle counts binned by range and mean: (len(range_bins)-1, len(mean_bins)-1) array."""
    ranges, means, counts = cycles(series, residue)
    mat, _, _ = np.histogram2d(ranges, means, bins=[range_bins, mean_bins], weights=counts)
    return mat


# ----------------------------------------------------------------------------- S-N curves


@dataclass(frozen=True)
class SNCurve:
    """A piecewise log-linear S-N curve.

    Parameters
    ----------
    name : str
    reference_range : float
        Δσ at ``reference_cycles`` (Pa): Δσ_C at 2e6 for EN 1993-1-9, Δσ_Rsk at N* for
        EN 1992-1-1.
    reference_cycles : float
    slopes : tuple of float
        Inverse slopes m of the successive branches: N·Δσ^m is constant on each.
    knees : tuple of float
        Cycle numbers where the slope changes (len(slopes) - 1 of them, increasing).
    cutoff_cycles : float or None
        Endurance beyond which ranges do no damage (EN 1993-1-9: 1e8), or None.
    source, status : str
        Where the numbers come from, and whether they were checked or are to be verified.
    """

    name: str
    reference_range: float
    reference_cycles: float
    slopes: tuple
    knees: tuple = ()
    cutoff_cycles: float | None = None
    source: str = ""
    status: str = "user"
    _knee_ranges: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        if not (self.reference_range > 0 and self.reference_cycles > 0):
            raise ValueError(f"SNCurve {self.name!r}: reference range and cycles must be > 0")
        if len(self.slopes) != len(self.knees) + 1 or any(m <= 0 for m in self.slopes):
            raise ValueError(f"SNCurve {self.name!r}: give one positive slope per branch "
                             "(len(slopes) = len(knees) + 1)")
        if list(self.knees) != sorted(self.knees):
            raise ValueError(f"SNCurve {self.name!r}: knees must increase")
        # walk from the reference point to every knee along the branches in between
        home = sum(1 for k in self.knees if self.reference_cycles > k)
        ranges = [0.0] * len(self.knees)
        n0, s0 = self.reference_cycles, self.reference_range
        for j in range(home, len(self.knees)):          # knees at more cycles
            s0 = s0 * (n0 / self.knees[j]) ** (1 / self.slopes[j])
            n0 = self.knees[j]
            ranges[j] = s0
        n0, s0 = self.reference_cycles, self.reference_range
        for j in range(home - 1, -1, -1):               # knees at fewer cycles
            s0 = s0 * (n0 / self.knees[j]) ** (1 / self.slopes[j + 1])
            n0 = self.knees[j]
            ranges[j] = s0
        object.__setattr__(self, "_knee_ranges", tuple(ranges))

    def _anchor(self, branch):
        """A point (N, Δσ) on a branch."""
        if branch == 0 and (not self.knees or self.reference_cycles <= self.knees[0]):
            return self.reference_cycles, self.reference_range
        if branch == 0:
            return self.knees[0], self._knee_ranges[0]
        return self.knees[branch - 1], self._knee_ranges[branch - 1]

    @property
    def knee_ranges(self):
        """Δσ at each knee, Pa."""
        return self._knee_ranges

    def endurance_range(self, cycles):
        """Δσ (Pa) of endurance N = cycles (the inverse of `endurance`, ignoring the cut-off)."""
        branch = sum(1 for k in self.knees if cycles > k)
        n_a, s_a = self._anchor(branch)
        return s_a * (n_a / cycles) ** (1 / self.slopes[branch])

    @property
    def cutoff_range(self):
        """Δσ at or below which no damage is done (Pa), or 0."""
        return 0.0 if self.cutoff_cycles is None else self.endurance_range(self.cutoff_cycles)

    def endurance(self, delta_sigma):
        """Cycles to failure N at stress ranges Δσ (Pa); infinite at or below the cut-off."""
        ds = np.atleast_1d(np.asarray(delta_sigma, dtype=float))
        out = np.full(ds.shape, np.inf)
        branch = np.zeros(ds.shape, dtype=int)
        for s_k in self._knee_ranges:
            branch += ds < s_k
        live = ds > self.cutoff_range
        for j, m in enumerate(self.slopes):
            sel = live & (branch == j)
            n_a, s_a = self._anchor(j)
            out[sel] = n_a * (s_a / ds[sel]) ** m
        return out if np.ndim(delta_sigma) else out[0]

    def damage(self, ranges, counts=None, partial_factors=(1.0, 1.0)):
        """Miner's sum Σ n / N(γ_F·γ_M·Δσ) for cycles of the given ranges (Pa).

        ``partial_factors`` = (γ_F,fat on the load effect, γ_M,fat on the resistance): dividing
        the resistance by γ_M is the same as multiplying the range by it.
        """
        ranges = np.atleast_1d(np.asarray(ranges, dtype=float))
        counts = np.ones_like(ranges) if counts is None else np.asarray(counts, dtype=float)
        gf, gm = partial_factors
        if ranges.size == 0:
            return 0.0
        return float(np.sum(counts / self.endurance(gf * gm * ranges)))

    def equivalent_range(self, damage, cycles=2.0e6):
        """The constant range (Pa) that does ``damage`` in ``cycles`` cycles on this curve."""
        if damage <= 0:
            return 0.0
        return self.endurance_range(cycles / damage)


def equivalent_range(ranges, counts, slope, cycles=2.0e6):
    """Damage-equivalent range for a single slope m: (Σ n_i Δσ_i^m / N_ref)^(1/m)."""
    ranges = np.asarray(ranges, dtype=float)
    counts = np.asarray(counts, dtype=float)
    return float((np.sum(counts * ranges**slope) / cycles) ** (1.0 / slope))


def en1993_detail(category_mpa):
    """EN 1993-1-9 Fig. 7.1 curve of detail category Δσ_C (MPa at 2e6 cycles)."""
    c = float(category_mpa)
    return SNCurve(f"EN 1993-1-9 detail {c:g}", c * MPA, 2.0e6, (3.0, 5.0), (5.0e6,), 1.0e8,
                   source="EN 1993-1-9:2005 7.1 and Fig. 7.1", status="checked")


def en1992_steel(kind):
    """EN 1992-1-1 Table 6.3N curve for reinforcing or prestressing steel (key of `EN1992`)."""
    if kind not in EN1992:
        raise ValueError(f"EN 1992-1-1 steel {kind!r} is unknown: allowed {sorted(EN1992)}")
    n_star, k1, k2, rsk = EN1992[kind]
    return SNCurve(f"EN 1992-1-1 {kind}", rsk * MPA, n_star, (k1, k2), (n_star,), None,
                   source="EN 1992-1-1:2004 6.8.4 Table 6.3N (recommended values)",
                   status="verify: national annexes may change the values")


EN1992 = {  # N*, k1, k2, Δσ_Rsk (MPa)
    "straight and bent bars": (1e6, 5, 9, 162.5),
    "welded bars and wire fabric": (1e7, 3, 5, 58.5),
    "pre-tensioning": (1e6, 5, 9, 185.0),
    "post-tensioning single strands in plastic ducts": (1e6, 5, 9, 185.0),
    "post-tensioning straight or curved tendons in plastic ducts": (1e6, 5, 10, 150.0),
    "post-tensioning curved tendons in steel ducts": (1e6, 5, 7, 120.0),
}

EN1993_CATEGORIES = (160, 140, 125, 112, 100, 90, 80, 71, 63, 56, 50, 45, 40, 36)


def curve(spec):
    """An S-N curve from a name: ``"EN1993:71"`` or an `EN1992` key, or an `SNCurve`."""
    if isinstance(spec, SNCurve):
        return spec
    if isinstance(spec, str) and spec.upper().startswith("EN1993:"):
        try:
            cat = float(spec.split(":", 1)[1])
        except ValueError:
            raise ValueError(f"S-N curve {spec!r}: the category must be a number in MPa") from None
        if cat not in EN1993_CATEGORIES:
            raise ValueError(f"S-N curve {spec!r}: EN 1993-1-9 categories are "
                             f"{list(EN1993_CATEGORIES)}")
        return en1993_detail(cat)
    if spec in EN1992:
        return en1992_steel(spec)
    raise ValueError(f"S-N curve {spec!r} is unknown: use 'EN1993:<category>' or one of "
                     f"{sorted(EN1992)}")


# ----------------------------------------------------------------------------- stresses, life


def steel_stress(concrete_stress, modular_ratio):
    """Stress in bonded steel from the concrete stress at its level: σ_s = n·σ_c (n = E_s/E_c)."""
    n = float(modular_ratio)
    if not n > 0:
        raise ValueError(f"modular_ratio must be positive, got {modular_ratio!r}")
    return n * np.asarray(concrete_stress, dtype=float)


def passage_damage(history, sn, residue="half", partial_factors=(1.0, 1.0)):
    """Miner damage of one passage's stress history (Pa) on an S-N curve."""
    ranges, _, counts = cycles(history, residue)
    return curve(sn).damage(ranges, counts, partial_factors)


@dataclass(frozen=True)
class Traffic:
    """Daily traffic by train type and the design life.

    Parameters
    ----------
    trains_per_day : dict
        Train type → passages per day (on the detail's track or both, as the damage given).
    days_per_year : float
    design_life_years : float
    """

    trains_per_day: dict
    days_per_year: float = 365.0
    design_life_years: float = 100.0

    def __post_init__(self):
        for k, v in self.trains_per_day.items():
            if not (math.isfinite(float(v)) and float(v) >= 0):
                raise ValueError(f"trains_per_day[{k!r}] = {v!r} must be >= 0")
        if not (self.days_per_year > 0 and self.design_life_years > 0):
            raise ValueError("days_per_year and design_life_years must be positive")

    def annual_damage(self, damage_per_passage):
        """Σ_type trains/day · days/year · D_type, for a dict type → damage per passage."""
        missing = set(self.trains_per_day) - set(damage_per_passage)
        if missing:
            raise ValueError(f"no damage per passage for train types {sorted(missing)}")
        return sum(self.trains_per_day[k] * self.days_per_year * float(damage_per_passage[k])
                   for k in self.trains_per_day)

    def life_years(self, damage_per_passage):
        """Fatigue life in years (infinite when the traffic does no damage)."""
        d = self.annual_damage(damage_per_passage)
        return math.inf if d == 0 else 1.0 / d

    def life_damage(self, damage_per_passage):
        """Damage accumulated over the design life (must stay below 1)."""
        return self.annual_damage(damage_per_passage) * self.design_life_years
