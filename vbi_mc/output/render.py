"""Typesetting of a report: one document, rendered as self-contained HTML and as an A4 PDF.

A report is a list of `Section` (title, text, items), each item a `Table` (a DataFrame with a
caption) or a `Figure` (a matplotlib figure with a caption). Every table is formatted once, by
`table_grid`, into the strings that both renderers print; every figure is rasterised once, by
`_png`. The PDF is typeset by fpdf2 (pure Python, on PyPI) in the DejaVu Sans font that
matplotlib ships, so the same campaign gives the same PDF on every machine.
"""

from __future__ import annotations

import base64
import html
import io
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from vbi_mc import __version__


@dataclass
class Figure:
    name: str
    caption: str
    fig: object


@dataclass
class Table:
    name: str
    caption: str
    frame: pd.DataFrame


@dataclass
class Section:
    """A heading, its text and items; ``absent``: the text says why the campaign has none."""

    title: str
    text: str = ""
    items: list = field(default_factory=list)
    absent: bool = False


def pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def fmt(v):
    if v is None:
        return "–"
    if isinstance(v, (bool, np.bool_)):
        return "yes" if v else "no"
    if isinstance(v, (int, np.integer)):
        return f"{v:d}"
    if isinstance(v, (float, np.floating)):
        if not np.isfinite(v):
            return "∞" if v > 0 else ("−∞" if v < 0 else "–")
        return f"{v:.4g}"
    return str(v)


FIGURE_DPI = 200          # print resolution of the embedded PNGs (figures are placed at ≤ 1:1)
ZERO_RTOL = 1e-8          # |v| ≤ ZERO_RTOL · (its quantity's scale) is shown as 0, see `_zeros`
MARGIN_MM = 12.0
BODY_PT, CAPTION_PT, TABLE_PT, FOOT_PT = 10.0, 9.0, 8.5, 8.0
H1_PT, H2_PT = 17.0, 13.0
SHORT_CELL = 12           # cells of at most this many characters are not wrapped
SHRINK = 0.7              # a figure may be printed this much smaller to stay on its page
_PT_MM = 25.4 / 72.0
_UNIT = re.compile(r"\(([^()]+)\)\s*$")


@dataclass
class _Grid:
    """A table as the strings a reader sees.

    Attributes
    ----------
    header : list of str
        Column headers.
    rows : list of list of str
        Formatted cells, one list per row (`fmt`, with the zero rule of `_zeros`).
    numeric : list of list of bool
        Whether each cell holds a number (right-aligned, tabular figures).
    bad : list of bool
        Whether each row is a failed verdict (highlighted).
    """

    header: list
    rows: list
    numeric: list
    bad: list


def _is_number(v):
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(
        v, (bool, np.bool_))


def _zeros(frame):
    """Which cells are numerically zero: a boolean array of the frame's shape.

    The rule: a finite float ``v`` is shown as 0 when ``|v| <= ZERO_RTOL * s``, where ``s`` is
    the largest finite magnitude among the cells of its column that hold the same quantity.
    A column holds one quantity when its header ends in a unit in parentheses, "(mm)", "(-)";
    otherwise, when the table has a column named ``unit``, the rows sharing a unit form a group;
    a column with neither (for example "mean" in a table whose rows are different quantities)
    is left alone, because a scale taken across units (Pa beside rad) would call genuine small
    values zero. 1e-8 sits above the roundoff floor of a double-precision solve (machine
    epsilon 2.2e-16 times condition numbers up to ~1e7) and far below any difference that four
    significant digits can show. A column whose every value is roundoff has no scale to
    compare with and is printed as it is.
    """
    out = np.zeros(frame.shape, dtype=bool)
    units = frame["unit"].astype(str).to_numpy() if "unit" in frame.columns else None
    for j, col in enumerate(frame.columns):
        if _UNIT.search(str(col)):
            groups = np.zeros(len(frame), dtype=object)
        elif units is not None and col != "unit":
            groups = units
        else:
            continue
        values = np.array([float(v) if _is_number(v) and not isinstance(v, (int, np.integer))
                           else np.nan for v in frame.iloc[:, j]])
        mag = np.abs(values)
        for g in set(groups):
            sel = (groups == g) & np.isfinite(mag)
            if sel.any():
                out[sel, j] = mag[sel] <= ZERO_RTOL * mag[sel].max()
    return out


def table_grid(t):
    """Format a `Table` once, for every renderer."""
    frame = t.frame
    zero = _zeros(frame)
    rows, numeric, bad = [], [], []
    for i, (_, row) in enumerate(frame.iterrows()):
        # -0.0 is zero too: "-0" would read as a tiny negative value
        rows.append(["0" if zero[i, j] or (_is_number(v) and v == 0) else fmt(v)
                     for j, v in enumerate(row)])
        numeric.append([_is_number(v) for v in row])
        bad.append("verdict" in frame.columns and row["verdict"] != "met")
    return _Grid([str(c) for c in frame.columns], rows, numeric, bad)


CSS = """
body { font-family: DejaVu Sans, -apple-system, Segoe UI, Helvetica, Arial, sans-serif;
       margin: 2em auto; max-width: 1100px; color: #222; line-height: 1.4; }
h1 { border-bottom: 2px solid #446; padding-bottom: .2em; }
h2 { color: #334; margin-top: 2em; border-bottom: 1px solid #ccd; }
table { border-collapse: collapse; font-size: 12px; margin: .5em 0 1.2em; }
th, td { border: 1px solid #ccd; padding: 3px 6px; text-align: left; vertical-align: top;
         overflow-wrap: break-word; }
th { background: #eef; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
tr.bad td { background: #fdd; }
figure { margin: 1em 0 2em; } figure img { max-width: 100%; height: auto; border: 1px solid #eee; }
figcaption, p.caption { font-size: 13px; color: #444; }
@page { size: A4 landscape; margin: 12mm; }
@media print {
  body { margin: 0; max-width: none; }
  table { font-size: 8.5pt; }
  thead { display: table-header-group; }
  tr, figure { break-inside: avoid; }
  h2, p.caption { break-after: avoid; }
  figure img { width: auto; height: auto; max-height: 160mm; }
  figcaption, p.caption { font-size: 9pt; }
}
"""


def html_table(t):
    """A `Table` as its caption and an HTML table of the `table_grid` strings."""
    g = table_grid(t)
    head = "".join(f"<th>{html.escape(c)}</th>" for c in g.header)
    body = []
    for cells, numeric, bad in zip(g.rows, g.numeric, g.bad, strict=True):
        tds = "".join(f'<td class="num">{html.escape(v)}</td>' if num
                      else f"<td>{html.escape(v)}</td>"
                      for v, num in zip(cells, numeric, strict=True))
        body.append(f'<tr{" class=bad" if bad else ""}>{tds}</tr>')
    return (f'<p class="caption">{html.escape(t.caption)}</p>'
            f'<table id="{html.escape(t.name)}"><thead><tr>{head}</tr></thead>'
            f"<tbody>{''.join(body)}</tbody></table>")


def _png(fig, dpi=None):
    """Rasterise a figure once: opaque RGB PNG bytes at ``dpi`` (default `FIGURE_DPI`).

    The alpha channel is dropped (white background) because a PDF stores it as a second image
    (a soft mask), doubling the embedded data for a plot that is opaque anyway.
    """
    from PIL import Image

    dpi = FIGURE_DPI if dpi is None else dpi
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, facecolor="white")
    buf.seek(0)
    out = io.BytesIO()
    Image.open(buf).convert("RGB").save(out, format="PNG", dpi=(dpi, dpi))
    return out.getvalue()


def figure_pngs(secs):
    """Every figure of the sections rasterised once: ``id(figure) -> PNG bytes``."""
    return {id(i.fig): _png(i.fig) for s in secs for i in s.items if isinstance(i, Figure)}


def _figure_size_in(item):
    """A figure's natural size (width, height) in inches."""
    w, h = item.fig.get_size_inches()
    return float(w), float(h)


def render_html(title, secs, pngs=None):
    """The report as one self-contained HTML page (figures embedded as PNG data URIs).

    Parameters
    ----------
    title : str
    secs : list of Section
    pngs : dict, optional
        ``id(figure) -> PNG bytes`` from `figure_pngs`, to share the rasterisation with the PDF.
    """
    pngs = pngs if pngs is not None else figure_pngs(secs)
    parts = [f"<!DOCTYPE html><html lang=en><head><meta charset=utf-8>"
             f"<title>{html.escape(title)}</title><style>{CSS}</style></head><body>"
             f"<h1>{html.escape(title)}</h1>"]
    for s in secs:
        parts.append(f"<section><h2>{html.escape(s.title)}</h2>")
        if s.text:
            parts.append(f"<p>{html.escape(s.text)}</p>")
        for item in s.items:
            if isinstance(item, Table):
                parts.append(html_table(item))
            else:
                # natural size: CSS inches are 96 px, so the PNG's extra pixels serve print
                w, h = _figure_size_in(item)
                data = base64.b64encode(pngs[id(item.fig)]).decode()
                parts.append(f'<figure id="fig-{html.escape(item.name)}"><img alt="'
                             f'{html.escape(item.name)}" width="{round(w * 96)}" '
                             f'height="{round(h * 96)}" src="data:image/png;base64,{data}">'
                             f"<figcaption>{html.escape(item.caption)}</figcaption></figure>")
        parts.append("</section>")
    parts.append("</body></html>")
    return "".join(parts)


def pdf_renderer():
    """The name and version of what typesets the PDF, as written into it."""
    import fpdf

    return f"fpdf2 {fpdf.__version__}"


def _font_dir():
    """matplotlib's bundled TrueType fonts: present wherever matplotlib is installed."""
    import matplotlib

    return Path(matplotlib.get_data_path()) / "fonts" / "ttf"


def _new_pdf(title, created=None):
    """An empty A4 document with the report's fonts, margins, footer and metadata."""
    from fpdf import FPDF

    class _Doc(FPDF):
        def footer(self):
            # print furniture only: who made it and where the reader is
            self.set_y(-MARGIN_MM + 2.0)
            self.set_font("dejavu", size=FOOT_PT)
            self.set_text_color(110)
            self.cell(0, FOOT_PT * _PT_MM * 1.2,
                      f"vbi-mc {__version__} · typeset by {pdf_renderer()} · "
                      f"page {self.page_no()} of {{nb}}", align="R")

    # A4 landscape: the report's figures are 10.4 in (264 mm) wide, and fit its 273 mm at 1:1
    pdf = _Doc(orientation="L", unit="mm", format="A4")
    fonts = _font_dir()
    pdf.add_font("dejavu", "", str(fonts / "DejaVuSans.ttf"))
    pdf.add_font("dejavu", "B", str(fonts / "DejaVuSans-Bold.ttf"))
    pdf.set_margins(MARGIN_MM, MARGIN_MM, MARGIN_MM)
    pdf.set_auto_page_break(True, margin=MARGIN_MM + 4.0)
    pdf.alias_nb_pages()
    pdf.set_title(title)
    pdf.set_creator(f"vbi-mc {__version__}")
    pdf.set_subject("serviceability report; the same document as report.html")
    if created is not None:
        # the results' date, not the clock's: the same results give the same bytes, like the HTML
        pdf.set_creation_date(created)
    return pdf


def _pdf_text(pdf, text, size, colour=34, bold=False, after=1.5):
    """A left-aligned paragraph across the text width, then ``after`` mm of space."""
    pdf.set_font("dejavu", "B" if bold else "", size)
    pdf.set_text_color(colour)
    pdf.multi_cell(0, size * _PT_MM * 1.35, text, align="L", new_x="LMARGIN", new_y="NEXT")
    pdf.ln(after)


def _text_height(pdf, text, size, width=0, bold=False):
    """The height (mm) that `_pdf_text` would take, without drawing."""
    pdf.set_font("dejavu", "B" if bold else "", size)
    return pdf.multi_cell(width, size * _PT_MM * 1.35, text, align="L", dry_run=True,
                          output="HEIGHT")


def _room(pdf):
    """What is left (mm) above the bottom margin of the current page."""
    return pdf.page_break_trigger - pdf.get_y()


def _figure_box(pdf, item, room=None):
    """(width, height, caption height) in mm of a figure as it will be placed: at its natural
    size, or scaled down to fit a page (or ``room`` mm, when given)."""
    w_in, h_in = _figure_size_in(item)
    cap = _text_height(pdf, item.caption, CAPTION_PT) + 2.0
    full = pdf.page_break_trigger - pdf.t_margin if room is None else room
    scale = min(1.0, pdf.epw / (w_in * 25.4), (full - cap) / (h_in * 25.4))
    return w_in * 25.4 * scale, h_in * 25.4 * scale, cap


def _fits_here(pdf, item):
    """Whether a figure goes on this page, scaled to at least SHRINK of its page size, rather
    than leaving the rest of the page empty."""
    _, h, cap = _figure_box(pdf, item)
    return _room(pdf) >= SHRINK * h + cap


def _pdf_figure(pdf, item, png):
    """A figure at its natural size, or scaled down to fit the page, caption below."""
    w, h, cap = _figure_box(pdf, item)
    if _room(pdf) < h + cap:
        if _fits_here(pdf, item):
            w, h, cap = _figure_box(pdf, item, _room(pdf))
        else:
            pdf.add_page()
    pdf.image(io.BytesIO(png), x=pdf.l_margin, y=pdf.get_y(), w=w, h=h, alt_text=item.name)
    pdf.set_y(pdf.get_y() + h + 1.0)
    _pdf_text(pdf, item.caption, CAPTION_PT, colour=68, after=4.0)


def _column_widths(pdf, g, pad):
    """Natural (one line) and least (longest word) widths of each column, in mm."""
    def width(text, bold):
        pdf.set_font("dejavu", "B" if bold else "", TABLE_PT)
        return pdf.get_string_width(text)

    # a word longer than a third of the page (a hash, a path) may break inside itself
    cap = pdf.epw / 3.0
    natural, least = [], []
    for j, head in enumerate(g.header):
        column = [r[j] for r in g.rows]
        natural.append(max([width(head, True)] + [width(v, False) for v in column]) + pad)
        # headers wrap at words; a short cell ("[0, 0.185]", "span 3") reads better whole
        pieces = [(w, True) for w in head.split()]
        for v in column:
            pieces += [(v, False)] if len(v) <= SHORT_CELL else [(w, False) for w in v.split()]
        least.append(min(cap, max((width(w, b) for w, b in pieces), default=0.0)) + pad)
    return np.array(natural), np.array(least)


def _column_groups(natural, least, width):
    """Split columns into groups that fit ``width``, repeating column 0 as the row key.

    Returns a list of (column indices, widths in mm).
    """
    n = len(natural)
    if least.sum() <= width or n == 1:
        return [(list(range(n)), _fit(natural, least, width))]
    groups, current = [], [0]
    for j in range(1, n):
        if least[current + [j]].sum() > width and len(current) > 1:
            groups.append(current)
            current = [0]
        current.append(j)
    groups.append(current)
    return [(cols, _fit(natural[cols], least[cols], width)) for cols in groups]


def _fit(natural, least, width):
    """Column widths: natural if they fit, else least plus a share of the room left.

    The share of each column is proportional to what it lacks of its natural width (the way a
    browser lays out an automatic-width table), so short columns stay on one line.
    """
    if natural.sum() <= width:
        return natural
    least = np.minimum(least, width / len(least)) if least.sum() > width else least
    lack = natural - least
    room = width - least.sum()
    return least + (lack / lack.sum() * room if lack.sum() > 0 else 0.0)


def _pdf_table(pdf, t, g):
    """A table in 8.5 pt, wrapped in its columns, split into column groups when too wide."""
    from fpdf.fonts import FontFace

    pad = 1.2
    natural, least = _column_widths(pdf, g, 2 * pad + 0.4)
    # a hair inside the text width: fpdf2 refuses a table wider than it by rounding alone
    groups = _column_groups(natural, least, pdf.epw - 0.01)
    line = TABLE_PT * _PT_MM * 1.25
    for k, (cols, widths) in enumerate(groups):
        caption = t.caption
        if len(groups) > 1:
            shown = ", ".join(str(c + 1) for c in cols)
            caption = (f"{t.caption} (part {k + 1} of {len(groups)}: columns {shown} of "
                       f"{len(g.header)})" if k == 0 else
                       f"{t.name}, part {k + 1} of {len(groups)}: columns {shown} of "
                       f"{len(g.header)}.")
        # keep the caption with the header and the first rows
        need = _text_height(pdf, caption, CAPTION_PT) + 4 * line + 6.0
        if _room(pdf) < need:
            pdf.add_page()
        _pdf_text(pdf, caption, CAPTION_PT, colour=68, after=1.0)
        pdf.set_font("dejavu", "", TABLE_PT)
        pdf.set_text_color(34)
        pdf.set_draw_color(204, 204, 221)
        with pdf.table(width=float(widths.sum()), col_widths=[float(w) for w in widths],
                       align="LEFT", v_align="TOP", text_align="LEFT", line_height=line,
                       padding=(0.6, pad, 0.6, pad), repeat_headings=1,
                       headings_style=FontFace(emphasis="BOLD", fill_color=(238, 238, 255)),
                       ) as table:
            head = table.row()
            for c in cols:
                head.cell(g.header[c])
            for cells, numeric, bad in zip(g.rows, g.numeric, g.bad, strict=True):
                row = table.row()
                style = FontFace(fill_color=(255, 221, 221)) if bad else None
                for c in cols:
                    row.cell(cells[c], align="RIGHT" if numeric[c] else "LEFT", style=style)
        pdf.ln(4.0)


def render_pdf(path, title, secs, pngs=None, created=None):
    """Write the PDF: the HTML's document typeset on A4 pages; returns its number of pages.

    Same title, sections, texts, captions, table cells (formatted by `table_grid`) and figures (the
    PNGs of `_png`) in the same order as `render_html`. Tables are set in 8.5 pt, wrapped in
    their columns, their header repeated on every page, and split into column groups (the first
    column repeated) when even wrapped they are wider than the page; figures are placed at
    their natural size or scaled down to fit, never up, so 200 dpi PNGs print at ≥ 200 dpi.

    Parameters
    ----------
    path : path-like
    title : str
    secs : list of Section
    pngs : dict, optional
        ``id(figure) -> PNG bytes`` from `figure_pngs`.
    created : datetime.datetime, optional
        The document's creation date (default: now).

    Returns
    -------
    int
        Number of pages written.
    """
    pngs = pngs if pngs is not None else figure_pngs(secs)
    pdf = _new_pdf(title, created)
    pdf.add_page()
    _pdf_text(pdf, title, H1_PT, colour=34, bold=True, after=1.0)
    pdf.set_draw_color(68, 68, 102)
    pdf.set_line_width(0.6)
    pdf.line(pdf.l_margin, pdf.get_y(), pdf.l_margin + pdf.epw, pdf.get_y())
    pdf.ln(3.0)
    for s in secs:
        # a heading never ends a page: keep it with its text and the start of its first item
        first = s.items[0] if s.items else None
        if isinstance(first, Figure):
            _, h, cap = _figure_box(pdf, first)
            start = SHRINK * h + cap
        else:
            start = 40.0 if first is not None else 0.0
        need = _text_height(pdf, s.title, H2_PT, bold=True) + start + 4.0
        if s.text:
            need += _text_height(pdf, s.text, BODY_PT)
        if _room(pdf) < need:
            pdf.add_page()
        pdf.start_section(s.title)
        _pdf_text(pdf, s.title, H2_PT, colour=51, bold=True, after=0.5)
        pdf.set_draw_color(204, 204, 221)
        pdf.set_line_width(0.3)
        pdf.line(pdf.l_margin, pdf.get_y(), pdf.l_margin + pdf.epw, pdf.get_y())
        pdf.ln(2.0)
        if s.text:
            _pdf_text(pdf, s.text, BODY_PT, after=2.0)
        for item in s.items:
            if isinstance(item, Table):
                _pdf_table(pdf, item, table_grid(item))
            else:
                _pdf_figure(pdf, item, pngs[id(item.fig)])
    pdf.output(str(path))
    return pdf.page_no()


