"""A section map: which section each stretch of the girder has, by x-ranges.

Engineers describe a girder's sections as stretches (``0–25.5 m: span section, 25.5–34.5 m:
support section, ...``), not element by element. `sections_along` turns such a map into the one
section per element that `vbi_mc.model.bridge.Bridge` takes, after checking that the ranges cover
the girder from 0 to its length without gap or overlap, that each range's ends lie on element
boundaries (nodes) and that every named section exists.
"""

from __future__ import annotations

import numpy as np

_TOL = 1e-6   # m; a range end within this distance of a node is on it (as supports are)


def _nearest_nodes(nodes, x):
    i = int(np.searchsorted(nodes, x))
    near = sorted({float(nodes[j]) for j in (i - 1, i) if 0 <= j < nodes.size})
    return " and ".join(f"{v:g}" for v in near)


def sections_along(element_lengths, ranges, types=None, where="section_map"):
    """One section per element from x-ranges.

    Parameters
    ----------
    element_lengths : sequence of float
        Element lengths in m from x = 0.
    ranges : sequence
        ``(from_m, to_m, section)`` triples (or mappings with those keys), in order along the
        girder; ``section`` is a `Section`, or a name of ``types``.
    types : dict, optional
        Name → section, for ranges that name their section.
    where : str
        How the map is named in messages (``"[[bridge.section_map]]"`` in a campaign file).

    Returns
    -------
    list
        The section of every element.
    """
    lengths = np.asarray(element_lengths, dtype=float)
    nodes = np.concatenate([[0.0], np.cumsum(lengths)])
    types = types or {}
    entries = [(r["from_m"], r["to_m"], r["section"]) if isinstance(r, dict) else tuple(r)
               for r in ranges]
    if not entries:
        raise ValueError(f"{where} is empty: give ranges (from_m, to_m, section) covering "
                         f"0 .. {nodes[-1]:g} m")
    out = []
    expected = 0.0
    for k, entry in enumerate(entries):
        label = f"{where} #{k + 1}"
        if len(entry) != 3:
            raise ValueError(f"{label} = {entry!r}: give (from_m, to_m, section)")
        lo, hi, section = entry
        lo, hi = float(lo), float(hi)
        if not hi > lo:
            raise ValueError(f"{label} to_m = {hi:g} m must exceed from_m = {lo:g} m")
        if abs(lo - expected) > _TOL:
            what = "a gap" if lo > expected else "an overlap"
            raise ValueError(f"{label} from_m = {lo:g} m leaves {what} after "
                             f"{expected:g} m: each range starts where the one before ends "
                             "(the first at 0)")
        if hi > nodes[-1] + _TOL:
            raise ValueError(f"{label} to_m = {hi:g} m is beyond the girder's end: allowed up "
                             f"to {nodes[-1]:g} m")
        for key, x in (("from_m", lo), ("to_m", hi)):
            if np.min(np.abs(nodes - x)) > _TOL:
                raise ValueError(f"{label} {key} = {x:g} m is not on an element boundary: the "
                                 f"nearest nodes are at {_nearest_nodes(nodes, x)} m")
        if isinstance(section, str):
            if section not in types:
                raise ValueError(f"{label} section = {section!r} is unknown: allowed "
                                 f"{', '.join(map(repr, sorted(types))) or 'none defined'}")
            section = types[section]
        first = int(np.argmin(np.abs(nodes - lo)))
        last = int(np.argmin(np.abs(nodes - hi)))
        out += [section] * (last - first)
        expected = hi
    if abs(expected - nodes[-1]) > _TOL:
        raise ValueError(f"{where} ends at {expected:g} m: the ranges must reach the girder's "
                         f"end at {nodes[-1]:g} m")
    return out
