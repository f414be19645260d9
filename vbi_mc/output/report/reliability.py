"""Report section: tails, exceedance curves, pooled probabilities, subset simulation.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from vbi_mc.assess import columns as colname
from vbi_mc.output.render import Figure, Table, pyplot
from vbi_mc.output.report.style import legend_right


def reliability(data):
    """Per design case: tails with intervals, exceedance curves, per year, pooled, subset."""
    items = []
    if data.random:
        items += tails(data)
        pooled = data.res.pooled()
        if pooled is not None:
            cols = [c for c in ("model", "quantity", "pooled_over", "cases", "p", "p_low",
                                "p_high", "beta", "p_year", "beta_year", "beta_life")
                    if c in pooled]
            items.append(Table("pooled", "Probabilities pooled over the campaign's weights of "
                               "the design values (total probability theorem, Jeffreys "
                               "interval), per model.", pooled[cols]))
        exceeded = data.probabilities[(data.probabilities.kind == "probability")
                                      & (data.probabilities.k > 0)]
        if len(exceeded):
            cols = [c for c in (*data.design, "quantity", "n", "k", "p", "p_low", "p_high",
                                "beta", "beta_year", "beta_life") if c in exceeded]
            items.append(Table("cases_exceeded", "Every design case with exceedances (all "
                               "cases: summary_cases.csv from vbi-mc summary).",
                               exceeded[cols].head(60)))
    items += subset(data)
    return items


def tails(data):
    """Extreme-value fits of the governing case of every check, and its exceedance curve."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(8.0, 4.6))
    rows = []
    for lim in data.camp.checks:
        col = colname.limit(colname.limit_id(lim))
        probs = data.probabilities[(data.probabilities.quantity == col)
                                   & (data.probabilities.kind == "probability")]
        if probs.empty:
            continue
        worst = probs.loc[probs["value"].idxmax()]
        sel = np.ones(len(data.runs), dtype=bool)
        for c in data.design:
            sel &= (data.runs[c] == worst[c]).to_numpy() | (
                data.runs[c].isna().to_numpy() & pd.isna(worst[c]))
        u = np.sort(data.runs.loc[sel, col].to_numpy(float))
        fits = data.tail_fit(u)
        label = f"{colname.limit_id(lim)} ({data.label(worst)})"
        p = 1.0 - np.arange(1, u.size + 1) / (u.size + 1)
        line, = ax.semilogy(u, p, lw=1.0, label=label[:60])
        head = fits.iloc[0]
        row = {"check": colname.limit_id(lim), "design case": data.label(worst),
               "passages": int(head.n), "fit": head.fit, "A² (-)": head.gof_ad,
               "A² p (-)": head.gof_ad_pvalue, "PPCC (-)": head.gof_ppcc,
               "goodness of fit": _verdict(head)}
        for _, f in fits.iterrows():
            name = f"utilisation, 1 in {int(f.return_period):.0e}".replace("e+0", "e")
            if np.isfinite(f.return_level):
                row[name] = (f"{f.return_level:.3g} [{f.return_low:.3g}, {f.return_high:.3g}]"
                             + (" extrapolated" if f.extrapolated else ""))
            else:
                row[name] = "not given" if f.fit else "no fit"
        rows.append(row)
    if not rows:
        return []
    ax.axvline(1.0, color="k", lw=1)
    ax.set_xlabel("utilisation = value / limit (-)")
    ax.set_ylabel("exceedance probability per passage (-)")
    ax.set_xlim(left=0)
    ax.grid(alpha=0.3, which="both")
    legend_right(fig, [ax], fontsize=6)
    opts = data.camp.reliability
    m = opts.max_extrapolation
    return [Figure("exceedance", "Empirical exceedance curves of each check's utilisation in "
                   "its governing design case (the case with the largest utilisation).", fig),
            Table("tails", f"Extreme-value fits (maximum likelihood; A²: Anderson-Darling, "
                  f"its p from at most {opts.gof_samples} parametric-bootstrap refits, a fit "
                  f"with p < {opts.gof_level:g} marked 'poor fit: do not use its return "
                  f"levels'; PPCC: probability-plot correlation) of each check's governing "
                  f"design case with profile-likelihood 95 % intervals of the return levels; "
                  f"no level is given beyond {m:g} × the passages of the case ('not given': "
                  "[reliability] allow_extrapolation = true gives it, marked).",
                  pd.DataFrame(rows))]


def _verdict(head):
    if head.gof_ok is None or pd.isna(head.gof_ok):
        return "not tested"
    return "ok" if head.gof_ok else "poor fit: do not use its return levels"


def subset(data):
    """Subset simulation: the estimates per case and limit state, and the levels."""
    sub = data.res.subset()
    if sub is None:
        return []
    cols = [c for c in (*data.design, "limit_state", "threshold", "p", "p_low", "p_high", "cov",
                        "n", "beta") if c in sub]
    items = [Table("subset", "Subset simulation (Au & Beck 2001) per design case and limit "
                   "state: P(exceed) per passage, its 95 % band (lognormal with the Au-Beck CoV) "
                   "and the passages it took (n).", sub[cols].rename(
                       columns={"n": "passages solved"}))]
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(8.0, 4.2))
    first = None
    for _, r in sub.iterrows():
        levels = data.res.subset_levels(r.case_id, int(r.get("limit_index", 0)))
        cum = np.cumprod(levels.p_conditional.to_numpy(float))
        ax.semilogy(levels.threshold, cum, "o-", lw=1,
                    label=f"case {int(r.case_id)}, {r.limit_state}"[:50])
        first = levels if first is None else first
    ax.set_xlabel("intermediate threshold of the response")
    ax.set_ylabel("P(response > threshold) per passage (-)")
    ax.grid(alpha=0.3, which="both")
    legend_right(fig, [ax], fontsize=6)
    items.append(Figure("subset_levels", "Subset-simulation levels: each level's threshold "
                        "and the probability of exceeding it (the product of the conditional "
                        "probabilities up to it).", fig))
    items.append(Table("subset_levels_first", "The levels of the first subset simulation.",
                       first))
    return items
