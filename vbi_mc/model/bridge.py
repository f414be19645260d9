"""The simplified 3-D beam model of a girder bridge (paper Section 3.1).

A `Bridge` is a straight line of beam elements with segment-wise constant `Section` properties and
three DOFs per node (v, θ, φ; see `vbi_mc.model.elements`). It assembles the global stiffness and
mass, applies the supports, builds Rayleigh damping and solves the modal problem. It also builds the
output rows (deflection, torsion, moment, stress at any x) that the solver and `Response` use.

Conventions: x runs from the first node (the first support of the built-in bridges); v is positive
downward; a track's eccentricity e is its signed transverse distance from the girder axis, and the
rail deflection under it is v + e·φ; the sagging moment is M = -EI·v'' (positive when the bottom
fibre is in tension).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.linalg

from vbi_mc.checks import non_negative, positive
from vbi_mc.model import elements
from vbi_mc.model.damping import RayleighCoefficients

SUPPORT_KINDS = {
    # restrained DOFs at a support, as offsets into the node's (v, θ, φ)
    "fork": (0, 2),          # the paper's condition: v and φ restrained, θ free
    "clamped": (0, 1, 2),
    "pin": (0,),             # v only: the girder may twist on this support
}

_NODE_TOL = 1e-6  # m; supports and points must sit on nodes within this distance


# Section field -> (unit of its key in a campaign file, required, what it is): the one list of
# the section's parameters, from which the campaign schema and its key reference are made
SECTION_FIELDS = {
    "area": ("m2", True, "cross-section area A, for the mass per length"),
    "inertia": ("m4", True, "second moment of area I (vertical bending)"),
    "torsion_constant": ("m4", True, "St-Venant torsion constant J"),
    "polar_inertia": ("m4", False, "polar second moment Ip for the torsional mass (default J)"),
    "y_top": ("m", False, "centroid to top fibre (default sqrt(3I/A))"),
    "y_bottom": ("m", False, "centroid to bottom fibre (default sqrt(3I/A))"),
}


def section_key(name):
    """The campaign-file key of a `Section` field: its name and unit (``area_m2``)."""
    return f"{name}_{SECTION_FIELDS[name][0]}"


@dataclass(frozen=True)
class Section:
    """Cross-section properties of a bridge segment.

    Parameters
    ----------
    area : float
        Cross-section area A in m², used for the mass per length ρA.
    inertia : float
        Second moment of area I about the horizontal centroidal axis in m⁴ (vertical bending).
    torsion_constant : float
        St-Venant torsion constant J in m⁴.
    polar_inertia : float, optional
        Polar second moment of area Ip in m⁴ for the torsional mass ρ·Ip. Default: J. For closed
        box girders Iy + Iz is of the order of J (the paper's sections give torsion frequencies
        near the 30 Hz it reports with this choice); for open sections give it explicitly.
    y_top, y_bottom : float, optional
        Distances in m from the centroid to the top and bottom fibres, for the flexure formula.
        Default: half the depth of the solid rectangle with the same A and I, √(3I/A).
    composition : vbi_mc.model.composite.Composition, optional
        The parts and materials of a composite or cracked section (made by
        `vbi_mc.model.composite.composite_section`): A, I, J, Ip are then those of the
        transformed section in the reference material's units, the mass comes from the parts'
        own densities (not the bridge's), and a fibre's stress is in its own material.
    """

    area: float
    inertia: float
    torsion_constant: float
    polar_inertia: float | None = None
    y_top: float | None = None
    y_bottom: float | None = None
    composition: object = None

    def __post_init__(self):
        for name in ("area", "inertia", "torsion_constant"):
            object.__setattr__(self, name, positive(f"Section.{name}", getattr(self, name)))
        default_y = math.sqrt(3.0 * self.inertia / self.area)
        defaults = {"polar_inertia": self.torsion_constant, "y_top": default_y,
                    "y_bottom": default_y}
        for name, default in defaults.items():
            value = getattr(self, name)
            value = default if value is None else positive(f"Section.{name}", value)
            object.__setattr__(self, name, value)

    @classmethod
    def from_keys(cls, keys):
        """A section from a mapping of campaign-file keys (`section_key`: ``area_m2``, ...)."""
        return cls(**{name: keys.get(section_key(name)) for name in SECTION_FIELDS})

    def mass_per_length(self, density):
        """kg/m: ρ·A, or a composite section's parts' own Σ ρ·A (``density`` unused)."""
        return density * self.area if self.composition is None else \
            self.composition.mass_per_length

    def polar_mass_per_length(self, density):
        """kg·m²/m: ρ·Ip, or a composite section's parts' own rotatory inertia."""
        return density * self.polar_inertia if self.composition is None else \
            self.composition.polar_mass_per_length

    def stress_factor(self, fibre):
        """E_fibre / E of the section's properties: 1, or a composite fibre's material ratio
        (0 in a cracked part), so that σ = factor · (−M·y/I) is in the fibre's material."""
        return 1.0 if self.composition is None else self.composition.fibre(fibre)[1]


@dataclass(frozen=True)
class Modes:
    """Natural modes of a bridge.

    Attributes
    ----------
    frequencies : ndarray (n,)
        Natural frequencies in Hz, ascending.
    shapes : ndarray (n_dof, n)
        Mass-normalised mode shapes over all DOFs (restrained DOFs are zero).
    kinds : tuple of str
        ``"bending"`` or ``"torsion"``, from where the mode's kinetic energy lies.
    torsion_fraction : ndarray (n,)
        Share of each mode's modal mass in the torsional DOFs.
    """

    frequencies: np.ndarray
    shapes: np.ndarray
    kinds: tuple
    torsion_fraction: np.ndarray

    def to_frame(self):
        import pandas as pd

        return pd.DataFrame({"mode": np.arange(1, len(self.frequencies) + 1),
                             "frequency_hz": self.frequencies, "kind": list(self.kinds),
                             "torsion_fraction": self.torsion_fraction})


class Bridge:
    """A straight girder of beam elements with segment-wise constant sections.

    Parameters
    ----------
    element_lengths : sequence of float
        Lengths in m of the elements, from x = 0 along the bridge.
    sections : Section or sequence of Section
        One section for every element, or one section for all of them.
    supports : sequence
        Support positions in m (each on a node); an entry may also be ``(x, kind)`` with kind in
        ``"fork"`` (default: v and φ restrained, θ free, the paper's condition), ``"clamped"``
        or ``"pin"`` (v only).
    youngs_modulus : float
        E in Pa.
    poisson_ratio : float
        ν, giving the shear modulus G = E / (2(1 + ν)).
    density : float
        Mass density ρ in kg/m³ of the structure (smeared).
    damping_ratio : float
        Damping ratio ξ: in every mode (``damping_model="modal"``), or the Rayleigh damping
        matched at ``damping_frequencies``.
    tracks : sequence of float
        Eccentricity in m of each track centreline from the girder axis (signed).
    points : dict, optional
        Output points, label → x in m (for example ``{"A": 12.5}``).
    damping_frequencies : (float, float), optional
        Rayleigh damping: the two frequencies in Hz at which the damping ratio is exact.
        Default: the first bending and the first torsional mode, so that both families the
        passages excite are damped as specified; in between the ratio is lower, beyond it grows.
    name : str, optional
    non_structural_mass : float
        Mass per length in kg/m carried but not stiffening (ballast, track, parapets), added to
        ρA on every element.
    non_structural_polar_mass : float
        Its rotatory inertia per length in kg·m²/m, added to ρ·Ip (e.g. m·B²/12 for a mass
        spread evenly over a deck of width B).
    damping_model : {"rayleigh", "modal"}
        ``"rayleigh"``: C = a·M + b·K (the paper's); ``"modal"``: the same ratio in every mode,
        as EN 1991-2 §6.4.6.3.1 means its damping values.
    """

    DAMPING_MODELS = ("rayleigh", "modal")

    def __init__(self, element_lengths, sections, supports, youngs_modulus, poisson_ratio, density,
                 damping_ratio=0.0, tracks=(0.0,), points=None, damping_frequencies=None,
                 name="bridge", non_structural_mass=0.0, non_structural_polar_mass=0.0,
                 damping_model="rayleigh"):
        lengths = np.atleast_1d(np.asarray(element_lengths, dtype=float))
        if lengths.ndim != 1 or lengths.size == 0:
            raise ValueError("element_lengths must be a non-empty sequence of lengths in m")
        bad = np.flatnonzero(~np.isfinite(lengths) | (lengths <= 0))
        if bad.size:
            v = float(lengths[bad[0]])
            raise ValueError(f"element_lengths[{bad[0]}] = {v!r}: every element length must be "
                             "positive (m)")
        if isinstance(sections, Section):
            sections = [sections] * lengths.size
        sections = list(sections)
        if len(sections) != lengths.size:
            raise ValueError(f"sections has {len(sections)} entries but element_lengths has "
                             f"{lengths.size}: give one Section per element or a single Section")
        for i, s in enumerate(sections):
            if not isinstance(s, Section):
                raise ValueError(f"sections[{i}] must be a Section, got {type(s).__name__}")
        self.element_lengths = lengths
        self.sections = tuple(sections)
        self.name = str(name)
        self.youngs_modulus = positive("youngs_modulus", youngs_modulus)
        for i, s in enumerate(sections):
            ref = None if s.composition is None else s.composition.reference
            if ref is not None and not math.isclose(ref.youngs_modulus, self.youngs_modulus,
                                                    rel_tol=1e-9):
                raise ValueError(f"sections[{i}] is transformed to {ref.name!r} (E = "
                                 f"{ref.youngs_modulus:.6g} Pa) but youngs_modulus = "
                                 f"{self.youngs_modulus:.6g} Pa: give the reference's E")
        nu = float(poisson_ratio)
        if not -1.0 < nu < 0.5:
            raise ValueError(f"poisson_ratio must lie in (-1, 0.5), got {nu!r}")
        self.poisson_ratio = nu
        self.density = positive("density", density)
        self.non_structural_mass = non_negative("non_structural_mass", non_structural_mass)
        self.non_structural_polar_mass = non_negative("non_structural_polar_mass",
                                                       non_structural_polar_mass)
        self._check_products()
        if damping_model not in self.DAMPING_MODELS:
            raise ValueError(f"damping_model = {damping_model!r} is unknown: allowed "
                             f"{', '.join(self.DAMPING_MODELS)}")
        self.damping_model = damping_model
        xi = float(damping_ratio)
        if not 0.0 <= xi < 1.0:
            raise ValueError(f"damping_ratio must lie in [0, 1), got {xi!r}")
        self.damping_ratio = xi
        self.nodes = np.concatenate([[0.0], np.cumsum(lengths)])
        self.length = float(self.nodes[-1])
        self.tracks = tuple(float(e) for e in np.atleast_1d(np.asarray(tracks, dtype=float)))
        if not self.tracks or not all(math.isfinite(e) for e in self.tracks):
            raise ValueError(f"tracks must be a non-empty sequence of eccentricities in m, "
                             f"got {tracks!r}")
        self.supports = self._parse_supports(supports)
        self.points = {}
        for label, x in (points or {}).items():
            self.points[str(label)] = self._check_x(x, f"points[{label!r}]")
        if damping_frequencies is not None:
            f1, f2 = (float(f) for f in damping_frequencies)
            if not (0 < f1 and 0 < f2 and f1 != f2):
                raise ValueError("damping_frequencies must be two different positive "
                                 f"frequencies in Hz, got {damping_frequencies!r}")
            damping_frequencies = (f1, f2)
        self.damping_frequencies = damping_frequencies

    # ----------------------------------------------------------------------------- construction
    @classmethod
    def uniform(cls, spans, section, youngs_modulus, poisson_ratio, density, damping_ratio=0.0,
                elements_per_span=20, tracks=(0.0,), points=None, **kwargs):
        """A continuous girder of constant section on fork supports at the span ends.

        Parameters
        ----------
        spans : float or sequence of float
            Span lengths in m.
        elements_per_span : int
            Number of equal elements in each span.

        Mid-span points are labelled ``"S1"``, ``"S2"``, … unless ``points`` is given.
        """
        spans = np.atleast_1d(np.asarray(spans, dtype=float))
        if spans.size == 0 or np.any(~np.isfinite(spans) | (spans <= 0)):
            raise ValueError(f"spans must be positive lengths in m, got {spans.tolist()!r}")
        n = int(elements_per_span)
        if n < 1 or n != elements_per_span:
            raise ValueError(f"elements_per_span must be a positive integer, got "
                             f"{elements_per_span!r}")
        lengths = np.repeat(spans / n, n)
        supports = np.concatenate([[0.0], np.cumsum(spans)])
        if points is None:
            points = {f"S{i + 1}": float(supports[i] + spans[i] / 2) for i in range(spans.size)}
        return cls(lengths, section, supports, youngs_modulus, poisson_ratio, density,
                   damping_ratio=damping_ratio, tracks=tracks, points=points, **kwargs)

    def _check_x(self, x, field="x"):
        x = float(x)
        if not math.isfinite(x) or x < -_NODE_TOL or x > self.length + _NODE_TOL:
            raise ValueError(f"{field} = {x!r} is outside the bridge: allowed 0 <= x <= "
                             f"{self.length:g} m")
        return min(max(x, 0.0), self.length)

    def _node_at(self, x, field):
        i = int(np.argmin(np.abs(self.nodes - x)))
        if abs(self.nodes[i] - x) > _NODE_TOL:
            raise ValueError(f"{field} = {x!r} m is not on a node; nodes lie at "
                             f"{np.round(self.nodes, 4).tolist()}")
        return i

    def _parse_supports(self, supports):
        parsed = []
        for k, entry in enumerate(supports):
            kind = "fork"
            if isinstance(entry, (tuple, list)):
                entry, kind = entry
            if kind not in SUPPORT_KINDS:
                raise ValueError(f"supports[{k}] kind {kind!r} is unknown: allowed "
                                 f"{sorted(SUPPORT_KINDS)}")
            x = self._check_x(entry, f"supports[{k}]")
            parsed.append((self._node_at(x, f"supports[{k}]"), kind))
        if not parsed:
            raise ValueError("supports must list at least one support position in m")
        return tuple(parsed)

    # ----------------------------------------------------------------------------- properties
    @property
    def n_elements(self):
        return self.element_lengths.size

    @property
    def n_dof(self):
        return 3 * self.nodes.size

    @property
    def shear_modulus(self):
        return self.youngs_modulus / (2.0 * (1.0 + self.poisson_ratio))

    def _check_products(self):
        """A finite input can overflow in the element matrices (E·I of 1e300 m⁴ is inf)."""
        e, g, rho = self.youngs_modulus, self.shear_modulus, self.density
        for i, s in enumerate(self.sections):
            elements.check_properties(f"sections[{i}]", (
                ("inertia", s.inertia, "E·I", e * s.inertia),
                ("torsion_constant", s.torsion_constant, "G·J", g * s.torsion_constant),
                ("area", s.area, "ρ·A + non-structural mass",
                 s.mass_per_length(rho) + self.non_structural_mass),
                ("polar_inertia", s.polar_inertia, "ρ·Ip + non-structural polar mass",
                 s.polar_mass_per_length(rho) + self.non_structural_polar_mass)))

    @property
    def support_positions(self):
        return tuple(float(self.nodes[i]) for i, _ in self.supports)

    def section_at(self, x):
        """The section of the element containing x (the right-hand one at a node)."""
        e = int(np.clip(np.searchsorted(self.nodes, self._check_x(x), side="right") - 1, 0,
                        self.n_elements - 1))
        return self.sections[e]

    @cached_property
    def restrained(self):
        """Indices of the restrained DOFs."""
        dofs = sorted({3 * node + k for node, kind in self.supports for k in SUPPORT_KINDS[kind]})
        return np.array(dofs, dtype=int)

    @cached_property
    def free(self):
        mask = np.ones(self.n_dof, dtype=bool)
        mask[self.restrained] = False
        return np.flatnonzero(mask)

    @cached_property
    def element_dofs(self):
        """(n_elements, 6) global DOF indices of every element."""
        first = 3 * np.arange(self.n_elements)
        return first[:, None] + np.arange(6)[None, :]

    @cached_property
    def _assembled(self):
        k = np.zeros((self.n_dof, self.n_dof))
        m = np.zeros((self.n_dof, self.n_dof))
        e_mod, g_mod, rho = self.youngs_modulus, self.shear_modulus, self.density
        for dofs, ell, s in zip(self.element_dofs, self.element_lengths, self.sections,
                                strict=True):
            ke, me = elements.element_matrices(
                e_mod * s.inertia, g_mod * s.torsion_constant,
                s.mass_per_length(rho) + self.non_structural_mass,
                s.polar_mass_per_length(rho) + self.non_structural_polar_mass, ell)
            k[np.ix_(dofs, dofs)] += ke
            m[np.ix_(dofs, dofs)] += me
        return k, m

    @property
    def stiffness(self):
        """Global stiffness over all DOFs (supports not applied), N/m and N·m/rad."""
        return self._assembled[0]

    @property
    def mass(self):
        """Global consistent mass over all DOFs (supports not applied)."""
        return self._assembled[1]

    @cached_property
    def _eig(self):
        f = self.free
        k = self.stiffness[np.ix_(f, f)]
        m = self.mass[np.ix_(f, f)]
        try:
            w2, v = scipy.linalg.eigh(k, m)
        except np.linalg.LinAlgError as exc:
            raise ValueError("the bridge is not a stable structure with these supports "
                             "(add supports or restrain torsion)") from exc
        if w2[0] <= 1e-9 * max(w2[-1], 1.0):
            raise ValueError("the bridge has a rigid-body mode with these supports: add "
                             "supports or restrain torsion at one of them")
        shapes = np.zeros((self.n_dof, w2.size))
        shapes[f] = v
        return np.sqrt(w2), shapes

    def modes(self, n=None):
        """The first ``n`` natural modes (all of them when n is None), as a `Modes`."""
        omega, shapes = self._eig
        if n is None:
            n = omega.size
        elif isinstance(n, bool) or not isinstance(n, (int, np.integer)):
            raise ValueError(f"n = {n!r} must be an integer number of modes")
        if n < 1 or n > omega.size:
            raise ValueError(f"n must lie in 1..{omega.size} (the number of free DOFs), got {n}")
        shapes = shapes[:, :n]
        tors = np.einsum("ij,ij->j", shapes[2::3], (self.mass[2::3, 2::3] @ shapes[2::3]))
        kinds = tuple("torsion" if t > 0.5 else "bending" for t in tors)
        return Modes(omega[:n] / (2 * np.pi), shapes, kinds, tors)

    def frequencies(self, n=None):
        """The first ``n`` natural frequencies in Hz."""
        return self.modes(n).frequencies

    @cached_property
    def rayleigh_coefficients(self):
        """(a, b) of C = a·M + b·K giving ``damping_ratio`` at ``damping_frequencies``: data
        (`vbi_mc.model.damping.RayleighCoefficients`), not a call.

        With modal damping there is no such pair: (0, 0) is returned and `modal_damping`
        gives each mode's coefficient.
        """
        xi = self.damping_ratio
        if xi == 0.0 or self.damping_model == "modal":
            return RayleighCoefficients(0.0, 0.0)
        if self.damping_frequencies is not None:
            w1, w2 = (2 * np.pi * f for f in self.damping_frequencies)
        else:
            m = self.modes()
            bend = [f for f, k in zip(m.frequencies, m.kinds, strict=True) if k == "bending"]
            tors = [f for f, k in zip(m.frequencies, m.kinds, strict=True) if k == "torsion"]
            second = tors[0] if tors else bend[1]
            w1, w2 = 2 * np.pi * bend[0], 2 * np.pi * second
        return RayleighCoefficients(2 * xi * w1 * w2 / (w1 + w2), 2 * xi / (w1 + w2))

    @property
    def damping(self):
        """Damping matrix over all DOFs (supports not applied).

        Rayleigh: a·M + b·K. Modal: M·Φ·diag(2ξω)·Φᵀ·M over all modes, which gives every mode
        the ratio ξ (Φ mass-normalised).
        """
        if self.damping_model == "modal":
            omega, shapes = self._eig
            mp = self.mass @ shapes
            return (mp * (2 * self.damping_ratio * omega)) @ mp.T
        a, b = self.rayleigh_coefficients
        return a * self.mass + b * self.stiffness

    def modal_damping(self, omega):
        """2ξ_n·ω_n of modes of circular frequencies ``omega`` (rad/s): the modal damping term."""
        omega = np.asarray(omega, dtype=float)
        if self.damping_model == "modal":
            return 2 * self.damping_ratio * omega
        a, b = self.rayleigh_coefficients
        return a + b * omega**2

    def modal_damping_ratios(self):
        """Damping ratio ξ_n of every mode."""
        omega = self._eig[0]
        return self.modal_damping(omega) / (2 * omega)

    @cached_property
    def flexibility(self):
        """Static flexibility K⁻¹ over all DOFs (zero rows and columns at restrained DOFs)."""
        f = self.free
        flex = np.zeros((self.n_dof, self.n_dof))
        flex[np.ix_(f, f)] = scipy.linalg.inv(self.stiffness[np.ix_(f, f)])
        return flex

    # ----------------------------------------------------------------------------- geometry
    def locate(self, x, direction=1):
        """Element index and local coordinate ξ of positions x (vectorised, clipped to the deck).

        At an interior node the element ahead of a load moving in ``direction`` (+1 or -1,
        scalar or array broadcast against x) is returned: the curvature of Hermite elements
        jumps at nodes, and choosing by the direction of travel keeps mirrored passages mirrored.
        """
        x = np.asarray(x, dtype=float)
        # positions within round-off of a node are put on it, so that the choice of element
        # does not depend on the last bit of x
        near = np.clip(np.searchsorted(self.nodes, x), 1, self.nodes.size - 1)
        lo, hi = self.nodes[near - 1], self.nodes[near]
        x = np.where(np.abs(x - lo) < 1e-9, lo, np.where(np.abs(x - hi) < 1e-9, hi, x))
        ahead = np.searchsorted(self.nodes, x, side="right") - 1
        behind = np.searchsorted(self.nodes, x, side="left") - 1
        e = np.where(np.asarray(direction) > 0, ahead, behind)
        e = np.clip(e, 0, self.n_elements - 1)
        xi = (x - self.nodes[e]) / self.element_lengths[e]
        return e, np.clip(xi, 0.0, 1.0)

    def track_eccentricity(self, track):
        if isinstance(track, bool) or not isinstance(track, (int, np.integer)) or not (
                0 <= track < len(self.tracks)):
            raise ValueError(f"track = {track!r} is unknown: allowed 0..{len(self.tracks) - 1} "
                             f"(indices into bridge.tracks = {self.tracks})")
        return self.tracks[int(track)]

    def resolve_point(self, where):
        """x in m of a point given as a label of ``points`` or as a position."""
        if isinstance(where, str):
            if where not in self.points:
                raise ValueError(f"point {where!r} is unknown: allowed labels "
                                 f"{sorted(self.points)} or a position 0..{self.length:g} m")
            return self.points[where]
        return self._check_x(where)

    def _sides(self, x):
        """Elements and ξ that meet at x: two at an interior node (for averaging), else one."""
        i = int(np.argmin(np.abs(self.nodes - x)))
        if abs(self.nodes[i] - x) <= _NODE_TOL and 0 < i < self.n_elements:
            return [(i - 1, 1.0), (i, 0.0)]
        e, xi = self.locate(x)
        return [(int(e), float(xi))]

    @staticmethod
    def fibre_height(fibre, section):
        """Height in m above the centroid of a fibre given as "top", "bottom" or a number (or,
        for a composite section, a part's fibre name such as ``"slab_top"``)."""
        if section.composition is not None:
            return section.composition.fibre(fibre)[0]
        if fibre == "bottom":
            return -section.y_bottom
        if fibre == "top":
            return section.y_top
        if isinstance(fibre, (int, float)) and not isinstance(fibre, bool):
            y = float(fibre)
            if not -section.y_bottom <= y <= section.y_top:
                raise ValueError(f"fibre = {y!r} m is outside the section: allowed "
                                 f"{-section.y_bottom:g} .. {section.y_top:g} m above the "
                                 "centroid")
            return y
        raise ValueError(f"fibre = {fibre!r} is unknown: allowed 'top', 'bottom' or a height in m "
                         "above the centroid")

    def output_row(self, where, quantity, track=None, fibre="bottom"):
        """Row over all DOFs giving one response quantity at a point.

        Parameters
        ----------
        where : str or float
            Point label or x in m.
        quantity : {"deflection", "torsion", "moment", "stress"}
            Deflection (m, downward positive; at the centroid, or under ``track``), torsional
            rotation (rad), sagging bending moment (N·m) or longitudinal stress (Pa, tension
            positive) at the ``fibre`` ("top", "bottom", or a height in m above the centroid,
            e.g. a tendon's level): σ = −M·y/I.

        Curvature-based quantities at an interior node are the mean of the two elements meeting
        there; the Hermite element's end curvature is what its stiffness matrix gives from the
        nodal displacements, the method the paper describes for member forces.
        """
        x = self.resolve_point(where)
        e_track = 0.0 if track is None else self.track_eccentricity(track)
        row = np.zeros(self.n_dof)
        sides = self._sides(x)
        for e, xi in sides:
            ell = self.element_lengths[e]
            dofs = self.element_dofs[e]
            s = self.sections[e]
            if quantity == "deflection":
                r = elements.contact_rows(xi, ell, e_track)[0]
            elif quantity == "torsion":
                r = np.zeros(6)
                r[elements.TORSION_DOFS] = elements.linear(xi, ell)[0]
            elif quantity in ("moment", "stress"):
                r = np.zeros(6)
                r[elements.BENDING_DOFS] = -self.youngs_modulus * s.inertia * elements.hermite(
                    xi, ell)[2]
                if quantity == "stress":
                    r *= -self.fibre_height(fibre, s) * s.stress_factor(fibre) / s.inertia
            else:
                raise ValueError(f"quantity = {quantity!r} is unknown: allowed 'deflection', "
                                 "'torsion', 'moment', 'stress'")
            row[dofs] += r / len(sides)
        row[self.restrained] = 0.0
        return row

    def __repr__(self):
        return (f"Bridge({self.name!r}, length={self.length:g} m, elements={self.n_elements}, "
                f"supports={list(self.support_positions)}, tracks={list(self.tracks)})")
