"""Drops the kernel's numba disk cache when any of the kernel's sources has changed.

numba keys a cached function on its own file's stamp and its own bytecode, not on the functions
it calls from other files. `run_chunk` (``step.py``) calls into ``rows.py``, ``lanes.py`` and
``tile_products.py``, so after an edit of one of those alone numba would load a `run_chunk`
compiled from the old code, silently. The kernel is therefore cached as one unit: the digest of
all its sources (and of `vbi_mc.vector_width`, which picks the tile width) is kept beside the
cache files, and on import a digest that differs removes every cached kernel function, so that
the next call compiles from the code as it is. A fresh checkout, whose cache is empty, loses
nothing.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

from vbi_mc import vector_width

KERNEL = Path(__file__).parent
MODULES = ("lanes", "rows", "step", "tile_products")    # the kernel's jitted modules
DIGEST_FILE = "kernel-sources.sha256"


def sources():
    """The files whose code is compiled into `run_chunk`."""
    return [KERNEL / f"{m}.py" for m in MODULES] + [Path(vector_width.__file__)]


def digest(paths):
    """SHA-256 of the files' names and contents, in the order given."""
    h = hashlib.sha256()
    for p in paths:
        h.update(Path(p).name.encode() + b"\0" + Path(p).read_bytes() + b"\0")
    return h.hexdigest()


def cached_files(cache_dir):
    """The cache's index and data files of the kernel's modules in ``cache_dir``."""
    cache_dir = Path(cache_dir)
    if not cache_dir.is_dir():
        return []
    return sorted(p for p in cache_dir.iterdir()
                  if p.suffix in (".nbi", ".nbc") and p.name.split(".", 1)[0] in MODULES)


def drop_if_stale(cache_dir, current):
    """Remove the kernel's cache files in ``cache_dir`` unless the digest kept there is
    ``current``; then keep ``current``. Returns the files removed. Where the cache directory
    cannot be written, numba cannot cache there either: nothing to do."""
    cache_dir = Path(cache_dir)
    kept = cache_dir / DIGEST_FILE
    try:
        if kept.read_text().strip() == current:
            return []
    except OSError:
        pass
    removed = []
    for p in cached_files(cache_dir):
        try:
            p.unlink()
            removed.append(p)
        except FileNotFoundError:      # another process removed it first
            pass
        except OSError:
            return removed
    try:
        cache_dir.mkdir(parents=True, exist_ok=True)
        tmp = cache_dir / f"{DIGEST_FILE}.{os.getpid()}"
        tmp.write_text(current + "\n")
        tmp.replace(kept)              # atomic: a process reading it sees one digest or the other
    except OSError:
        pass
    return removed


def cache_dir_of(dispatcher):
    """Where numba keeps ``dispatcher``'s cache (beside the source, or the per-user cache where
    the package cannot be written); None for a numba without that attribute."""
    return getattr(getattr(dispatcher, "_cache", None), "_cache_path", None)


def check(dispatcher):
    """Drop the kernel's cache if its sources changed since it was written (at import)."""
    where = cache_dir_of(dispatcher)
    if where is None:
        return []
    return drop_if_stale(where, digest(sources()))
