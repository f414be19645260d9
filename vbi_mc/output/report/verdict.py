"""Report sections: the verdict of every code check, and its map over speed × dx.
"""

from __future__ import annotations

import pandas as pd

from vbi_mc.assess import columns as colname
from vbi_mc.output.render import Figure, Table, fmt, pyplot


def _governing_row(data, runs, key):
    """The passage with the largest utilisation of a check: (row, utilisation)."""
    col = colname.limit(key)
    i = runs[col].astype(float).idxmax()
    return runs.loc[i], float(runs.at[i, col])


def verdict(data):
    """Per model and check: the governing case and passage, and its probability when random."""
    rows = []
    models = [m for m in dict.fromkeys(data.runs.model) if m in data.camp.models]
    for model in models:
        runs = data.runs[data.runs.model == model]
        probs = data.probabilities[data.probabilities.model == model]
        for lim in data.camp.checks:
            key = colname.limit_id(lim)
            col = colname.limit(key)
            if col not in runs or runs[col].isna().all():
                continue
            row, util = _governing_row(data, runs, key)
            value = float(row[colname.limit(key, "value")])
            limit = value / util if util else lim.value_at(float(row.speed_kmh))
            out = {"model": model} if len(models) > 1 else {}
            out.update({"check": f"{lim.code} {lim.clause}", "quantity": lim.quantity,
                        "governing case": data.label(row, [c for c in data.design
                                                           if c != "model"]),
                        "location": row[colname.limit(key, "location")], "max value": value,
                        "limit": limit, "unit": lim.unit, "max utilisation": util})
            out.update(_probability_cells(probs[probs.quantity == col]))
            out["verdict"] = "met" if util <= 1.0 else "EXCEEDED"
            out["status"] = lim.status
            rows.append(out)
    note = ("Each check at the passage and location with its largest utilisation (value / "
            "limit). ")
    if data.random:
        note += ("P(exceed) is per design case (conditional on its design values: "
                 f"{', '.join(data.design)}): the share of that case's passages above the limit "
                 "with an exact 95 % interval, for the case with the largest P; cases with P > 0 "
                 "counts them. Probabilities are never pooled over design cases or models.")
    else:
        note += ("Every design case is deterministic (no random input): the values are maxima "
                 "and the verdict compares them with the limit; no probability is given.")
    return Table("verdict", note, pd.DataFrame(rows))


def contact_validity(data):
    """The passages whose contact law did not hold (a wheel force <= 0 under a law that keeps
    contact), per design case; nothing when every passage kept compressive contact."""
    table = data.res.contact_validity()
    if table is None or not table.exceeded.any():
        return []
    bad = table[table.exceeded > 0]
    shown = bad[[c for c in data.design if c in bad]].copy()
    shown["passages"] = bad.passages
    shown["a wheel force <= 0"] = bad.exceeded
    shown["share (-)"] = bad.share
    return [Table("contact_validity", f"The contact law ({bad.law.iloc[0]}) does not hold in "
                  f"{int(bad.exceeded.sum())} passage(s) of {len(bad)} design case(s): a wheel "
                  "force went to zero or below, which the law cannot represent (it keeps the "
                  "wheel on the rail and pulls on it). Their contact outputs (forces, ΔQ/Q) are "
                  f"outside its validity: they need {bad.remedy.iloc[0]}.", shown)]


def _probability_cells(table):
    """The verdict's probability columns from one check's per-case table."""
    prob = table[table.kind == "probability"]
    if prob.empty:
        return {}
    worst = prob.loc[prob.p.idxmax()] if prob.p.max() > 0 else prob.iloc[0]
    cells = {"cases with P > 0": f"{int((prob.p > 0).sum())} of {len(prob)}",
             "largest P(exceed) per passage [95 %]": f"{worst.p:.3g} [{worst.p_low:.3g}, "
                                                     f"{worst.p_high:.3g}]",
             "β": float(worst.beta)}
    if "beta_year" in worst:
        cells["β 1 year / life"] = f"{fmt(worst.beta_year)} / {fmt(worst.get('beta_life'))}"
    return cells


def heatmaps(data):
    """Per model and train: P(exceed) (or the utilisation when deterministic) over speed × dx."""
    runs = data.runs
    if "dx_m" not in runs or runs.speed_kmh.nunique() < 2 or runs.dx_m.nunique() < 2:
        return []
    plt = pyplot()
    items = []
    probs = data.probabilities
    for (model, train), frame in probs.groupby(["model", "train"], sort=False):
        checks = (frame.groupby("quantity").value.max().sort_values(ascending=False)
                  .index[:4].tolist())
        fig, axes = plt.subplots(1, len(checks), figsize=(2.9 * len(checks) + 1.2, 3.6),
                                 squeeze=False)
        random = (frame.kind == "probability").any()
        for ax, q in zip(axes[0], checks, strict=True):
            sub = frame[frame.quantity == q]
            # P where some case exceeds; the margin (largest utilisation) where none does
            what = "p" if random and (sub.p > 0).any() else "value"
            grid = sub.pivot_table(index=sub.dx_m.fillna(-1.0), columns="speed_kmh",
                                   values=what, aggfunc="max")
            im = ax.imshow(grid.to_numpy(dtype=float), aspect="auto", origin="lower",
                           cmap="viridis", vmin=0.0)
            ax.set_xticks(range(grid.shape[1]), [f"{v:g}" for v in grid.columns], fontsize=7,
                          rotation=90)
            ax.set_yticks(range(grid.shape[0]), ["one train" if v < 0 else f"{v:g}"
                                                 for v in grid.index], fontsize=7)
            ax.set_xlabel("speed (km/h)")
            ax.set_ylabel("dx (m)")
            name = colname.limit_key(q)
            ax.set_title(name if what == "p" else f"{name}: no exceedance", fontsize=8)
            fig.colorbar(im, ax=ax, shrink=0.8).set_label(
                "P(exceed) per passage (-)" if what == "p" else "largest utilisation (-)",
                fontsize=7)
        fig.tight_layout()
        what = ("The probability of exceedance per passage (where a case exceeds the limit) "
                "or, where none does, the largest utilisation" if random
                else "The largest utilisation (deterministic cases)")
        items.append(Figure(f"heatmap_{model}_{train}".replace(" ", "_"),
                            f"{what}, per design case (speed × dx), of the checks with the "
                            f"largest utilisations; model {model}, train {train}.", fig))
    return items
