"""Design of experiments: variables, distributions, grid × Monte Carlo, Latin hypercube, Sobol.

Every random draw of a design comes from the campaign seed by the one seed rule of
`vbi_mc.seeds`, so a result never depends on how the work is split between batches, workers or
machines.
"""

from __future__ import annotations

import itertools
import math
import warnings
from dataclasses import dataclass

import numpy as np
import pandas as pd
import scipy.stats
import scipy.stats.qmc

from vbi_mc import seeds

DESIGNS = ("grid_mc", "lhs", "sobol", "nested")


def from_standard_normal(u, distributions):
    """Map standard normals to the given distributions: x_i = F_i⁻¹(Φ(u_i)) (Rosenblatt).

    Parameters
    ----------
    u : array_like (B, m) or (m,)
        Independent standard normals, one column per variable.
    distributions : sequence of m frozen scipy.stats distributions
        (e.g. from `distribution`).

    Returns
    -------
    ndarray, the shape of u
        The upper half is mapped through the survival functions, F⁻¹(Φ(u)) = F̄⁻¹(Φ(−u)), so
        that a far tail (u = 8, Φ(−u) = 6e-16) does not round to the distribution's end.
    """
    u = np.asarray(u, dtype=float)
    flat = np.atleast_2d(u)
    if flat.shape[-1] != len(distributions):
        raise ValueError(f"u has {flat.shape[-1]} columns for {len(distributions)} "
                         "distributions")
    out = np.empty_like(flat)
    for j, dist in enumerate(distributions):
        col = flat[:, j]
        upper = col > 0
        out[~upper, j] = dist.ppf(scipy.stats.norm.cdf(col[~upper]))
        out[upper, j] = dist.isf(scipy.stats.norm.sf(col[upper]))
    return out.reshape(u.shape)


def distribution(spec, where="distribution"):
    """A frozen scipy.stats continuous distribution from ``{"dist": name, **parameters}``."""
    if not isinstance(spec, dict) or "dist" not in spec:
        raise ValueError(f"{where} = {spec!r}: give a table with 'dist' (a scipy.stats "
                         "distribution name) and its parameters, e.g. {dist = \"norm\", loc = 1, "
                         "scale = 0.1}")
    name = spec["dist"]
    family = getattr(scipy.stats, str(name), None)
    if not isinstance(family, scipy.stats.rv_continuous):
        raise ValueError(f"{where}: dist = {name!r} is not a continuous scipy.stats "
                         "distribution (e.g. norm, lognorm, uniform, truncnorm, gumbel_r)")
    params = {k: v for k, v in spec.items() if k != "dist"}
    try:
        # parameters out of a family's domain (a zero scale, say) make scipy warn before it
        # returns NaN quantiles; the NaN is what is reported, in one line below
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore", RuntimeWarning)
            frozen = family(**params)
            q = frozen.ppf([0.001, 0.5, 0.999])
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{where}: parameters {params!r} do not fit scipy.stats.{name}: "
                         f"{exc}") from None
    if not np.all(np.isfinite(q)):
        raise ValueError(f"{where}: scipy.stats.{name}({params}) has no finite quantiles "
                         "(check its parameters)")
    return frozen


@dataclass(frozen=True)
class Variable:
    """An input of the design: a list of grid values, or a distribution to sample."""

    name: str
    values: tuple | None = None
    dist: object = None

    @property
    def is_grid(self):
        return self.values is not None


def grid_values(spec, where, low=-math.inf, high=math.inf, unit="", allow_none=False):
    """Values from a list or ``{start, stop, step}`` (stop included), each checked in range.

    With ``allow_none``, the string "none" may appear in a list and stands for NaN (for dx:
    no second train).
    """
    if isinstance(spec, (int, float)) and not isinstance(spec, bool):
        spec = [spec]
    if isinstance(spec, dict) and set(spec) == {"start", "stop", "step"}:
        start, stop, step = (float(spec[k]) for k in ("start", "stop", "step"))
        if not step > 0 or stop < start:
            raise ValueError(f"{where} = {spec!r}: need step > 0 and stop >= start")
        n = int(math.floor((stop - start) / step + 1e-9)) + 1
        spec = [start + i * step for i in range(n)]
    if not isinstance(spec, list) or not spec:
        raise ValueError(f"{where} = {spec!r}: give a list of values, {{start, stop, step}}, "
                         "or a distribution {dist = ..., ...}")
    out = []
    for v in spec:
        if allow_none and v == "none":
            out.append(math.nan)
            continue
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ValueError(f"{where} = {spec!r}: {v!r} is not a number")
        if not low <= v <= high:
            raise ValueError(f"{where} = {spec!r}: {v!r} is outside the allowed {low:g} .. "
                             f"{high:g}{unit}")
        out.append(float(v))
    return tuple(out)


def design(variables, method="grid_mc", n=1, seed=0):
    """The cases of a design, as a DataFrame with one column per variable.

    Parameters
    ----------
    variables : sequence of Variable
        Grid variables are crossed (every combination); random ones are sampled.
    method : {"grid_mc", "lhs", "sobol", "nested"}
        How the random variables are sampled, ``n`` points per grid cell: independent Monte
        Carlo draws, a Latin hypercube, or a scrambled Sobol sequence (n a power of two is
        best). LHS and Sobol draw one set reused in every grid cell. ``"nested"`` draws n
        independent realisations reused in every grid cell and numbers them (a
        ``realisation`` column): the outer level of `vbi_mc.assess.reliability.life`.
    n : int
    seed : int
    """
    if method not in DESIGNS:
        raise ValueError(f"design = {method!r} is unknown: allowed {', '.join(DESIGNS)}")
    grid = [v for v in variables if v.is_grid]
    rand = [v for v in variables if not v.is_grid]
    rng = seeds.design(seed)
    cells = list(itertools.product(*[v.values for v in grid])) or [()]
    if not rand:
        n = 1
    if rand and method == "nested":
        shared = np.column_stack([v.dist.rvs(size=n, random_state=rng) for v in rand])
    if rand and method in ("lhs", "sobol"):
        engine = (scipy.stats.qmc.LatinHypercube(d=len(rand), seed=rng) if method == "lhs"
                  else scipy.stats.qmc.Sobol(d=len(rand), scramble=True, seed=rng))
        unit = engine.random(n)
        shared = np.column_stack([v.dist.ppf(unit[:, j]) for j, v in enumerate(rand)])
    rows = []
    for cell in cells:
        if rand and method == "grid_mc":
            draws = np.column_stack([v.dist.rvs(size=n, random_state=rng) for v in rand])
        elif rand:
            draws = shared
        else:
            draws = np.zeros((1, 0))
        for k in range(n):
            row = {v.name: val for v, val in zip(grid, cell, strict=True)}
            row.update({v.name: float(draws[k, j]) for j, v in enumerate(rand)})
            rows.append(row if method != "nested" else {**row, "realisation": k})
    names = [v.name for v in variables] + (["realisation"] if method == "nested" else [])
    frame = pd.DataFrame(rows, columns=names)
    frame.insert(0, "case_id", np.arange(len(frame)))
    return frame


def extremes(variables, name):
    """(smallest, largest) value a design variable of that name takes (a distribution's 1e-9
    and 1 − 1e-9 quantiles), or None when the design has no such variable."""
    for v in variables:
        if v.name == name:
            if v.is_grid:
                return min(v.values), max(v.values)
            lo, hi = v.dist.ppf([1e-9, 1 - 1e-9])
            return float(lo), float(hi)
    return None
