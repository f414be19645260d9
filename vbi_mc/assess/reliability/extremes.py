"""Extreme-value fits of a peak quantity per design case: GEV or Gumbel, with return levels.

Maximum-likelihood GEV (Coles 2001, Eq. 3.7, shape ξ; scipy's ``genextreme`` uses c = −ξ) or
Gumbel fits per case. Goodness of fit: the Anderson-Darling statistic A² of the fitted
distribution and the probability-plot correlation coefficient (Gringorten positions);
a parametric-bootstrap p-value of A² with the parameters refitted to every bootstrap sample
(Stephens 1986: tabulated p-values do not hold for fitted parameters), drawn sequentially
(Besag & Clifford 1991, Biometrika 78: stop once `GOF_STOP` bootstrap statistics reach the
observed one, p = h/l; otherwise p = (k + 1)/(L + 1) after all L), and a fit whose p-value is
below `GOF_LEVEL` is flagged (``gof_ok`` False). A fit over rows of more than one design case
(several speeds, trains, ...) is a mixture, not a sample of one distribution of extremes:
`tail_table` refuses it unless ``allow_mixture=True``, and then flags it. Return
levels z_m = F⁻¹(1 − 1/m) (exceeded on average once in m passages) carry profile-likelihood
intervals (Coles 2001, Section 3.3.3): {z : 2(ℓ̂ − ℓ_p(z)) <= χ²₁(confidence)}. No return level
is given for m beyond `MAX_EXTRAPOLATION` × n unless ``allow_extrapolation=True``, and then it
is marked ``extrapolated``.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import scipy.optimize
import scipy.stats

from vbi_mc import seeds
from vbi_mc.assess.reliability.probabilities import (
    DESIGN_COLUMNS,
    by_list,
    design_columns,
    design_groups,
)

RETURN_PERIODS = (100, 10_000, 1_000_000)
MAX_EXTRAPOLATION = 10      # return periods up to this multiple of the sample size
MIN_FIT = 30                # fewer peaks than this give no extreme-value fit
MAX_SHAPE = 0.5             # |c| beyond this is not trusted: the Gumbel fit is used instead
GOF_LEVEL = 0.05            # a fit whose A² bootstrap p-value is below this is flagged
GOF_SAMPLES = 99            # bootstrap samples of the A² p-value (at most; see GOF_STOP)
GOF_STOP = 10               # Besag-Clifford: stop once this many bootstrap A² reach the data's


_EULER = 0.5772156649015329


def _nll(params, z):
    """GEV negative log-likelihood (Coles 2001, Eqs. 3.7 and 3.9) of standardised data z.

    params = (μ, log σ, ξ); ξ = 0 is the Gumbel limit.
    """
    mu, log_sigma, xi = params
    s = (z - mu) / math.exp(log_sigma)
    n = z.size
    if abs(xi) < 1e-7:
        return n * log_sigma + s.sum() + np.exp(-s).sum()
    t = 1.0 + xi * s
    if np.any(t <= 0):
        return math.inf
    lt = np.log(t)
    return n * log_sigma + (1.0 + 1.0 / xi) * lt.sum() + np.exp(-lt / xi).sum()


def _minimise(fun, x0, steps):
    simplex = np.vstack([x0, x0 + np.diag(steps)])
    # outside the GEV's support the nll is +inf on purpose; the simplex compares inf - inf
    with np.errstate(invalid="ignore"):
        res = scipy.optimize.minimize(fun, x0, method="Nelder-Mead",
                                      options=dict(initial_simplex=simplex, xatol=1e-7,
                                                   fatol=1e-9, maxiter=4000))
    return res.x, float(res.fun)


def _standardise(x):
    centre, spread = float(np.median(x)), float(np.std(x))
    return (x - centre) / spread, centre, spread


def _mle(z, kind):
    """MLE (μ, log σ, ξ) and the minimum nll of standardised data; ξ = 0 for Gumbel."""
    sigma0 = math.sqrt(6.0) / math.pi * float(np.std(z))
    start = np.array([float(np.mean(z)) - _EULER * sigma0, math.log(sigma0)])
    g, g_nll = _minimise(lambda q: _nll((q[0], q[1], 0.0), z), start, [0.1, 0.1])
    if kind == "gumbel":
        return np.array([g[0], g[1], 0.0]), g_nll
    best = None
    for xi0 in (-0.1, 0.1):          # both sides of the Gumbel limit: the nll can be bimodal
        x, f = _minimise(lambda q: _nll(q, z), np.array([g[0], g[1], xi0]), [0.1, 0.1, 0.1])
        if best is None or f < best[1]:
            best = (x, f)
    return best


def _prepare(peaks):
    x = np.asarray(peaks, dtype=float)
    x = x[np.isfinite(x)]
    if x.size < MIN_FIT or np.ptp(x) == 0:
        return None
    return x


def fit_extreme(peaks, kind="gev"):
    """Maximum-likelihood fit of peaks: ("gev", c, loc, scale) or ("gumbel", 0, loc, scale).

    c is scipy's ``genextreme`` shape (c = −ξ). The GEV fit is tried from both sides of the
    Gumbel fit; a shape with |c| > `MAX_SHAPE` (a tail no peak sample of this size supports)
    falls back to Gumbel, marked "gumbel (gev rejected)". Returns None with fewer than
    `MIN_FIT` finite, non-constant peaks.
    """
    if kind not in ("gev", "gumbel"):
        raise ValueError(f"kind = {kind!r} is unknown: allowed 'gev', 'gumbel'")
    x = _prepare(peaks)
    if x is None:
        return None
    z, centre, spread = _standardise(x)
    (mu, log_s, xi), _ = _mle(z, kind)
    name = kind
    if kind == "gev" and not abs(xi) <= MAX_SHAPE:
        (mu, log_s, xi), _ = _mle(z, "gumbel")
        name = "gumbel (gev rejected)"
    return (name, float(-xi) + 0.0, float(centre + spread * mu),   # + 0.0: no "-0"
            float(spread * math.exp(log_s)))


def frozen(fit):
    kind, c, loc, scale = fit
    if kind == "gev":
        return scipy.stats.genextreme(c, loc, scale)
    return scipy.stats.gumbel_r(loc, scale)


def return_level(fit, m):
    """The value exceeded on average once in m passages under a fit of `fit_extreme`."""
    if fit is None:
        return math.nan
    return float(frozen(fit).isf(1.0 / m))


def _mu_for(z_m, log_sigma, xi, y_m):
    """μ that puts the return level at z_m: z_m = μ − σ·(y_m^(−ξ) − 1)/ξ (Coles Eq. 3.10)."""
    sigma = math.exp(log_sigma)
    if abs(xi) < 1e-9:
        return z_m + sigma * math.log(y_m)
    return z_m - sigma * math.expm1(-xi * math.log(y_m)) / xi


def _profile_interval(z, params, nll_min, m, gumbel, confidence):
    """Profile-likelihood interval of the return level z_m (standardised units)."""
    y_m = -math.log1p(-1.0 / m)
    crit = float(scipy.stats.chi2.ppf(confidence, 1))
    mu, log_s, xi = params
    z_hat = _mu_for(0.0, log_s, xi, y_m)
    z_hat = mu - z_hat                     # the fitted return level
    state = {"x": np.array([log_s, xi])}

    def deviance(zm):
        if gumbel:
            f = scipy.optimize.minimize_scalar(
                lambda ls: _nll((_mu_for(zm, ls, 0.0, y_m), ls, 0.0), z),
                bounds=(log_s - 6.0, log_s + 6.0), method="bounded").fun
        else:
            x, f = _minimise(lambda q: _nll((_mu_for(zm, q[0], q[1], y_m), q[0], q[1]), z),
                             state["x"], [0.05, 0.05])
            if math.isfinite(f):
                state["x"] = x               # warm start the next, nearby profile point
        return 2.0 * (f - nll_min) - crit

    ends = []
    for sign in (-1.0, 1.0):
        state["x"] = np.array([log_s, xi])
        step = 0.1 * math.exp(log_s)
        inner, outer = z_hat, z_hat + sign * step
        for _ in range(40):
            if deviance(outer) > 0:
                break
            inner, outer = outer, z_hat + 2.0 * (outer - z_hat)   # double the distance
        else:
            ends.append(sign * math.inf)
            continue
        ends.append(scipy.optimize.brentq(deviance, inner, outer, xtol=1e-6 * step / 0.1))
    return z_hat, ends[0], ends[1]


def _anderson_darling(x, dist):
    """A² = −n − (1/n) Σ (2i − 1)[ln F(x_(i)) + ln(1 − F(x_(n+1−i)))]."""
    xs = np.sort(x)
    n = xs.size
    log_f = dist.logcdf(xs)
    log_s = dist.logsf(xs[::-1])
    i = np.arange(1, n + 1)
    return float(-n - np.mean((2 * i - 1) * (log_f + log_s)))


def _ppcc(x, dist):
    """Probability-plot correlation with Gringorten positions (i − 0.44)/(n + 0.12)."""
    xs = np.sort(x)
    q = dist.ppf((np.arange(1, xs.size + 1) - 0.44) / (xs.size + 0.12))
    return float(np.corrcoef(xs, q)[0, 1])


def _ad_pvalue(x, fit, samples, seed):
    """Sequential parametric-bootstrap p-value of A², refitting every bootstrap sample.

    Besag & Clifford (1991): a good fit reaches `GOF_STOP` bootstrap statistics at least as
    large as the data's after a few draws, so only a poor fit costs all ``samples`` refits.
    """
    dist = frozen(fit)
    a2 = _anderson_darling(x, dist)
    rng = seeds.generator(seed)
    kind = "gev" if fit[0] == "gev" else "gumbel"
    hits = 0
    for drawn in range(1, samples + 1):
        xb = dist.rvs(size=x.size, random_state=rng)
        fb = fit_extreme(xb, kind)
        hits += fb is not None and _anderson_darling(xb, frozen(fb)) >= a2
        if hits >= GOF_STOP:
            return hits / drawn
    return (1 + hits) / (samples + 1)


def _verdict(pvalue, level, mixture):
    """(gof_ok, gof_note) of a fit: False below the level or over a mixture, None untested."""
    if mixture:
        return False, f"mixture of design cases ({mixture}): not one distribution of extremes"
    if not math.isfinite(pvalue):
        return None, "goodness of fit not tested (gof_samples = 0)"
    if pvalue < level:
        return False, f"poor fit: A² bootstrap p = {pvalue:.3g} < {level:g}"
    return True, ""


def tail_fit(peaks, kind="gev", return_periods=RETURN_PERIODS, confidence=0.95,
             intervals=True, allow_extrapolation=False, max_extrapolation=MAX_EXTRAPOLATION,
             gof_samples=GOF_SAMPLES, seed=0, gof_level=GOF_LEVEL, mixture=""):
    """Extreme-value fit of one case's peaks with return levels, intervals and fit quality.

    Parameters
    ----------
    peaks : array_like
        One value per passage of one design case.
    kind : {"gev", "gumbel"}
    return_periods : sequence of float
        m in passages.
    confidence : float
        Of the profile-likelihood intervals.
    intervals : bool
        Compute the profile-likelihood intervals (a few optimisations per return level).
    allow_extrapolation : bool
        Give return levels for m > ``max_extrapolation`` × n too, marked ``extrapolated``.
    gof_samples : int
        At most this many bootstrap samples for the A² p-value, each a refit (sequential: a
        good fit stops after about `GOF_STOP`/p); 0: none, p NaN and ``gof_ok`` None.
    seed : int
        Of the bootstrap.
    gof_level : float
        A fit whose A² p-value is below it has ``gof_ok`` False and says so in ``gof_note``.
    mixture : str
        What varies among the peaks when they span several design cases (`tail_table`
        passes it): the fit is then flagged whatever its p-value.

    Returns
    -------
    list of dict
        One per return period: n, fit, estimation ("maximum likelihood"), shape_c, xi, loc,
        scale, gof_ad, gof_ad_pvalue, gof_ppcc, gof_ok (True, False or None: untested),
        gof_note, return_period, return_level, return_low, return_high, interval ("profile
        likelihood" or ""), extrapolated, note.
    """
    x = _prepare(peaks)
    fit = fit_extreme(x, kind) if x is not None else None
    n = 0 if x is None else int(x.size)
    head = dict(n=n, fit=None if fit is None else fit[0], estimation="maximum likelihood",
                shape_c=math.nan, xi=math.nan, loc=math.nan, scale=math.nan, gof_ad=math.nan,
                gof_ad_pvalue=math.nan, gof_ppcc=math.nan, gof_ok=None, gof_note="")
    if fit is None:
        return [dict(head, return_period=m, return_level=math.nan, return_low=math.nan,
                     return_high=math.nan, interval="", extrapolated=False,
                     note=f"no fit: fewer than {MIN_FIT} distinct peaks")
                for m in return_periods]
    dist = frozen(fit)
    head.update(shape_c=fit[1], xi=-fit[1], loc=fit[2], scale=fit[3],
                gof_ad=_anderson_darling(x, dist), gof_ppcc=_ppcc(x, dist))
    if gof_samples:
        head["gof_ad_pvalue"] = _ad_pvalue(x, fit, int(gof_samples), seed)
    head["gof_ok"], head["gof_note"] = _verdict(head["gof_ad_pvalue"], gof_level, mixture)
    z, centre, spread = _standardise(x)
    params = np.array([(fit[2] - centre) / spread, math.log(fit[3] / spread), -fit[1]])
    nll_min = _nll(params, z)
    rows = []
    for m in return_periods:
        beyond = m > max_extrapolation * n
        row = dict(head, return_period=m, return_level=math.nan, return_low=math.nan,
                   return_high=math.nan, interval="", extrapolated=bool(beyond), note="")
        if beyond and not allow_extrapolation:
            row.update(extrapolated=False, note=f"not given: m > {max_extrapolation} × n "
                       "(allow_extrapolation=True to extrapolate)")
            rows.append(row)
            continue
        row["return_level"] = float(dist.isf(1.0 / m))
        if intervals:
            _, lo, hi = _profile_interval(z, params, nll_min, m, fit[0] != "gev", confidence)
            row.update(return_low=centre + spread * lo, return_high=centre + spread * hi,
                       interval="profile likelihood")
        if beyond:
            row["note"] = f"extrapolated: m > {max_extrapolation} × n"
        rows.append(row)
    return rows


def mixed_design(runs, by, candidates=DESIGN_COLUMNS):
    """What makes the groups of ``by`` mixtures of design cases: '' when nothing does.

    A design column (of ``candidates``) left out of ``by`` that takes more than one value
    within a group, e.g. 'speed_kmh: 8 values' for a table of eight speeds fitted as one.
    """
    cols = by_list(by)
    mixed = []
    for c in candidates:
        if c in cols or c not in runs:
            continue
        counts = (runs.groupby(cols, dropna=False)[c].nunique(dropna=False) if cols
                  else pd.Series([runs[c].nunique(dropna=False)]))
        if counts.max() > 1:
            mixed.append(f"{c}: {int(counts.max())} values")
    return ", ".join(mixed)


def tail_table(runs, columns, by=None, kind="gev", return_periods=RETURN_PERIODS,
               confidence=0.95, intervals=True, allow_extrapolation=False,
               gof_samples=GOF_SAMPLES, seed=0, max_extrapolation=MAX_EXTRAPOLATION,
               gof_level=GOF_LEVEL, allow_mixture=False):
    """`tail_fit` of chosen columns per design case: one row per case, column, return period.

    Parameters
    ----------
    runs : DataFrame
    columns : sequence of str
        Peak quantities (e.g. ``limit_<key>_utilisation``, ``acc_B_max_m_s2``).
    by : sequence of str, optional
        Design columns; None fits the whole table as one sample (only right for one case).
    allow_mixture : bool
        A group whose rows span several design cases (a usual design column, `DESIGN_COLUMNS`,
        left out of ``by`` varies in it) is refused with a ValueError unless True; then it is
        fitted and flagged (``gof_ok`` False, ``gof_note`` naming what varies).
    Other parameters: see `tail_fit`.
    """
    missing = [c for c in columns if c not in runs]
    if missing:
        raise ValueError(f"column(s) {missing} are not columns of the results")
    mixture = mixed_design(runs, by)
    if mixture and not allow_mixture:
        raise ValueError(
            f"tail fit over a mixture of design cases ({mixture}, by={by_list(by)}): the peaks "
            f"of different cases are not one distribution of extremes; fit per case with by="
            f"{design_columns(runs)} (Results.tails does), or allow_mixture=True to fit it "
            "anyway, flagged")
    rows = []
    for key, frame in design_groups(runs, by):
        for col in columns:
            for r in tail_fit(frame[col].to_numpy(dtype=float), kind, return_periods,
                              confidence, intervals, allow_extrapolation, max_extrapolation,
                              gof_samples=gof_samples, seed=seed, gof_level=gof_level,
                              mixture=mixture):
                rows.append({**key, "quantity": col, **r})
    return pd.DataFrame(rows)


def guarded_levels(fit, n, allow_extrapolation, periods=RETURN_PERIODS):
    return {m: (return_level(fit, m) if allow_extrapolation or m <= MAX_EXTRAPOLATION * n
                else math.nan) for m in periods}
