"""Report sections: the effect of speed, and two trains against one.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from vbi_mc.assess import columns as colname
from vbi_mc.output.render import Figure, Table, pyplot
from vbi_mc.output.report.data import POINT_COLOURS
from vbi_mc.output.report.style import legend_above


def _band(frame, col):
    g = frame.groupby("speed_kmh")[col]
    return (g.median(), g.quantile(0.05), g.quantile(0.95))


def speed_effect(data):
    runs = data.runs
    model = data.vehicle_model()
    r = runs[runs.model == model]
    if r.speed_kmh.nunique() < 2:
        return None
    plt = pyplot()
    one = r[r.dx_m.isna()]
    two = r[r.dx_m.notna()]
    panels = [(one, "one train")] if len(one) else []
    if len(two):
        panels.append((two, "two trains (envelope over dx)"))
    fig, axes = plt.subplots(2, len(panels), figsize=(5.2 * len(panels), 7.0), squeeze=False)
    f1 = data.bridge.frequencies(1)[0]
    d = data.coach_length
    speeds = np.sort(r.speed_kmh.unique())
    for j, (frame, title) in enumerate(panels):
        for i, (q, scale, unit) in enumerate((("defl", 1e3, "peak deflection (mm)"),
                                              ("torsion", 1e6, "peak torsion (µrad)"))):
            ax = axes[i, j]
            for p in data.points:
                col = colname.deflection(p) if q == "defl" else colname.torsion(p)
                if frame is two:
                    per = frame.groupby(["speed_kmh", "dx_m"])[col]
                    med = per.median().groupby("speed_kmh").max()
                    lo = per.quantile(0.05).groupby("speed_kmh").max()
                    hi = per.quantile(0.95).groupby("speed_kmh").max()
                else:
                    med, lo, hi = _band(frame, col)
                c = POINT_COLOURS.get(p)
                ax.plot(med.index, med * scale, "o-", color=c, label=f"{p} median")
                ax.fill_between(med.index, lo * scale, hi * scale, color=c, alpha=0.2,
                                label=f"{p} 5-95 %")
            shown = [f1 * d / k * 3.6 for k in range(1, 6)]
            shown = [v for v in shown if speeds.min() * 0.95 <= v <= speeds.max() * 1.05]
            for n, v in enumerate(shown):
                # one legend entry for all: labels on the lines would collide
                ax.axvline(v, color="k", ls=":", lw=1,
                           label="resonance f1·d/i" if n == 0 else None)
            ax.set_xlabel("speed (km/h)")
            ax.set_ylabel(unit)
            ax.set_title(f"{title}, model {model}", fontsize=10)
            ax.grid(alpha=0.3)
        legend_above(axes[0, j], ncol=3)
    fig.tight_layout()
    marks = [f"{f1 * d / k * 3.6:.0f}" for k in range(1, 6)
             if speeds.min() * 0.95 <= f1 * d / k * 3.6 <= speeds.max() * 1.05]
    caption = (f"Peak deflection and torsional rotation at the output points against speed "
               f"(model {model}); lines: median over the samples, bands: 5-95 % percentiles; "
               f"for two trains the largest over dx of each. Dotted: resonance speeds "
               f"f1·d/i ({', '.join(marks) or 'none in the range'} km/h) with f1 = {f1:.3f} Hz "
               f"and the train's regular axle-group spacing d = {d:.1f} m (paper Figs. 19-20, "
               "24-25).")
    return Figure("speed", caption, fig)


def two_trains(data):
    runs = data.runs
    model = data.vehicle_model()
    r = runs[runs.model == model]
    two = r[r.dx_m.notna()]
    one = r[r.dx_m.isna()]
    if two.dx_m.nunique() < 2:
        return []
    items = []
    rows = []
    for v, frame in two.groupby("speed_kmh"):
        row = {"speed (km/h)": v}
        for q, name in (("defl", "max deflection"), ("torsion", "max torsion")):
            for p in data.points:
                col = colname.deflection(p) if q == "defl" else colname.torsion(p)
                means = frame.groupby("dx_m")[col].mean()
                row[f"dx for {name} at {p} (m)"] = float(means.idxmax())
        rows.append(row)
    items.append(Table("dx", f"The dx (m) at which the mean peak response over the samples is "
                       f"largest, per speed (model {model}; paper Table 5).", pd.DataFrame(rows)))
    if len(one):
        plt = pyplot()
        fig, axes = plt.subplots(1, 2, figsize=(10.4, 3.8))
        for ax, q, title in ((axes[0], "defl", "deflection"), (axes[1], "torsion", "torsion")):
            for p in data.points:
                col = colname.deflection(p) if q == "defl" else colname.torsion(p)
                two_max = two.groupby(["speed_kmh", "dx_m"])[col].mean().groupby("speed_kmh").max()
                one_max = one.groupby("speed_kmh")[col].mean()
                ratio = (two_max / one_max).dropna()
                ax.plot(ratio.index, ratio.values, "o-", color=POINT_COLOURS.get(p), label=p)
            ax.axhline(1.0, color="k", lw=0.8)
            ax.set_xlabel("speed (km/h)")
            ax.set_ylabel(f"two trains / one train, max {title} (-)")
            ax.grid(alpha=0.3)
            legend_above(ax)
        fig.tight_layout()
        items.append(Figure("ratio", "Ratio of the largest mean peak response with two trains "
                            "(over dx) to that with one train (paper Figs. 28-29).", fig))
    return items
