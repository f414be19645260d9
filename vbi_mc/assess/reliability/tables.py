"""Per-design-case tables that combine the exceedance statistics with the extreme-value tails.

`limit_table` (every code check), `quantity_table` (chosen quantities above chosen thresholds)
and `peak_table` (the distribution of every peak quantity). Their fitted tails carry no
goodness of fit (`tail_table` does); a table whose ``by`` leaves a varying design column out
(several speeds fitted as one) is a mixture, and its ``fit_note`` says so: these tables still
give it (their callers pass ``by=None`` for one pooled row), where `tail_table` refuses it.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from vbi_mc.assess import columns as colname
from vbi_mc.assess.reliability.extremes import (
    MAX_EXTRAPOLATION,
    fit_extreme,
    frozen,
    guarded_levels,
    mixed_design,
)
from vbi_mc.assess.reliability.probabilities import (
    by_list,
    case_table,
    design_groups,
    frame_key,
    limit_targets,
    norm_key,
)


def _fit_note(runs, by):
    mixture = mixed_design(runs, by)
    return f"mixture of design cases ({mixture}): fit not trusted" if mixture else ""


def limit_table(runs, design="grid_mc", confidence=0.95, method="exact", target_cov=0.1,
                by=None, random_columns=None, allow_extrapolation=False):
    """Exceedance statistics of every ``limit_<key>_utilisation`` column, per design case.

    Parameters
    ----------
    runs : DataFrame
    design : str
        The campaign's design; LHS/Sobol rows get a note on the interval.
    by : str or sequence of str, optional
        Design columns (see `design_columns`); None treats the table as one case, which is
        right only for a single design case.
    random_columns : sequence of str, optional
        See `case_table`.
    allow_extrapolation : bool
        Return levels beyond `MAX_EXTRAPOLATION` × n are NaN unless True.

    Returns
    -------
    DataFrame
        The `case_table` columns plus ``limit``, ``max_utilisation``, ``utilisation_return_<m>``
        and ``interval_note``; deterministic cases have NaN probabilities and a ``value``/``ok``.
    """
    targets = limit_targets(runs)
    if not targets:
        return pd.DataFrame()
    stats = case_table(runs, by_list(by), targets, random_columns, confidence, method,
                       target_cov)
    note = ("" if design == "grid_mc" else
            f"binomial interval assumes independent samples; not valid for a {design} design")
    frames = dict(frame_key(k, f) for k, f in design_groups(runs, by))
    fit_note = _fit_note(runs, by)
    rows = []
    for row in stats.to_dict("records"):
        key = tuple(row[c] for c in by_list(by))
        util = frames[norm_key(key)][row["quantity"]].to_numpy(dtype=float)
        levels = guarded_levels(fit_extreme(util), np.isfinite(util).sum(), allow_extrapolation)
        row.update(limit=colname.limit_key(row["quantity"]),
                   max_utilisation=row["value"],
                   **{f"utilisation_return_{m}": v for m, v in levels.items()},
                   interval_note=note, fit_note=fit_note)
        rows.append(row)
    table = pd.DataFrame(rows)
    table.attrs["design_columns"] = by_list(by)
    return table


def quantity_table(runs, thresholds, confidence=0.95, method="exact", target_cov=0.1, by=None,
                   random_columns=None, allow_extrapolation=False):
    """Exceedance statistics of chosen quantities above chosen thresholds, per design case.

    Parameters
    ----------
    thresholds : dict
        column of ``runs`` → threshold in the column's unit.
    by, random_columns, allow_extrapolation : see `limit_table`.

    Returns
    -------
    DataFrame
        The `case_table` columns plus ``max`` and ``p_fitted``, the fitted extreme-value tail
        at the threshold (NaN below 1/(`MAX_EXTRAPOLATION` × n) unless extrapolation is
        allowed; ``p_fitted_extrapolated`` marks those given beyond it).
    """
    stats = case_table(runs, by_list(by), thresholds, random_columns, confidence, method,
                       target_cov)
    frames = dict(frame_key(k, f) for k, f in design_groups(runs, by))
    fit_note = _fit_note(runs, by)
    rows = []
    for row in stats.to_dict("records"):
        key = tuple(row[c] for c in by_list(by))
        x = frames[norm_key(key)][row["quantity"]].to_numpy(dtype=float)
        fit = fit_extreme(x)
        tail = math.nan if fit is None else float(frozen(fit).sf(row["threshold"]))
        beyond = tail < 1.0 / (MAX_EXTRAPOLATION * max(1, np.isfinite(x).sum()))
        row.update(max=row["value"], p_fitted=tail if (allow_extrapolation or not beyond)
                   else math.nan, p_fitted_extrapolated=bool(beyond and allow_extrapolation),
                   fit_note=fit_note)
        rows.append(row)
    table = pd.DataFrame(rows)
    table.attrs["design_columns"] = by_list(by)
    return table


def peak_table(runs, kind="gev", by=None, allow_extrapolation=False):
    """Distribution of every peak quantity per design case: mean, std, quantiles, fit, returns.

    ``return_<m>`` is NaN for m > `MAX_EXTRAPOLATION` × n unless ``allow_extrapolation``; use
    `tail_table` for intervals and goodness of fit.
    """
    rows = []
    fit_note = _fit_note(runs, by)
    for key, frame in design_groups(runs, by):
        for c in frame.columns:
            if not c.startswith(colname.PEAK_PREFIXES):
                continue
            x = frame[c].to_numpy(dtype=float)
            if not np.isfinite(x).any():
                continue
            fit = fit_extreme(x, kind)
            row = dict(key, quantity=c, n=int(np.isfinite(x).sum()),
                       mean=float(np.nanmean(x)), std=float(np.nanstd(x)),
                       p50=float(np.nanquantile(x, 0.5)), p95=float(np.nanquantile(x, 0.95)),
                       max=float(np.nanmax(x)), fit=None if fit is None else fit[0],
                       shape_c=None if fit is None else fit[1],
                       loc=None if fit is None else fit[2],
                       scale=None if fit is None else fit[3], fit_note=fit_note)
            levels = guarded_levels(fit, row["n"], allow_extrapolation)
            row.update({f"return_{m}": v for m, v in levels.items()})
            rows.append(row)
    return pd.DataFrame(rows)
