"""Report section: representative time histories and their spectra.
"""

from __future__ import annotations

import numpy as np
import scipy.signal

from vbi_mc.assess import columns as colname
from vbi_mc.output.render import Figure, pyplot
from vbi_mc.output.report.data import POINT_COLOURS, passage_label
from vbi_mc.output.report.style import legend_above


def history_figures(data):
    items = []
    if not data.histories:
        return items
    plt = pyplot()
    for case, smp, h in data.histories[:4]:
        t = h.t_s.to_numpy()
        fig, axes = plt.subplots(3, 2, figsize=(10.4, 8.6))
        for p in data.points:
            c = POINT_COLOURS.get(p)

            def channel(quantity, point=p, h=h):
                return h[colname.history(quantity, point)]

            axes[0, 0].plot(t, channel("deflection") * 1e3, color=c, lw=0.8, label=p)
            axes[1, 0].plot(t, channel("torsion") * 1e6, color=c, lw=0.8, label=p)
            axes[2, 0].plot(t, channel("stress_top") / 1e6, color=c, lw=0.8, label=f"{p} top")
            axes[2, 0].plot(t, channel("stress_bottom") / 1e6, color=c, lw=0.8, ls="--",
                            label=f"{p} bottom")
            fs = 1.0 / (t[1] - t[0])
            for ax, col, scale in ((axes[0, 1], colname.history("deflection", p), 1e3),
                                   (axes[1, 1], colname.history("torsion", p), 1e6)):
                f, s = scipy.signal.periodogram(h[col].to_numpy() * scale, fs=fs)
                ax.semilogy(f[1:], s[1:], color=c, lw=0.8, label=p)
            acc = h[colname.history("acceleration", p)].to_numpy()
            if np.any(acc != 0):   # the static model has no inertia
                f, s = scipy.signal.periodogram(acc, fs=fs)
                axes[2, 1].semilogy(f[1:], s[1:], color=c, lw=0.8, label=p)
        labels = [("deflection (mm)", "deflection PSD (mm²/Hz)"),
                  ("torsion (µrad)", "torsion PSD (µrad²/Hz)"),
                  ("bending stress (MPa, tension +)", "deck acceleration PSD ((m/s²)²/Hz)")]
        for i, (left, right) in enumerate(labels):
            axes[i, 0].set_xlabel("time (s)")
            axes[i, 0].set_ylabel(left)
            axes[i, 1].set_xlabel("frequency (Hz)")
            axes[i, 1].set_ylabel(right)
            axes[i, 1].set_xlim(0, 50)
            lines = [ln.get_ydata() for ln in axes[i, 1].get_lines()]
            if lines:
                top = max(float(np.max(y)) for y in lines)
                # a spectrum's floor is roundoff, decades below anything readable
                axes[i, 1].set_ylim(bottom=max(axes[i, 1].get_ylim()[0], 1e-8 * top))
            for ax in axes[i]:
                ax.grid(alpha=0.3)
                if ax.get_legend_handles_labels()[0]:
                    legend_above(ax, ncol=3)
                else:
                    ax.text(0.5, 0.5, "zero (no inertia in this model)", ha="center",
                            transform=ax.transAxes)
        fig.suptitle(f"{passage_label(case)}, sample {smp}", fontsize=10)
        fig.tight_layout()
        items.append(Figure(f"history_c{int(case.get('case_id', 0))}_s{smp}",
                            f"Time histories at the output points and their spectra: "
                            f"{passage_label(case)}, sample {smp} (paper Figs. 11-12, 14-16, "
                            "22-23).",
                            fig))
    return items
