"""Per-process reuse of what a rigid-track solve derives from its case alone.

The per-chunk coupling matrices of `vbi_mc.solve.integrators.rigid` (where the axles are, their
rows in modal coordinates and the Woodbury matrices of every step) depend on the bridge, the
passages, the time grid and the modes, never on the track profiles. A campaign solves a case
in several batches and subset simulation solves it once per MCMC step; each worker keeps the
chunks of the last few cases here and every later solve of the same case reads them instead
of computing them again. The same arrays are read, so the results are bit-identical.

An entry is keyed by a digest (`digest`) of every array the chunks are computed from, and filled
chunk by chunk as the first solve of the case computes them. The cache holds at most
`MAX_ENTRIES` cases and `MAX_BYTES` in all (the oldest go first; a case larger than the budget
is not kept). Setting the environment variable ``VBI_MC_CASE_CACHE=0`` turns it off, and with
it the output rows each bridge keeps (`vbi_mc.solve.recording`).
`builds` counts the case-level builds of this process (a solve that found nothing to reuse),
`chunks_built` the chunks of matrices computed;
the brief solves that load the compiled step (`vbi_mc.solve.precompile`) are not counted.
"""

from __future__ import annotations

import hashlib
import os
import threading
import weakref
from collections import OrderedDict
from contextlib import contextmanager

import numpy as np

MAX_ENTRIES = 4
MAX_BYTES = 256 * 2**20
ENV = "VBI_MC_CASE_CACHE"

_LOCK = threading.Lock()
_ENTRIES = OrderedDict()      # key -> Entry, oldest first
_COUNTS = {"builds": 0, "hits": 0, "chunks": 0}
_BRIDGES = weakref.WeakKeyDictionary()   # bridge -> {key: what solves derived from it}
_LOCAL = threading.local()    # .bypass: solves of this thread neither read nor fill the cache


class Entry:
    """The chunks of one case, in order, as far as a solve has computed them."""

    def __init__(self):
        self.chunks, self.nbytes, self.kept = [], 0, True


def enabled():
    """Whether solves reuse case-level arrays (``VBI_MC_CASE_CACHE`` is not ``"0"``)."""
    return os.environ.get(ENV, "1").strip() != "0"


@contextmanager
def bypass():
    """Within this block the solves of this thread leave the cache alone and count nothing
    (the brief solves that load the compiled step, `vbi_mc.solve.precompile`)."""
    before = getattr(_LOCAL, "bypass", False)
    _LOCAL.bypass = True
    try:
        yield
    finally:
        _LOCAL.bypass = before


def budget():
    """Bytes the cache may hold in one process beside the batch it solves: `MAX_BYTES`, or 0
    when it is off (`vbi_mc.campaign.memory` counts it in a worker's memory)."""
    return MAX_BYTES if enabled() else 0


def builds():
    """Case-level builds in this process since the last `reset`: solves that reused nothing."""
    return _COUNTS["builds"]


def chunks_built():
    """Chunks of coupling matrices computed in this process since the last `reset` (cached or
    not): with the cache, a case's chunks once; without, every solve's."""
    return _COUNTS["chunks"]


def hits():
    """Solves in this process since the last `reset` that reused a case's arrays."""
    return _COUNTS["hits"]


def reset():
    """Forget every entry and set the counters to zero."""
    with _LOCK:
        _ENTRIES.clear()
        _BRIDGES.clear()
        _COUNTS.update(builds=0, hits=0, chunks=0)


def entries():
    """Cases held by the cache now."""
    with _LOCK:
        return len(_ENTRIES)


def held_chunks():
    """Chunks held by the cache now, of all its cases."""
    with _LOCK:
        return sum(len(e.chunks) for e in _ENTRIES.values())


def held_bytes():
    """Bytes of arrays held by the cache now."""
    with _LOCK:
        return sum(e.nbytes for e in _ENTRIES.values())


def digest(*parts):
    """A hex digest of arrays, numbers, strings and (nested) tuples, lists and dicts of them."""
    h = hashlib.blake2b(digest_size=20)
    _feed(h, parts)
    return h.hexdigest()


def _feed(h, part):
    if isinstance(part, np.ndarray):
        a = np.ascontiguousarray(part)
        h.update(f"a{a.dtype.str}{a.shape}".encode())
        h.update(a.tobytes())
    elif isinstance(part, dict):
        h.update(b"d")
        for k in sorted(part):
            _feed(h, (k, part[k]))
    elif isinstance(part, (tuple, list)):
        h.update(f"t{len(part)}".encode())
        for p in part:
            _feed(h, p)
    else:
        h.update(f"s{type(part).__name__}:{part!r};".encode())


def of_bridge(bridge):
    """A dict kept with a bridge object for as long as it lives (its output rows: small), or a
    new empty one when the cache is off. A bridge is not changed once built (its modes are
    cached on it), so what is derived from it alone stays true."""
    if not enabled() or getattr(_LOCAL, "bypass", False):
        return {}
    with _LOCK:
        return _BRIDGES.setdefault(bridge, {})


def entry(key):
    """The entry of ``key`` (a new, empty one counts a build), or None when the cache is off
    (which counts a build too: the solve computes everything)."""
    if getattr(_LOCAL, "bypass", False):
        return None
    with _LOCK:
        if key is None or not enabled():
            _COUNTS["builds"] += 1
            return None
        found = _ENTRIES.get(key)
        if found is not None:
            _ENTRIES.move_to_end(key)
            _COUNTS["hits"] += 1
            return found
        _COUNTS["builds"] += 1
        made = _ENTRIES[key] = Entry()
        _evict(keep=made)
        return made


def chunk(ent, i, make):
    """Chunk ``i`` of an entry: the stored one, or ``make()`` stored for the next solves (while
    the entry fits the budget); with no entry just ``make()``."""
    if ent is not None:
        with _LOCK:
            if i < len(ent.chunks):
                return ent.chunks[i]
    made = make()
    with _LOCK:
        _COUNTS["chunks"] += not getattr(_LOCAL, "bypass", False)
    if ent is None or not ent.kept:
        return made
    size = _nbytes(made)
    with _LOCK:
        if i < len(ent.chunks):          # another thread of this process made it first
            return ent.chunks[i]
        if i == len(ent.chunks) and ent.nbytes + size <= MAX_BYTES:
            ent.chunks.append(made)
            ent.nbytes += size
            _evict(keep=ent)
        else:
            _drop(ent)
    return made


def _drop(ent):
    """An entry over the budget is not kept: its chunks go, later solves build their own."""
    ent.kept, ent.chunks, ent.nbytes = False, [], 0
    for k, e in list(_ENTRIES.items()):
        if e is ent:
            del _ENTRIES[k]


def _evict(keep):
    """Drop the oldest entries (never ``keep``) until the others fit the limits."""
    while len(_ENTRIES) > MAX_ENTRIES or sum(e.nbytes for e in _ENTRIES.values()) > MAX_BYTES:
        oldest = next((k for k, e in _ENTRIES.items() if e is not keep), None)
        if oldest is None:
            return
        _ENTRIES.pop(oldest).kept = False


def _nbytes(obj):
    """Bytes of the arrays an object holds in its attributes (and in tuples among them)."""
    total = 0
    for v in vars(obj).values():
        for a in (v if isinstance(v, tuple) else (v,)):
            if isinstance(a, np.ndarray):
                total += a.nbytes
    return total
