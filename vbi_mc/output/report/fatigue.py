"""Report section: fatigue damage per passage, life, and the λ-methods beside it.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from vbi_mc.assess import columns as colname
from vbi_mc.assess.fatigue import curve
from vbi_mc.output.render import Figure, Table, pyplot
from vbi_mc.output.report.data import passage_label
from vbi_mc.output.report.style import legend_above


def fatigue(data):
    """The partial factors, the damage of every detail with its life, and the λ-methods."""
    camp, runs = data.camp, data.runs
    if not camp.details:
        return []
    items = [Table("partial_factors", "Fatigue partial factors of every detail and the rule "
                   "that gave them (γ_F on the load effect, γ_M on the resistance).",
                   data.partial_factors)]
    rows = []
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(10.4, 3.8))
    for d in camp.details:
        col = colname.damage(d.name)
        mean = data.mean_damage(d)
        worst = mean.idxmax()
        worst = worst if isinstance(worst, tuple) else (worst,)
        row = {"detail": d.name, "point": d.point, "height above centroid (m)": d.height,
               "S-N curve": curve(d.curve).name,
               "most damaging case": data.label(dict(zip(data.design, worst, strict=True))),
               "mean D per passage there (-)": float(mean.max()),
               "largest D per passage (-)": float(runs[col].max()),
               "largest stress range (MPa)": runs[colname.stress_range(d.name)].max() / 1e6}
        if camp.traffic:
            years, life_damage = data.traffic_life(float(mean.max()))
            row["trains per day"] = camp.traffic.trains_per_day
            row["life if every train were that case (years)"] = years
            row["D over the design life (-)"] = life_damage
        rows.append(row)
        pos = runs[col].to_numpy(float)
        pos = pos[pos > 0]
        if pos.size:
            axes[1].hist(np.log10(pos), bins=30, alpha=0.6, label=d.name)
        if data.histories:
            case = data.histories[0][0]
            ranges, counts = data.rainflow(d)
            if ranges.size:
                axes[0].hist(ranges / 1e6, bins=25, weights=counts, alpha=0.6,
                             label=f"{d.name} ({passage_label(case)})")
    _label_axes(axes)
    fig.tight_layout()
    items.append(Figure("fatigue", "Fatigue: rainflow histogram of a detail's steel stress in "
                        "one representative passage (ASTM E1049-85), and the Miner damage per "
                        "passage of every passage (partial factors in the table above).", fig))
    items.append(Table("fatigue_table", "Fatigue damage per passage: the design case with the "
                       "largest mean damage per passage, and the life if the whole traffic "
                       "were that case (no mix of cases is assumed without weights).",
                       pd.DataFrame(rows)))
    lam = lambda_method(data)
    if lam is not None:
        items.append(lam)
    return items


def _label_axes(axes):
    axes[0].set_xlabel("stress range (MPa)")
    axes[0].set_ylabel("cycles")
    axes[0].set_title("rainflow histogram, one passage", fontsize=10)
    axes[1].set_xlabel("log10(damage per passage) (-)")
    axes[1].set_ylabel("passages")
    axes[1].set_title("Miner damage per passage, all passages", fontsize=10)
    for ax in axes:
        ax.grid(alpha=0.3)
        legend_above(ax, ncol=1)


def lambda_method(data):
    """EN 1992-2 Annex NN / EN 1993-2 §9.5.3 λ-method, with λ₁ from the code's transcribed table
    and derived on this bridge, beside the simulated traffic's damage."""
    table = data.lambda_methods
    if table is None:
        return None
    kinds = {"table": "code table", "derived": "derived on this bridge", "user": "user", "": ""}
    shown = pd.DataFrame({
        "detail": table.detail, "method": table.method,
        "λ₁ from": [kinds[k] for k in table.lambda1_kind.fillna("")],
        "critical length L (m)": table.critical_length_m, "λ₁ (-)": table.lambda1,
        "λ (-)": table["lambda"], "Φ (-)": table.Phi, "Δσ_71 (MPa)": table.delta_sigma_71_MPa,
        "Δσ_equ (MPa)": table.delta_sigma_equ_MPa, "γ_F": table.gamma_F, "γ_M": table.gamma_M,
        "utilisation (-)": table.utilisation, "D over the design life (-)": table.life_damage,
        "ratio to the λ-method (-)": table.ratio_to_lambda})
    notes = []
    for kind in ("table", "derived"):
        rows = table[table.lambda1_kind == kind]
        for text in dict.fromkeys(f"{src} [{status}]" if status else src
                                  for src, status in zip(rows.lambda1_source,
                                                         rows.lambda1_status, strict=True)):
            notes.append(f"{kinds[kind]}: {text}")
    assumptions = [a for a in dict.fromkeys(table.critical_length_assumption.fillna("")) if a]
    caption = ("The λ-method (LM71 stress range × Φ × λ) with λ₁ read from the code's table at "
               "the critical length and with λ₁ derived from the EN 1991-2 Annex D standard "
               "traffic mix on this bridge, beside the Miner damage of the simulated traffic, as "
               "damage-equivalent ranges at the curve's reference cycles (ratios to each "
               "detail's first row). The λ-method assumes the heavier mixed traffic of Annex D "
               "and LM71; the simulation the campaign's train alone. λ₁ sources: "
               + "; ".join(notes) + "." + (" " + "; ".join(assumptions).capitalize() + "."
                                           if assumptions else ""))
    return Table("lambda_method", caption, shown)
