"""Reliability statistics of a campaign's passages, per design case.

Design cases and random inputs
------------------------------
Speeds, dx, trains, models and parameter grids are *design* variables: every probability is
conditional on one combination of them (a design case). Track profiles and distributed
parameters are *random*: they make the samples of a case. Tables here take the design columns
explicitly (``by=`` / ``design_columns=``) and the random columns (default: the track-quality
columns ``track<i>_sigma_d1_m`` that a campaign writes whenever a profile entered the solve,
and uncertain-parameter columns that vary within a case; see `case_table`). A case without
random input is *deterministic*: it is reported as a value and a pass/fail, never as a
probability.

Per case, for a quantity and a threshold, a passage *exceeds* when its value is strictly above
the threshold (a utilisation above 1). From k exceedances in n passages: p̂ = k/n with an exact
(Clopper-Pearson) or Wilson interval, β = −Φ⁻¹(p̂) with the interval of p mapped through it,
the crude Monte Carlo CoV √((1 − p)/(n p)) and the passages for a target CoV.

Pooling (total probability theorem)
-----------------------------------
Only when design variables are given weights (a speed distribution on the grid, a traffic mix):
P = Σ_c w_c p_c over the cases, per model (never across models). Intervals (`pool`):

* ``"jeffreys"`` (default): the p_c independent with their Jeffreys posteriors
  Beta(k + ½, n − k + ½) (subset-simulation rows: lognormal with their CoV), the interval the
  equal-tailed quantiles of Σ w_c p_c over Monte Carlo draws of that mixture (seeded).
* ``"bonferroni"``: each case's exact interval at level 1 − α/m (m random cases) combined
  with the weights; P is increasing in every p_c, so the coverage is at least 1 − α.

Per year and per reference period (EN 1990 Annex C, C.6)
--------------------------------------------------------
With n independent passages a year P₁ = 1 − (1 − p)ⁿ (computed as −expm1(n·log1p(−p))); with
independent years Φ(β_T) = Φ(β₁)^T, i.e. P_T = 1 − (1 − P₁)^T; intervals map monotonically.

The binomial intervals assume independent samples: they hold for grid × Monte Carlo designs,
not for Latin hypercube or Sobol designs, where the rows carry a note.
"""
from __future__ import annotations

import math

import numpy as np
import pandas as pd
import scipy.optimize
import scipy.stats

from vbi_mc import seeds
from vbi_mc.assess import columns as colname

DESIGN_COLUMNS = ("model", "train", "speed_kmh", "dx_m")   # a campaign's usual design columns
POOL_METHODS = ("jeffreys", "bonferroni")
WEIGHT_KEYS = {"speeds_kmh": "speed_kmh", "trains": "train"}   # TOML key → design column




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


# ----------------------------------------------------------------------------- design cases


def design_columns(runs, candidates=DESIGN_COLUMNS):
    """The usual design columns present in a runs table (a default for ``by=``).

    Grid parameters (``bridge.damping_ratio = [0.01, 0.02]`` and the like) are design columns
    too, but only the campaign knows it: add them.
    """
    return [c for c in candidates if c in runs.columns]


def random_input_columns(runs):
    """The columns that say a random track profile entered a passage's solve."""
    return [c for c in runs.columns if colname.is_track_sigma(c)]


def by_list(by):
    if by is None:
        return []
    return [by] if isinstance(by, str) else list(by)


def design_groups(runs, by):
    """(design values as a dict, rows) per design case; NaN (no second train) is a value."""
    cols = by_list(by)
    missing = [c for c in cols if c not in runs.columns]
    if missing:
        raise ValueError(f"design column(s) {missing} are not columns of the results; e.g. "
                         f"{design_columns(runs)}")
    if not cols:
        return [({}, runs)]
    out = []
    for key, frame in runs.groupby(cols, dropna=False, sort=True):
        keys = key if isinstance(key, tuple) else (key,)
        out.append((dict(zip(cols, keys, strict=True)), frame))
    return out


def _is_random(frame, random_cols, varying):
    """A case is random if a random column has a value, or an inferred parameter varies."""
    return (any(frame[c].notna().any() for c in random_cols if c in frame)
            or any(frame[c].nunique(dropna=True) > 1 for c in varying))


def _case_row(values, threshold, random, confidence, method, target_cov):
    """Statistics of one case and one quantity: a probability, or a deterministic value."""
    v = values[np.isfinite(values)]
    if v.size == 0:
        return None
    top = float(v.max())
    if not random:
        return dict(kind="deterministic", n=int(v.size), k=int(np.count_nonzero(v > threshold)),
                    value=top, ok=bool(top <= threshold), p=math.nan, p_low=math.nan,
                    p_high=math.nan, beta=math.nan, beta_low=math.nan, beta_high=math.nan,
                    cov=math.nan, n_for_target_cov=0)
    stats = exceedance(v, threshold, confidence, method, target_cov)
    return dict(kind="probability", value=top, ok=bool(stats["k"] == 0), **stats)


def limit_targets(runs):
    """Every ``limit_<key>_utilisation`` column with a value, against its threshold 1."""
    return {c: 1.0 for c in colname.utilisation_columns(runs.columns) if runs[c].notna().any()}


def case_table(runs, design_columns, targets, random_columns=None, confidence=0.95,
               method="exact", target_cov=0.1):
    """Exceedance statistics per design case and quantity.

    Parameters
    ----------
    runs : DataFrame
        One row per passage.
    design_columns : sequence of str
        The columns that define a case (e.g. ``["model", "train", "speed_kmh", "dx_m"]`` and
        grid parameters); ``[]`` treats the whole table as one case.
    targets : dict
        Column → threshold in the column's unit (`limit_targets` for the code checks).
    random_columns : sequence of str, optional
        Columns of the random inputs (distributed parameters, track quality): a case where
        one of them has a value is random. Default: the ``track<i>_sigma_d1_m`` columns (a
        profile was solved), and parameter columns (names with a dot, as
        ``bridge.damping_ratio``) outside ``design_columns`` that vary within the case. Pass
        them explicitly when the campaign knows them (its distributed variables).
    confidence, method, target_cov : see `exceedance`.

    Returns
    -------
    DataFrame
        One row per case and target: the design columns, ``quantity``, ``threshold``, ``kind``
        ("probability" or "deterministic"), n, k, p, p_low, p_high, beta, beta_low, beta_high,
        cov, n_for_target_cov, ``value`` (the largest value, the result of a deterministic
        case) and ``ok`` (no exceedance). ``attrs["design_columns"]`` keeps the design columns.
    """
    for col in targets:
        if col not in runs:
            raise ValueError(f"quantity {col!r} is not a column of the results; e.g. "
                             f"{[c for c in runs.columns if c.startswith('defl_')][:3]}")
    if random_columns is None:
        rand = random_input_columns(runs)
        # uncertain parameters ("bridge.damping_ratio", ...) not named as design columns:
        # random where they vary within a case
        varying = [c for c in runs.columns if "." in c and c not in by_list(design_columns)]
    else:
        rand, varying = list(random_columns), []
    rows = []
    for key, frame in design_groups(runs, design_columns):
        random = _is_random(frame, rand, varying)
        for col, thr in targets.items():
            row = _case_row(frame[col].to_numpy(dtype=float), float(thr), random, confidence,
                            method, target_cov)
            if row is not None:
                rows.append({**key, "quantity": col, "threshold": float(thr), **row})
    table = pd.DataFrame(rows)
    table.attrs["design_columns"] = by_list(design_columns)
    return table


# ----------------------------------------------------------------------------- pooling


def _joint_weights(table, weights):
    """Weight of every row: the product of its pooled variables' normalised weights."""
    w = np.ones(len(table))
    for var, spec in weights.items():
        if var == "model":
            raise ValueError("pooling across models is refused: models are alternative "
                             "descriptions of the same bridge, not a mix of passages")
        if var not in table:
            raise ValueError(f"weights given for {var!r}, which is not a design column of the "
                             "table")
        spec = {float(k) if not isinstance(k, str) else k: float(v) for k, v in
                dict(spec).items()}
        if any(not (v >= 0 and math.isfinite(v)) for v in spec.values()):
            raise ValueError(f"weights of {var!r} must be finite and >= 0, got {spec}")
        present = table[var].unique()
        absent = [v for v in present if v not in spec]
        if absent:
            raise ValueError(f"weights of {var!r} miss the case value(s) {absent}; give a "
                             "weight to every value (0 to leave one out)")
        total = sum(spec[v] for v in present)
        if not total > 0:
            raise ValueError(f"weights of {var!r} sum to 0 over the cases present")
        w *= table[var].map(lambda v, s=spec, t=total: s[v] / t).to_numpy(dtype=float)
    return w


def _draws(rows, rng, size):
    """Posterior draws (size, rows) of every case's probability (see the module docstring)."""
    out = np.empty((size, len(rows)))
    for j, r in enumerate(rows.itertuples(index=False)):
        if r.kind == "deterministic":
            out[:, j] = 0.0 if r.ok else 1.0
        elif r.kind == "subset":
            s2 = math.log1p(r.cov**2)
            out[:, j] = r.p * np.exp(rng.normal(-s2 / 2, math.sqrt(s2), size))
        else:
            out[:, j] = rng.beta(r.k + 0.5, r.n - r.k + 0.5, size)
    return out


def _bounds(rows, level):
    """Per-case intervals at ``level`` (exact binomial, lognormal for subset rows)."""
    lows, highs = [], []
    for r in rows.itertuples(index=False):
        if r.kind == "deterministic":
            lo = hi = 0.0 if r.ok else 1.0
        elif r.kind == "subset":
            lo, hi = lognormal_band(r.p, r.cov, level)
        else:
            ci = scipy.stats.binomtest(int(r.k), int(r.n)).proportion_ci(level, "exact")
            lo, hi = ci.low, ci.high
        lows.append(lo)
        highs.append(hi)
    return np.array(lows), np.array(highs)


def _pooled_row(rows, w, confidence, method, rng, draws):
    kind = rows["kind"].to_numpy()
    point = np.where(kind == "deterministic", (~rows["ok"].astype(bool)).astype(float),
                     rows["p"].to_numpy(dtype=float))
    p = float(w @ point)
    random = kind != "deterministic"
    n = rows["n"].to_numpy(dtype=float).clip(min=1)
    # each kind's variance only where it applies: np.where evaluates both branches, and a
    # probability row with p = 0 has cov = inf (inf * 0 warns and gives nan)
    var = np.zeros(len(rows))
    sub = kind == "subset"
    var[sub] = (rows["cov"].to_numpy(dtype=float)[sub] * point[sub]) ** 2
    binom = random & ~sub
    var[binom] = point[binom] * (1 - point[binom]) / n[binom]
    if method == "jeffreys":
        total = _draws(rows, rng, draws) @ w
        alpha = 1 - confidence
        low, high = np.quantile(total, [alpha / 2, 1 - alpha / 2])
    else:
        m = max(1, int(random.sum()))
        lows, highs = _bounds(rows, 1 - (1 - confidence) / m)
        low, high = float(w @ lows), float(w @ highs)
    sd = math.sqrt(float(w**2 @ var))
    return dict(cases=len(rows), p=p, p_low=float(low), p_high=float(high),
                beta=float(scipy.stats.norm.isf(p)), beta_low=float(scipy.stats.norm.isf(high)),
                beta_high=float(scipy.stats.norm.isf(low)),
                cov=sd / p if p > 0 else math.inf, interval=method)


def pool(table, weights, design_columns=None, confidence=0.95, method="jeffreys", seed=0,
         draws=20_000):
    """Total probability over weighted design variables: P = Σ_c w_c p_c, per model.

    Parameters
    ----------
    table : DataFrame
        A `case_table` (rows with ``kind`` "probability": n, k; "deterministic": ok; or
        "subset": p and cov, as `subset_row` gives).
    weights : dict
        Design column → {value: weight}, e.g. ``{"speed_kmh": {200: 0.3, 300: 0.7}}`` (the
        campaign file's keys ``speeds_kmh`` and ``trains`` are accepted for them); the
        weights of a variable are normalised over the values present, and every value present
        needs one. Several variables multiply (independent). "model" is refused.
    design_columns : sequence of str, optional
        Default ``table.attrs["design_columns"]``. Those not pooled stay as groups.
    confidence : float
    method : {"jeffreys", "bonferroni"}
        See the module docstring.
    seed : int
        Of the posterior draws (``"jeffreys"``).
    draws : int

    Returns
    -------
    DataFrame
        One row per remaining design case, quantity and threshold: ``pooled_over``, cases, p,
        p_low, p_high, beta, beta_low, beta_high, cov, interval.
    """
    if method not in POOL_METHODS:
        raise ValueError(f"method = {method!r} is unknown: allowed {', '.join(POOL_METHODS)}")
    # the campaign file's [sampling.weights] keys name the same variables as the columns
    weights = {WEIGHT_KEYS.get(k, k): v for k, v in (weights or {}).items()}
    if not weights:
        raise ValueError("weights are empty: nothing to pool over")
    cols = list(table.attrs.get("design_columns", []) if design_columns is None
                else design_columns)
    if "model" in weights:
        _joint_weights(table, {"model": {}})          # raises the refusal
    keep = [c for c in cols if c not in weights] + ["quantity", "threshold"]
    if "model" in table and "model" not in keep:
        keep.insert(0, "model")
    rng = seeds.generator(seed)
    rows = []
    for key, frame in design_groups(table, keep):
        w = _joint_weights(frame, weights)
        dup = frame.duplicated([c for c in weights]).any()
        if dup:
            raise ValueError(f"case {key}: several rows share the pooled values; add the "
                             "missing design columns to design_columns")
        rows.append({**key, "pooled_over": ", ".join(weights),
                     **_pooled_row(frame, w, confidence, method, rng, draws)})
    return pd.DataFrame(rows)


def lognormal_band(p, cov, confidence=0.95):
    """Band of an estimate p with coefficient of variation ``cov``, read as lognormal.

    With mean p, s² = ln(1 + cov²) and the median p·exp(−s²/2): p·exp(s²/2 ± z·s), z the two-sided
    normal quantile (what `vbi_mc.assess.reliability.subset` reports). Returns (low, high); (0, nan)
    when p = 0.
    """
    if not p > 0 or not math.isfinite(cov):
        return (0.0, math.nan) if p == 0 else (math.nan, math.nan)
    s = math.sqrt(math.log1p(cov * cov))
    z = float(scipy.stats.norm.isf((1 - confidence) / 2))
    return p * math.exp(s * s / 2 - z * s), p * math.exp(s * s / 2 + z * s)


def subset_row(result, **design):
    """A `case_table`-like row of a `vbi_mc.assess.reliability.subset.SubsetResult` for one
    design case: ``kind`` "subset", ``n`` the passages it solved, ``k`` the passages of its
    last level above the threshold (so k/n is not p), ``ok`` when none was."""
    last = result.levels[-1] if result.levels else None
    k = int((last.y > result.threshold).sum()) if last is not None and last.y is not None \
        else math.nan
    return dict(design, kind="subset", n=result.evaluations, k=k, p=result.probability,
                p_low=result.low, p_high=result.high, beta=result.beta,
                beta_low=float(scipy.stats.norm.isf(result.high)),
                beta_high=float(scipy.stats.norm.isf(result.low)), cov=result.cov,
                cov_upper=result.cov_upper, threshold=result.threshold, ok=k == 0,
                levels=len(result.levels), converged=result.converged)


# ----------------------------------------------------------------------------- per period


def annual_probability(p, passages_per_year):
    """1 − (1 − p)ⁿ for n independent passages, stable for tiny p (−expm1(n·log1p(−p)))."""
    p = np.asarray(p, dtype=float)
    with np.errstate(divide="ignore"):         # p = 1: log1p(−1) = −inf, and 1 − 0 = 1, right
        return -np.expm1(float(passages_per_year) * np.log1p(-p))


def period_table(table, passages_per_year, design_life_years=None):
    """Add per-year and per-reference-period probabilities and β to a table with p intervals.

    Parameters
    ----------
    table : DataFrame
        With p, p_low, p_high per passage (`case_table`, `pool`).
    passages_per_year : float
        n, e.g. trains per day × 365 on the track considered.
    design_life_years : float, optional
        T for the reference period (EN 1990: 100 years for bridges).

    Returns
    -------
    DataFrame
        A copy with p_year, p_year_low, p_year_high, beta_year, beta_year_low, beta_year_high
        and, with T, the same with ``life`` for the design life (Φ(β_T) = Φ(β₁)^T).
    """
    n = float(passages_per_year)
    if not (n > 0 and math.isfinite(n)):
        raise ValueError(f"passages_per_year = {passages_per_year!r} must be > 0")
    out = table.copy()
    periods = [("year", n)]
    if design_life_years is not None:
        t = float(design_life_years)
        if not (t > 0 and math.isfinite(t)):
            raise ValueError(f"design_life_years = {design_life_years!r} must be > 0")
        periods.append(("life", n * t))        # independent years: 1 − (1 − P₁)^T
    for name, count in periods:
        for suffix in ("", "_low", "_high"):
            out[f"p_{name}{suffix}"] = annual_probability(out[f"p{suffix}"], count)
        out[f"beta_{name}"] = scipy.stats.norm.isf(out[f"p_{name}"])
        out[f"beta_{name}_low"] = scipy.stats.norm.isf(out[f"p_{name}_high"])
        out[f"beta_{name}_high"] = scipy.stats.norm.isf(out[f"p_{name}_low"])
    return out


def norm_key(key):
    # NaN != NaN: a dictionary key of the design values that treats NaN as one value
    return tuple("nan" if isinstance(v, float) and math.isnan(v) else v for v in key)


def frame_key(key, frame):
    return norm_key(tuple(key.values())), frame
