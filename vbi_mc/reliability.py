"""Reliability statistics of a campaign's passages.

For a limit, a passage *exceeds* when its utilisation is above 1. From k exceedances in n
passages: p̂ = k/n with an exact (Clopper-Pearson) or Wilson 95 % interval, the reliability index
β = −Φ⁻¹(p̂) (and its interval from the interval of p), the coefficient of variation
√((1 − p)/(n·p)) of the crude Monte Carlo estimate and the number of passages that would bring it
to a target CoV. The probability is over the campaign's design: grid cells are weighted
equally, so it is "per passage of the studied mix", not per passage of a traffic.

For a peak quantity, a GEV (or Gumbel) distribution is fitted by maximum likelihood
(`scipy.stats.genextreme`, whose shape c is −ξ) and return levels z_m = F⁻¹(1 − 1/m) are the
values exceeded on average once in m passages.

The binomial interval assumes independent samples: it holds for grid × Monte Carlo designs, not
for Latin hypercube or Sobol designs, where the rows carry a note.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import scipy.stats

RETURN_PERIODS = (100, 10_000, 1_000_000)


def exceedance(values, threshold=1.0, confidence=0.95, method="exact", target_cov=0.1):
    """Probability that ``values`` exceed ``threshold``, with its interval and derived figures.

    Returns a dict: n, k, p, p_low, p_high, beta, beta_low, beta_high, cov, n_for_target_cov.
    """
    if method not in ("exact", "wilson"):
        raise ValueError(f"method = {method!r} is unknown: allowed 'exact', 'wilson'")
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    n = int(v.size)
    if n == 0:
        raise ValueError("no finite values to estimate an exceedance probability from")
    k = int(np.count_nonzero(v > threshold))
    ci = scipy.stats.binomtest(k, n).proportion_ci(confidence_level=confidence, method=method)
    p = k / n
    cov = math.sqrt((1 - p) / (n * p)) if p > 0 else math.inf
    # with no exceedance yet, plan with the interval's upper end
    p_plan = p if p > 0 else ci.high
    needed = math.ceil((1 - p_plan) / (p_plan * target_cov**2)) if 0 < p_plan < 1 else 0
    return dict(n=n, k=k, p=p, p_low=ci.low, p_high=ci.high,
                beta=float(scipy.stats.norm.isf(p)), beta_low=float(scipy.stats.norm.isf(ci.high)),
                beta_high=float(scipy.stats.norm.isf(ci.low)), cov=cov,
                n_for_target_cov=needed)


MIN_FIT = 30          # fewer peaks than this give no extreme-value fit
MAX_SHAPE = 0.5       # |c| beyond this is not trusted: the Gumbel fit is used instead


def fit_extreme(peaks, kind="gev"):
    """Maximum-likelihood fit of peaks: ("gev", c, loc, scale) or ("gumbel", 0, loc, scale).

    The GEV fit starts from the Gumbel one; a fitted shape with |c| > 0.5 (a tail no peak
    sample of this size can support) falls back to Gumbel, marked "gumbel (gev rejected)".
    Returns None with fewer than `MIN_FIT` finite, non-constant peaks.
    """
    if kind not in ("gev", "gumbel"):
        raise ValueError(f"kind = {kind!r} is unknown: allowed 'gev', 'gumbel'")
    x = np.asarray(peaks, dtype=float)
    x = x[np.isfinite(x)]
    if x.size < MIN_FIT or np.ptp(x) == 0:
        return None
    loc, scale = scipy.stats.gumbel_r.fit(x)
    if kind == "gumbel":
        return ("gumbel", 0.0, float(loc), float(scale))
    c, gloc, gscale = scipy.stats.genextreme.fit(x, 0.0, loc=loc, scale=scale)
    if not abs(c) <= MAX_SHAPE:
        return ("gumbel (gev rejected)", 0.0, float(loc), float(scale))
    return ("gev", float(c), float(gloc), float(gscale))


def return_level(fit, m):
    """The value exceeded on average once in m passages under a fit of `fit_extreme`."""
    if fit is None:
        return math.nan
    kind, c, loc, scale = fit
    q = 1.0 - 1.0 / m
    if kind == "gev":
        return float(scipy.stats.genextreme.ppf(q, c, loc, scale))
    return float(scipy.stats.gumbel_r.ppf(q, loc, scale))


def limit_table(runs, design="grid_mc", confidence=0.95, method="exact", target_cov=0.1,
                by=None):
    """Exceedance statistics of every ``limit_<key>_utilisation`` column of a runs table.

    Parameters
    ----------
    runs : DataFrame
    design : str
        The campaign's design; LHS/Sobol rows get a note on the interval.
    by : str or list of str, optional
        Group the statistics by input columns (e.g. "speed_kmh").
    """
    cols = [c for c in runs.columns if c.startswith("limit_") and c.endswith("_utilisation")]
    groups = [((), runs)] if by is None else list(runs.groupby(by))
    rows = []
    for key, frame in groups:
        for c in cols:
            util = frame[c].to_numpy(dtype=float)
            if not np.isfinite(util).any():
                continue            # the check does not apply (e.g. no vehicle in this model)
            stats = exceedance(util, 1.0, confidence, method, target_cov)
            fit = fit_extreme(util)
            row = {}
            if by is not None:
                keys = key if isinstance(key, tuple) else (key,)
                row.update(dict(zip([by] if isinstance(by, str) else by, keys, strict=True)))
            row.update(limit=c.removeprefix("limit_").removesuffix("_utilisation"),
                       max_utilisation=float(np.nanmax(util)), **stats)
            for m in RETURN_PERIODS:
                row[f"utilisation_return_{m}"] = return_level(fit, m)
            row["interval_note"] = ("" if design == "grid_mc" else
                                    "binomial interval assumes independent samples; not valid "
                                    f"for a {design} design")
            rows.append(row)
    return pd.DataFrame(rows)


def quantity_table(runs, thresholds, confidence=0.95, method="exact", target_cov=0.1):
    """Exceedance statistics of chosen quantities above chosen thresholds.

    Parameters
    ----------
    thresholds : dict
        column of ``runs`` → threshold in the column's unit.
    """
    rows = []
    for col, thr in thresholds.items():
        if col not in runs:
            raise ValueError(f"quantity {col!r} is not a column of the results; e.g. "
                             f"{[c for c in runs.columns if c.startswith('defl_')][:3]}")
        x = runs[col].to_numpy(dtype=float)
        stats = exceedance(x, float(thr), confidence, method, target_cov)
        fit = fit_extreme(x)
        row = dict(quantity=col, threshold=float(thr), max=float(np.nanmax(x)), **stats)
        if fit is not None:
            kind, c, loc, scale = fit
            tail = (scipy.stats.genextreme.sf(thr, c, loc, scale) if kind == "gev"
                    else scipy.stats.gumbel_r.sf(thr, loc, scale))
            row["p_fitted"] = float(tail)
        else:
            row["p_fitted"] = math.nan
        rows.append(row)
    return pd.DataFrame(rows)


PEAK_PREFIXES = ("defl_", "torsion_", "acc_", "deck_twist", "twist_uic", "body_acc",
                 "unloading_ratio", "stress_range_max_", "damage_")


def peak_table(runs, kind="gev"):
    """Distribution of every peak quantity: mean, std, quantiles, fit and return levels."""
    rows = []
    for c in runs.columns:
        if not c.startswith(PEAK_PREFIXES):
            continue
        x = runs[c].to_numpy(dtype=float)
        fit = fit_extreme(x, kind)
        row = dict(quantity=c, n=int(np.isfinite(x).sum()), mean=float(np.nanmean(x)),
                   std=float(np.nanstd(x)), p50=float(np.nanquantile(x, 0.5)),
                   p95=float(np.nanquantile(x, 0.95)), max=float(np.nanmax(x)),
                   fit=None if fit is None else fit[0],
                   shape_c=None if fit is None else fit[1],
                   loc=None if fit is None else fit[2], scale=None if fit is None else fit[3])
        for m in RETURN_PERIODS:
            row[f"return_{m}"] = return_level(fit, m)
        rows.append(row)
    return pd.DataFrame(rows)
