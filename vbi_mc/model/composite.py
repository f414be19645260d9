"""Composite and cracked cross-sections from their parts and materials (transformed section).

A section is described as engineers draw it: plates (rectangles) and given parts (A, I about
their own centroid, the level of that centroid: a rolled section, a bar layer, a tendon), each of
one `Material`. `composite_section` turns them into the `vbi_mc.model.bridge.Section` a
`Bridge` uses, with the properties of the transformed (equivalent) section in units of a
reference material:

* each part counts with the weight w = E_part / E_ref (the reciprocal of its modular ratio
  n = E_ref / E_part, stated per material in `Composition.modular_ratios`);
* A_tr = Σ w·A, the centroid ȳ = Σ w·A·y_c / A_tr, I_tr = Σ w·(I_own + A·(y_c − ȳ)²);
* the stress at a fibre is in the fibre's own material: σ = w_fibre · (−M·y / I_tr), so that a
  concrete fibre's stress is in concrete units (not n times too large);
* the mass per length is the parts' own Σ ρ·A, and their rotatory inertia Σ ρ·(I_own +
  A·(y_c − ȳ)² + I_lateral + A·z²) about the section's axis (its transformed centroid).

A cracked section (``cracked="sagging"`` or ``"hogging"``) leaves out what a material that
cracks in tension (`Material.cracks_in_tension`, concrete) has on the tension side of the neutral
axis: plates are cut at the axis, which is found where the first moment of the effective
transformed area vanishes (it is monotone in the axis level, so the root is unique). This is the
usual cracked elastic section (e.g. EN 1994-2 §5.4.2.3's "cracked" flexural stiffness over the
internal supports, where the slab is in tension); which side is in tension is the user's
statement, since a linear model's stiffness cannot follow the sign of the moment.

Stated simplifications:

* a part lying inside another (a bar inside the slab) adds to it: the host's gross area is not
  reduced by the bar's (an excess of ρ_c·A_s in mass and w_c·A_s in area);
* the torsion constant, when not given, is the sum over all the plates (cracked or not: a crack
  in bending is not taken to remove St-Venant stiffness) of Roark's solid rectangle
  J = b·t³·(1/3 − 0.21·(t/b)·(1 − t⁴/(12·b⁴))), t ≤ b (Young & Budynas, *Roark's Formulas for
  Stress and Strain*, torsion of a solid rectangle), plus the given parts' own J, each weighted
  by E_part / E_ref (the same Poisson ratio assumed for G) — an open section: a closed cell (a
  box) needs its J given;
* the modular ratio is short-term (E_ref / E_cm), the right one for the seconds of a train
  passage; `Material.long_term` gives a creep-reduced modulus E / (1 + ψ_L·φ_t) (EN 1994-1-1
  §5.4.2.2(2), n_L = n_0·(1 + ψ_L·φ_t)) for a long-term study, with ψ_L and φ_t given by the user.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import scipy.optimize

from vbi_mc.checks import finite, non_negative, positive

CRACKED = ("sagging", "hogging")    # the side in tension: bottom (sagging) or top (hogging)
_LEVEL_TOL = 1e-9                  # m; levels closer than this are the same level


@dataclass(frozen=True)
class Material:
    """A material of a section's parts.

    Parameters
    ----------
    name : str
    youngs_modulus : float
        E in Pa (short-term E_cm for concrete under a train passage).
    density : float
        ρ in kg/m³, for the mass of the parts made of it.
    cracks_in_tension : bool
        True for concrete: in a cracked section its parts carry nothing on the tension side.
    """

    name: str
    youngs_modulus: float
    density: float
    cracks_in_tension: bool = False

    def __post_init__(self):
        object.__setattr__(self, "youngs_modulus",
                           positive(f"Material {self.name!r} youngs_modulus",
                                    self.youngs_modulus))
        object.__setattr__(self, "density",
                           non_negative(f"Material {self.name!r} density", self.density))

    def long_term(self, creep_coefficient, creep_multiplier):
        """This material with E / (1 + ψ_L·φ_t): EN 1994-1-1 §5.4.2.2(2), n_L = n_0·(1 + ψ_L·φ_t).

        ``creep_coefficient`` φ_t (EN 1992-1-1) and ``creep_multiplier`` ψ_L (by the kind of
        load, EN 1994-1-1) are the user's: no values are assumed here.
        """
        phi = non_negative("creep_coefficient", creep_coefficient)
        psi = non_negative("creep_multiplier", creep_multiplier)
        return replace(self, name=f"{self.name} (long term)",
                       youngs_modulus=self.youngs_modulus / (1.0 + psi * phi))

    def scaled(self, e_factor=1.0, rho_factor=1.0):
        """This material with E and ρ multiplied (a campaign's uncertain factors)."""
        return replace(self, youngs_modulus=self.youngs_modulus * e_factor,
                       density=self.density * rho_factor)


@dataclass(frozen=True)
class Plate:
    """A rectangle of a section: ``width`` × ``depth`` in m, its underside at level ``bottom``
    (m above any datum, the same for every part), centred ``lateral_offset`` m off the axis."""

    name: str
    material: Material
    width: float
    depth: float
    bottom: float
    lateral_offset: float = 0.0

    def __post_init__(self):
        for key in ("width", "depth"):
            object.__setattr__(self, key, positive(f"part {self.name!r} {key}",
                                                   getattr(self, key)))
        for key in ("bottom", "lateral_offset"):
            object.__setattr__(self, key, finite(f"part {self.name!r} {key}",
                                                 getattr(self, key)))

    @property
    def top(self):
        return self.bottom + self.depth

    @property
    def area(self):
        return self.width * self.depth

    @property
    def centroid(self):
        return self.bottom + self.depth / 2

    @property
    def inertia(self):
        return self.width * self.depth**3 / 12

    @property
    def lateral_inertia(self):
        return self.depth * self.width**3 / 12

    @property
    def torsion_constant(self):
        b, t = max(self.width, self.depth), min(self.width, self.depth)
        return b * t**3 * (1 / 3 - 0.21 * (t / b) * (1 - t**4 / (12 * b**4)))

    def between(self, low, high):
        """The part of the plate between two levels (None if nothing is left)."""
        lo, hi = max(self.bottom, low), min(self.top, high)
        if hi - lo <= _LEVEL_TOL:
            return None
        return replace(self, depth=hi - lo, bottom=lo)


@dataclass(frozen=True)
class Part:
    """A part given by its properties: ``area`` (m²), ``centroid`` (level in m, the datum of the
    plates), ``inertia`` about its own horizontal centroidal axis (m⁴; 0 for a bar layer or a
    tendon), its extent ``bottom`` .. ``top`` (m; default: the centroid level, a layer),
    ``lateral_inertia`` about its own vertical axis (m⁴, for the rotatory mass),
    ``lateral_offset`` (m) and its own ``torsion_constant`` (m⁴)."""

    name: str
    material: Material
    area: float
    centroid: float
    inertia: float = 0.0
    bottom: float | None = None
    top: float | None = None
    lateral_inertia: float = 0.0
    lateral_offset: float = 0.0
    torsion_constant: float = 0.0

    def __post_init__(self):
        where = f"part {self.name!r}"
        object.__setattr__(self, "area", positive(f"{where} area", self.area))
        object.__setattr__(self, "centroid", finite(f"{where} centroid", self.centroid))
        for key in ("inertia", "lateral_inertia", "torsion_constant"):
            object.__setattr__(self, key, non_negative(f"{where} {key}", getattr(self, key)))
        object.__setattr__(self, "lateral_offset",
                           finite(f"{where} lateral_offset", self.lateral_offset))
        if (self.bottom is None) != (self.top is None):
            raise ValueError(f"{where}: give both bottom and top (its extent), or neither")
        if self.bottom is None:
            if self.inertia > 0:
                raise ValueError(f"{where} inertia = {self.inertia!r} m4 needs its extent: "
                                 "give bottom and top (only a layer, inertia 0, may omit them)")
            object.__setattr__(self, "bottom", self.centroid)
            object.__setattr__(self, "top", self.centroid)
        lo, hi = finite(f"{where} bottom", self.bottom), finite(f"{where} top", self.top)
        if not lo <= self.centroid <= hi:
            raise ValueError(f"{where} centroid = {self.centroid!r} m lies outside its extent "
                             f"{lo:g} .. {hi:g} m")
        # no area within the extent has a larger second moment than all of it at the far edge
        most = self.area * max(self.centroid - lo, hi - self.centroid) ** 2
        if self.inertia > most * (1 + 1e-9):
            raise ValueError(f"{where} inertia = {self.inertia!r} m4 is more than its area can "
                             f"have within {lo:g} .. {hi:g} m (at most {most:.4g} m4)")
        object.__setattr__(self, "bottom", lo)
        object.__setattr__(self, "top", hi)


@dataclass(frozen=True)
class Composition:
    """What a composite section is made of and what its transformed properties came from.

    Attributes
    ----------
    reference : Material
        The material whose E the transformed properties refer to (the bridge's E).
    parts : tuple
        The parts as given (all of them carry mass).
    effective : tuple
        The parts, or the parts of plates, that carry stress (all of them unless cracked).
    cracked : str or None
        ``"sagging"`` or ``"hogging"`` (the side in tension), or None (uncracked).
    centroid : float
        Level in m of the transformed centroid (the neutral axis), in the parts' datum.
    modular_ratios : tuple
        (material name, n = E_ref / E_material) of each material, in the order of the parts.
    mass_per_length, polar_mass_per_length : float
        Σ ρ·A (kg/m) and the rotatory inertia about the axis (kg·m²/m) of all parts.
    torsion_rule : str
        Where the torsion constant came from.
    """

    reference: Material
    parts: tuple
    effective: tuple
    cracked: str | None
    centroid: float
    modular_ratios: tuple
    mass_per_length: float
    polar_mass_per_length: float
    torsion_rule: str

    def weight(self, part):
        return part.material.youngs_modulus / self.reference.youngs_modulus

    @property
    def top(self):
        return max(p.top for p in self.effective)

    @property
    def bottom(self):
        return min(p.bottom for p in self.effective)

    def fibre_names(self):
        """The named fibres: "top", "bottom" and each part's ``<name>_top``, ``<name>_bottom``
        and ``<name>`` (its centroid level)."""
        names = ["top", "bottom"]
        for p in self.parts:
            names += [f"{p.name}_top", f"{p.name}_bottom", p.name]
        return names

    def fibre(self, fibre):
        """(height in m above the centroid, E_fibre / E_ref) of a fibre: a name of
        `fibre_names` or a height above the centroid.

        A fibre in a part's cracked (left-out) portion carries no stress: factor 0.
        """
        if fibre in ("top", "bottom"):
            level = self.top if fibre == "top" else self.bottom
            at = [p for p in self.effective
                  if abs((p.top if fibre == "top" else p.bottom) - level) <= _LEVEL_TOL]
            return level - self.centroid, self.weight(at[0])
        if isinstance(fibre, str):
            for p in self.parts:
                levels = {f"{p.name}_top": p.top, f"{p.name}_bottom": p.bottom,
                          p.name: p.centroid}
                if fibre in levels:
                    return levels[fibre] - self.centroid, self._factor_in(p, levels[fibre])
            raise ValueError(f"fibre = {fibre!r} is unknown: allowed "
                             f"{', '.join(map(repr, self.fibre_names()))} or a height in m above "
                             "the centroid")
        y = finite("fibre", fibre)
        level = self.centroid + y
        found = {}
        for p in self.parts:
            if p.bottom - _LEVEL_TOL <= level <= p.top + _LEVEL_TOL:
                found.setdefault(self._factor_in(p, level), []).append(p.name)
        if not found:
            raise ValueError(f"fibre = {y!r} m above the centroid lies in no part of the "
                             "section: name a part's fibre, e.g. "
                             f"{', '.join(map(repr, self.fibre_names()[2:5]))}")
        if len(found) > 1:
            names = [n for ns in found.values() for n in ns]
            raise ValueError(f"fibre = {y!r} m above the centroid lies in parts of different "
                             f"materials ({', '.join(names)}): name the fibre, e.g. "
                             f"{names[0]!r}_top or {names[-1]!r}")
        return y, next(iter(found))

    def _factor_in(self, part, level):
        for e in self.effective:
            if e.name == part.name and e.bottom - _LEVEL_TOL <= level <= e.top + _LEVEL_TOL:
                return self.weight(e)
        return 0.0

    def to_frame(self):
        """The parts: material, n, A, centroid level, whether (and how much) it carries stress."""
        import pandas as pd

        rows = []
        for p in self.parts:
            eff = [e for e in self.effective if e.name == p.name]
            rows.append({"part": p.name, "material": p.material.name,
                         "modular_ratio": dict(self.modular_ratios)[p.material.name],
                         "area_m2": p.area, "centroid_m": p.centroid,
                         "effective_area_m2": sum(e.area for e in eff)})
        return pd.DataFrame(rows)


def _first_moment(parts, weight, cracked, level):
    """Σ w·∫(y − level) dA over what carries stress with the neutral axis at ``level``."""
    total = 0.0
    for p in _effective(parts, cracked, level):
        total += weight(p) * p.area * (p.centroid - level)
    return total


def _effective(parts, cracked, level):
    """The parts, and the parts of cracking plates on the compression side of ``level``."""
    out = []
    for p in parts:
        if cracked is None or not p.material.cracks_in_tension:
            out.append(p)
            continue
        low, high = (level, math.inf) if cracked == "sagging" else (-math.inf, level)
        if isinstance(p, Plate):
            cut = p.between(low, high)
            if cut is not None:
                out.append(cut)
        elif low - _LEVEL_TOL <= p.bottom and p.top <= high + _LEVEL_TOL:
            out.append(p)
    return out


def _neutral_axis(parts, weight, cracked):
    """The level where the cracked section's effective first moment vanishes."""
    if all(p.material.cracks_in_tension for p in parts):
        raise ValueError(f"cracked = {cracked!r}: a cracked section needs a part that carries "
                         "tension (reinforcement, a tendon or the steel girder)")
    lo, hi = min(p.bottom for p in parts), max(p.top for p in parts)
    f_lo, f_hi = (_first_moment(parts, weight, cracked, x) for x in (lo, hi))
    if not f_lo > 0 > f_hi:
        raise ValueError(f"cracked = {cracked!r}: no neutral axis within the section "
                         f"({lo:g} .. {hi:g} m): every part carrying tension lies on one edge")
    level = scipy.optimize.brentq(lambda x: _first_moment(parts, weight, cracked, x), lo, hi,
                                  xtol=1e-12)
    for p in parts:
        if (p.material.cracks_in_tension and not isinstance(p, Plate)
                and p.bottom + _LEVEL_TOL < level < p.top - _LEVEL_TOL):
            raise ValueError(f"part {p.name!r}: the cracked section's neutral axis "
                             f"({level:.4g} m) crosses it, and a given part cannot be cut: "
                             "describe it by plates")
    scale = sum(weight(p) * p.area for p in parts) * (hi - lo)
    if abs(_first_moment(parts, weight, cracked, level)) > 1e-9 * scale:
        raise ValueError(f"cracked = {cracked!r}: the neutral axis falls on the level of a given "
                         "part of cracking material; describe it by plates")
    return level


def composite_section(parts, reference, cracked=None, torsion_constant=None):
    """The `Section` of a composite (or cracked) cross-section from its parts.

    Parameters
    ----------
    parts : sequence of Plate or Part
        The parts, their levels in one datum (e.g. m above the girder's underside); names differ.
    reference : Material
        The material the transformed properties refer to: the bridge's ``youngs_modulus`` must
        be its E (steel, for a steel-concrete composite girder).
    cracked : {None, "sagging", "hogging"}
        None: every part carries stress. Otherwise the side in tension (bottom for sagging, top
        for hogging), where parts of a material that cracks in tension are left out.
    torsion_constant : float, optional
        J in m⁴ in the reference material's units; default the sum over the parts (see the
        module docstring: open sections only).

    Returns
    -------
    Section
        A, I, J, Ip of the transformed section, the fibre distances of the real geometry (its
        parts that carry stress), and its `Composition` (``section.composition``).
    """
    from vbi_mc.model.bridge import Section

    parts = tuple(parts)
    if not parts:
        raise ValueError("parts must list at least one Plate or Part")
    for i, p in enumerate(parts):
        if not isinstance(p, (Plate, Part)):
            raise ValueError(f"parts[{i}] must be a Plate or a Part, got {type(p).__name__}")
    names = [p.name for p in parts]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(f"part names must differ: {', '.join(dup)} repeated")
    if not isinstance(reference, Material):
        raise ValueError(f"reference must be a Material, got {type(reference).__name__}")
    if cracked is not None and cracked not in CRACKED:
        raise ValueError(f"cracked = {cracked!r} is unknown: allowed None, 'sagging' (bottom in "
                         "tension) or 'hogging' (top in tension)")

    def weight(p):
        return p.material.youngs_modulus / reference.youngs_modulus

    level = None if cracked is None else _neutral_axis(parts, weight, cracked)
    effective = tuple(_effective(parts, cracked, level))
    area = sum(weight(p) * p.area for p in effective)
    y_c = sum(weight(p) * p.area * p.centroid for p in effective) / area
    inertia = sum(weight(p) * (p.inertia + p.area * (p.centroid - y_c) ** 2) for p in effective)
    polar = sum(weight(p) * (p.inertia + p.area * (p.centroid - y_c) ** 2 + p.lateral_inertia
                             + p.area * p.lateral_offset**2) for p in effective)
    if torsion_constant is None:
        # over all parts: cracking in longitudinal bending is not taken to remove the slab's
        # St-Venant stiffness (a cracked section's J would otherwise drop to the girder's)
        j = sum(weight(p) * p.torsion_constant for p in parts)
        rule = ("the sum over all parts of Roark's solid rectangle (plates) and the given "
                "parts' own J, times E/E_ref (an open section)")
        if j <= 0:
            raise ValueError("torsion_constant: the parts give none (no plates and no part's own "
                             "torsion_constant): give the section's J")
    else:
        j, rule = positive("torsion_constant", torsion_constant), "given"
    mass = sum(p.material.density * p.area for p in parts)
    polar_mass = sum(p.material.density * (p.inertia + p.area * (p.centroid - y_c) ** 2
                                           + p.lateral_inertia + p.area * p.lateral_offset**2)
                     for p in parts)
    comp = Composition(
        reference=reference, parts=parts, effective=effective, cracked=cracked, centroid=y_c,
        modular_ratios=tuple({p.material.name: reference.youngs_modulus
                              / p.material.youngs_modulus for p in parts}.items()),
        mass_per_length=mass, polar_mass_per_length=polar_mass, torsion_rule=rule)
    return Section(area, inertia, j, polar_inertia=polar, y_top=comp.top - y_c,
                   y_bottom=y_c - comp.bottom, composition=comp)
