"""How the report's figures draw many lines and their legends.

Legends sit outside the plotting area, so they never hide a curve: above their axes for a few
entries (`legend_above`), or in a column at the figure's right for many (`legend_right`).
"""

from __future__ import annotations

# ten colours a reader tells apart in print (Okabe-Ito, then two darker tab10 hues); the line
# style and the marker change with them, so no two of ten HSLM trains look alike even in grey
LINE_COLOURS = ["#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#000000",
                "#8c564b", "#7f7f7f", "#bcbd22"]
LINE_STYLES = ["-", "--", "-.", ":"]
MARKERS = ["o", "s", "^", "v", "D", "P", "X", "*", "<", ">"]


def line_style(k):
    """Keyword arguments of the k-th line: colour, line style and marker."""
    return {"color": LINE_COLOURS[k % len(LINE_COLOURS)],
            "ls": LINE_STYLES[(k + k // len(LINE_COLOURS)) % len(LINE_STYLES)],
            "marker": MARKERS[(k + k // len(MARKERS)) % len(MARKERS)], "markevery": 0.12,
            "markersize": 3.5}


def legend_above(ax, fontsize=7, ncol=None):
    """The axes' legend in a row above it (no curve under it); nothing without labels."""
    handles, labels = ax.get_legend_handles_labels()
    if not handles:
        return None
    leg = ax.legend(handles, labels, loc="lower left", bbox_to_anchor=(0.0, 1.01),
                    ncol=ncol or min(len(labels), 4), fontsize=fontsize, frameon=False,
                    borderaxespad=0.0, handlelength=2.4)
    if ax.get_title():
        # the title goes above the legend, not through it
        fig = ax.figure
        height = leg.get_window_extent(fig.canvas.get_renderer()).height * 72.0 / fig.dpi
        ax.set_title(ax.get_title(), pad=height + 6.0, fontsize=ax.title.get_fontsize())
    return leg


def legend_right(fig, axes, fontsize=7, title=None):
    """One legend for ``axes`` in a column at the figure's right, the axes laid out beside it.

    Replaces ``fig.tight_layout()``: the axes get the width the legend leaves.
    """
    seen = {}
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            seen.setdefault(lab, h)
    if not seen:
        fig.tight_layout()
        return None
    leg = fig.legend(list(seen.values()), list(seen), loc="upper right",
                     bbox_to_anchor=(1.0, 1.0), fontsize=fontsize, frameon=False,
                     title=title, title_fontsize=fontsize, handlelength=3.0)
    width = leg.get_window_extent(fig.canvas.get_renderer()).width / fig.bbox.width
    fig.tight_layout(rect=(0.0, 0.0, max(0.5, 1.0 - width - 0.01), 1.0))
    return leg
