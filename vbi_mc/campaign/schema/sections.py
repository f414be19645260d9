"""The [bridge] tables of sections as engineers describe them: [bridge.materials.<name>],
[bridge.section_types.<name>] (plain, or composite by its [[...parts]]) and
[[bridge.section_map]] (``{from_m, to_m, section}`` ranges instead of one table per element).

`section_types` turns the validated tables into the model's sections
(`vbi_mc.model.composite.composite_section` for composite ones), with the campaign's factors on
E and ρ applied to every material, so that a transformed section keeps its modular ratios and
the bridge's E stays its reference material's.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

from pydantic import Field, Strict, model_validator

from vbi_mc.campaign.schema.values import (
    LIMITS,
    NonNegative,
    Number,
    Positive,
    Table,
    bounded_list,
    excerpt,
)
from vbi_mc.model.bridge import SECTION_FIELDS, Section, section_key
from vbi_mc.model.composite import CRACKED, Material, Part, Plate, composite_section
from vbi_mc.model.section_map import sections_along

Name = Annotated[str, Strict(), Field(pattern=r"^[A-Za-z0-9_]+$", max_length=60)]


class MaterialTable(Table):
    youngs_modulus_Pa: Positive
    density_kg_m3: Positive
    cracks_in_tension: Annotated[bool, Strict()] = False


PLATE_KEYS = ("width_m", "depth_m", "bottom_m")
GIVEN_KEYS = ("area_m2", "centroid_m")


class PartTable(Table):
    """A plate (width_m, depth_m, bottom_m) or a given part (area_m2, centroid_m, ...)."""

    name: Name
    material: Name
    width_m: Positive | None = None
    depth_m: Positive | None = None
    bottom_m: Number | None = None
    area_m2: Positive | None = None
    centroid_m: Number | None = None
    inertia_m4: NonNegative | None = None
    top_m: Number | None = None
    lateral_inertia_m4: NonNegative | None = None
    torsion_constant_m4: NonNegative | None = None
    lateral_offset_m: Number = 0.0

    @model_validator(mode="after")
    def _plate_or_given(self):
        given = self.model_fields_set - {"name", "material", "lateral_offset_m"}
        if self.width_m is not None or self.depth_m is not None:
            missing = [k for k in PLATE_KEYS if getattr(self, k) is None]
            extra = sorted(given - set(PLATE_KEYS))
            if missing or extra:
                raise ValueError(f"part {self.name!r}: a plate has width_m, depth_m and bottom_m"
                                 + (f" (missing {', '.join(missing)})" if missing else "")
                                 + (f", not {', '.join(extra)}" if extra else ""))
        elif any(getattr(self, k) is None for k in GIVEN_KEYS):
            raise ValueError(f"part {self.name!r}: give a plate (width_m, depth_m, bottom_m) "
                             "or a given part (area_m2, centroid_m; optional inertia_m4, "
                             "bottom_m and top_m, lateral_inertia_m4, torsion_constant_m4)")
        return self

    def part(self, material):
        """The model's `Plate` or `Part`."""
        if self.width_m is not None:
            return Plate(self.name, material, self.width_m, self.depth_m, self.bottom_m,
                         lateral_offset=self.lateral_offset_m)
        return Part(self.name, material, self.area_m2, self.centroid_m,
                    inertia=self.inertia_m4 or 0.0, bottom=self.bottom_m, top=self.top_m,
                    lateral_inertia=self.lateral_inertia_m4 or 0.0,
                    lateral_offset=self.lateral_offset_m,
                    torsion_constant=self.torsion_constant_m4 or 0.0)


PLAIN_KEYS = tuple(section_key(n) for n in SECTION_FIELDS)
COMPOSITE_KEYS = ("parts", "reference", "cracked")


class SectionTypeTable(Table):
    """A named section: plain (the [[bridge.sections]] keys) or composite (parts)."""

    parts: bounded_list(PartTable, 1, 50) | None = None
    reference: Name | None = None
    cracked: Literal[CRACKED] | None = None
    area_m2: Positive | None = None
    inertia_m4: Positive | None = None
    torsion_constant_m4: Positive | None = None
    polar_inertia_m4: Positive | None = None
    y_top_m: Positive | None = None
    y_bottom_m: Positive | None = None

    @model_validator(mode="after")
    def _plain_or_composite(self):
        given = self.model_fields_set
        if self.parts is not None:
            wrong = sorted(given & (set(PLAIN_KEYS) - {"torsion_constant_m4"}))
            if wrong:
                raise ValueError(f"a composite section (parts) takes its {', '.join(wrong)} "
                                 "from the parts: give parts, reference, cracked and optionally "
                                 "torsion_constant_m4")
            if self.reference is None:
                raise ValueError("a composite section needs reference: the material whose E "
                                 "the transformed properties refer to (the bridge's E)")
            return self
        if given & {"reference", "cracked"}:
            raise ValueError("reference and cracked belong to a composite section: give its "
                             "parts too")
        missing = [section_key(n) for n, (_, required, _) in SECTION_FIELDS.items()
                   if required and getattr(self, section_key(n)) is None]
        if missing:
            raise ValueError(f"a plain section needs {', '.join(missing)} (or give parts: a "
                             "composite section)")
        return self

    @property
    def is_composite(self):
        return self.parts is not None


class SectionMapEntry(Table):
    from_m: Annotated[float, Strict(), Field(ge=0, allow_inf_nan=False)]
    to_m: Positive
    section: Name


SectionTypes = Annotated[dict[Name, SectionTypeTable], Field(min_length=1, max_length=100)]
Materials = Annotated[dict[Name, MaterialTable], Field(min_length=1, max_length=20)]
SectionMap = bounded_list(SectionMapEntry, 1, LIMITS["elements"])


def _material(materials, name, where, e_factor, rho_factor):
    if name not in (materials or {}):
        raise ValueError(f"{where} = {excerpt(name)} is unknown: allowed "
                         f"{', '.join(map(repr, sorted(materials or {}))) or 'none'} "
                         "([bridge.materials.<name>])")
    m = materials[name]
    return Material(name, m.youngs_modulus_Pa, m.density_kg_m3,
                    m.cracks_in_tension).scaled(e_factor, rho_factor)


def section_of(name, table, materials, e_factor=1.0, rho_factor=1.0):
    """The model's `Section` of a section type (a composite one's materials scaled)."""
    if not table.is_composite:
        return Section.from_keys(table.model_dump())
    where = f"[bridge.section_types.{name}]"
    parts = [p.part(_material(materials, p.material, f"{where} part {p.name!r} material",
                              e_factor, rho_factor)) for p in table.parts]
    ref = _material(materials, table.reference, f"{where} reference", e_factor, rho_factor)
    try:
        return composite_section(parts, ref, cracked=table.cracked,
                                 torsion_constant=table.torsion_constant_m4)
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}") from None


def reference_modulus(bridge):
    """The E the sections of a `BridgeTable` refer to: [bridge] youngs_modulus_Pa, or the
    reference material of its composite sections (all of them the same)."""
    refs = {t.reference for t in (bridge.section_types or {}).values() if t.is_composite}
    moduli = {bridge.materials[r].youngs_modulus_Pa for r in refs if r in (bridge.materials or {})}
    if len(moduli) > 1:
        raise ValueError(f"the composite section types refer to materials of different E "
                         f"({', '.join(sorted(refs))}): one bridge has one reference E")
    if bridge.youngs_modulus_Pa is not None:
        for e in moduli:
            if not math.isclose(e, bridge.youngs_modulus_Pa, rel_tol=1e-9):
                raise ValueError(f"youngs_modulus_Pa = {bridge.youngs_modulus_Pa:g} Pa differs "
                                 f"from the composite sections' reference material's E = {e:g} "
                                 "Pa: the bridge's E is the reference's (or leave it out)")
        return bridge.youngs_modulus_Pa
    return next(iter(moduli), None)


def section_types(bridge, e_factor=1.0, rho_factor=1.0):
    """Name → the model's section of every [bridge.section_types] table."""
    return {name: section_of(name, t, bridge.materials, e_factor, rho_factor)
            for name, t in (bridge.section_types or {}).items()}


def mapped_sections(bridge, e_factor=1.0, rho_factor=1.0):
    """The section of every element of a bridge table with a [[bridge.section_map]]."""
    ranges = [(r.from_m, r.to_m, r.section) for r in bridge.section_map]
    return sections_along(bridge.element_lengths_m, ranges,
                          section_types(bridge, e_factor, rho_factor),
                          where="[[bridge.section_map]]")


def check(bridge):
    """The section keys of an inline `BridgeTable`: sections or a section map (with its types),
    every composite section buildable, one reference E. Raises ValueError (one line)."""
    if bridge.section_map is None:
        if bridge.sections is None:
            raise ValueError("an inline bridge needs sections, or section_types with a "
                             "section_map")
        if bridge.section_types is not None or bridge.materials is not None:
            raise ValueError("section_types and materials are used by a section_map: give "
                             "[[bridge.section_map]], or [[bridge.sections]] alone")
        return
    if bridge.sections is not None:
        raise ValueError("give either sections (one table, or one per element) or "
                         "section_map with section_types, not both")
    if bridge.section_types is None:
        raise ValueError("section_map names section types: give [bridge.section_types.<name>]")
    mapped_sections(bridge)
    e = reference_modulus(bridge)
    plain = any(not t.is_composite for t in bridge.section_types.values())
    if e is None or (plain and bridge.density_kg_m3 is None):
        raise ValueError("an inline bridge with plain sections needs youngs_modulus_Pa and "
                         "density_kg_m3 (only composite sections take them from their "
                         "materials)")


def notes(bridge):
    """What the run states about the section types of a `BridgeTable`: each composite's
    reference, modular ratios, neutral axis and torsion constant rule; a plain type's default
    fibre distances and polar inertia."""
    out = []
    for name, t in (bridge.section_types or {}).items():
        where = f"[bridge.section_types.{name}]"
        if not t.is_composite:
            if t.y_top_m is None or t.y_bottom_m is None:
                out.append(f"{where}: fibre distances not given: sqrt(3I/A) = "
                           f"{math.sqrt(3 * t.inertia_m4 / t.area_m2):.3f} m")
            if t.polar_inertia_m4 is None:
                out.append(f"{where}: polar_inertia_m4 not given: J is used for the torsional "
                           "mass")
            continue
        c = section_of(name, t, bridge.materials).composition
        ratios = ", ".join(f"n = {n:.4g} for {m!r}" for m, n in c.modular_ratios
                           if m != c.reference.name)
        out.append(f"{where}: transformed to {c.reference.name!r} (E = "
                   f"{c.reference.youngs_modulus:.4g} Pa){': ' + ratios if ratios else ''}; "
                   f"{'cracked (' + c.cracked + ')' if c.cracked else 'uncracked'}, neutral "
                   f"axis at {c.centroid:.4g} m; mass {c.mass_per_length:.5g} kg/m from the "
                   f"parts; torsion constant {c.torsion_rule}")
    return out
