"""A user's sample table (``[sampling] design = "table"``): read, checked, kept with the results.

``samples_file`` names a CSV (``.csv``) or Parquet (``.parquet``, ``.pq``) file, relative to the
campaign file. Its columns are the campaign's distributed inputs, by their names in the runs
table (``speed_kmh``, ``dx_m``, ``bridge.damping_ratio``, ``train.body_mass_factor``, ...), each
once; optional ``matrix`` and ``row`` columns make it a pick-freeze design
(`vbi_mc.assess.reliability.sensitivity`). Every problem is one `SpecError` line naming the file,
and where it applies the column and the row (data rows counted from 1; a CSV's line is the row
+ 1, under its header): an unknown column (with the closest name), a missing input, a value that
is not a finite number, out of the input's allowed range or outside the support of the
distribution the campaign file gives it.

A run keeps a copy beside its ``campaign.toml`` (`keep_copy`), which is read in its place when
the results directory is opened, so results stay readable when the original moves; the spec
hash covers the table's SHA-256, so an edited table is a different campaign.
"""

from __future__ import annotations

import difflib
import hashlib
import math
from pathlib import Path

import numpy as np
import pandas as pd

from vbi_mc.assess.reliability.sensitivity import AB_PREFIX, MATRIX, ROW
from vbi_mc.campaign.schema.tables import UNCERTAIN
from vbi_mc.campaign.schema.values import LIMITS, SpecError, excerpt, shorten

SUFFIXES = {".csv": "csv", ".parquet": "parquet", ".pq": "parquet"}
COPY_STEM = "samples_table"     # the results directory's copy: samples_table.<suffix>
# allowed ranges of the design inputs that are not [uncertain] parameters (as the schema's)
RANGES = {"speed_kmh": (1.0, 1000.0), "dx_m": (0.0, 10_000.0)}
MAX_BYTES = 256 << 20


def _ranges(name):
    return RANGES.get(name) or UNCERTAIN[name][1]


def given(camp):
    """The ``samples_file`` string of the campaign file (None without one)."""
    return camp.raw.get("sampling", {}).get("samples_file")


def path_of(camp):
    """The table's path: beside the campaign file, or a results directory's own copy."""
    name = given(camp)
    folder = Path(camp.path).parent
    path = folder / name
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES:
        raise SpecError(shorten(f"{camp.path}: [sampling] samples_file = {excerpt(name)}: "
                                "allowed a .csv or .parquet file"))
    copy = folder / f"{COPY_STEM}{suffix}"
    if not path.is_file() and (folder / "spec.json").is_file() and copy.is_file():
        return copy
    return path


def keep_copy(camp, out):
    """Copy a table design's file into the results directory ``out`` (nothing otherwise)."""
    if camp.design != "table" or given(camp) is None:
        return
    src = path_of(camp)
    dst = Path(out) / f"{COPY_STEM}{src.suffix.lower()}"
    if src.resolve() != dst.resolve():
        dst.write_bytes(src.read_bytes())


def read(camp, names):
    """(the table's checked points, its SHA-256): one column per name (and matrix, row)."""
    path = path_of(camp)
    where = f"{camp.path}: [sampling] samples_file = {excerpt(given(camp))}"
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise SpecError(f"{where}: cannot read {path} ({exc.strerror})") from None
    if len(data) > MAX_BYTES:
        raise SpecError(f"{where}: {path} has {len(data)} bytes: at most {MAX_BYTES}")
    try:
        frame = (pd.read_csv(path, dtype=str, keep_default_na=False, skipinitialspace=True)
                 if SUFFIXES[path.suffix.lower()] == "csv" else pd.read_parquet(path))
    except Exception as exc:   # pandas and pyarrow raise many types for a damaged file
        raise SpecError(shorten(f"{path}: not a readable {SUFFIXES[path.suffix.lower()]} "
                                f"table ({type(exc).__name__}: {exc})")) from None
    checked = _checked(camp, path, frame, names)
    return checked, hashlib.sha256(data).hexdigest()


def _checked(camp, path, frame, names):
    csv = SUFFIXES[path.suffix.lower()] == "csv"
    frame.columns = [str(c).strip() for c in frame.columns]
    allowed = [*names, MATRIX, ROW]
    for col in frame.columns:
        if col not in allowed and (col in UNCERTAIN or col in RANGES):
            raise SpecError(shorten(f"{path}: column {col!r}: {camp.path} does not give this "
                                    "input as a distribution ([uncertain] or [sampling]): "
                                    "declare it there, or leave the column out"))
        if col not in allowed:
            close = difflib.get_close_matches(col, allowed, n=1, cutoff=0.6)
            hint = f"did you mean {close[0]!r}? " if close else ""
            raise SpecError(shorten(f"{path}: column {col!r} is not a distributed input of "
                                    f"{camp.path}: {hint}allowed {allowed}"))
    if frame.columns.duplicated().any():
        raise SpecError(f"{path}: column {frame.columns[frame.columns.duplicated()][0]!r} "
                        "appears twice")
    for name in names:
        if name not in frame:
            raise SpecError(shorten(f"{path}: no column {name!r}: every input the campaign "
                                    f"gives as a distribution needs one ({names})"))
    if frame.empty:
        raise SpecError(f"{path}: the table has no rows")
    if len(frame) > LIMITS["cases"]:
        raise SpecError(f"{path}: {len(frame)} rows: at most {LIMITS['cases']}")
    dists = {v.name: v.dist for v in camp.variables if not v.is_grid}
    out = pd.DataFrame({name: _numbers(path, frame[name], name, csv) for name in names})
    for name in names:
        _in_range(path, out[name].to_numpy(), name, dists[name], csv)
    if MATRIX in frame or ROW in frame:
        out[MATRIX], out[ROW] = _pick_freeze(path, frame, names, csv)
    return out


def _at(row, csv):
    """A data row (from 0) in words: counted from 1, with the CSV's line under its header."""
    return f"row {row + 1}" + (f" (line {row + 2})" if csv else "")


def _numbers(path, column, name, csv):
    values = pd.to_numeric(column, errors="coerce").to_numpy(dtype=float)
    bad = np.flatnonzero(~np.isfinite(values))
    if bad.size:
        i = int(bad[0])
        raw = column.iloc[i]
        what = "an empty cell" if str(raw).strip() == "" or raw is None else repr(raw)
        raise SpecError(shorten(f"{path}: column {name!r}, {_at(i, csv)}: {what} is not a "
                                "finite number"))
    return values


def _in_range(path, values, name, dist, csv):
    lo, hi = _ranges(name)
    a, b = (float(x) for x in dist.support())
    for low, high, what in ((lo, hi, "the allowed range"),
                            (a, b, f"the support of its distribution scipy.stats."
                                   f"{dist.dist.name} in the campaign file")):
        out = np.flatnonzero((values < low) | (values > high))
        if out.size:
            i = int(out[0])
            raise SpecError(shorten(f"{path}: column {name!r}, {_at(i, csv)}: {values[i]:g} "
                                    f"lies outside {what}, {_span(low, high)}"))


def _span(low, high):
    return f"{low:g} .. {high:g}" if math.isfinite(low) or math.isfinite(high) else "any"


def _pick_freeze(path, frame, names, csv):
    """The ``matrix`` and ``row`` columns of a user's pick-freeze table, checked."""
    for col in (MATRIX, ROW):
        if col not in frame:
            raise SpecError(f"{path}: a pick-freeze table needs both 'matrix' and 'row' "
                            f"columns: {col!r} is missing")
    labels = ["A", "B", *(f"{AB_PREFIX}{n}" for n in names)]
    matrix = frame[MATRIX].astype(str).str.strip()
    for i, lab in enumerate(matrix):
        if lab not in labels:
            raise SpecError(shorten(f"{path}: column 'matrix', {_at(i, csv)}: {lab!r}: "
                                    f"allowed {labels}"))
    rows = pd.to_numeric(frame[ROW], errors="coerce").to_numpy(dtype=float)
    bad = np.flatnonzero(~np.isfinite(rows) | (rows < 0) | (rows != np.round(rows)))
    if bad.size:
        i = int(bad[0])
        raise SpecError(f"{path}: column 'row', {_at(i, csv)}: {excerpt(frame[ROW].iloc[i])} "
                        "is not an integer >= 0")
    dup = pd.DataFrame({MATRIX: matrix, ROW: rows}).duplicated()
    if dup.any():
        i = int(np.flatnonzero(dup)[0])
        raise SpecError(f"{path}: {_at(i, csv)}: matrix {matrix.iloc[i]!r} row "
                        f"{int(rows[i])} appears twice")
    return matrix.to_numpy(), rows.astype(int)
