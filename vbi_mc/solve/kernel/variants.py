"""The compiled variants of the step: which exist, which a solve may use, compiling them ahead.

numba compiles `vbi_mc.solve.kernel.run_chunk` once per tile width (8 lanes or `WIDE`) and per
number of tracks carrying profiles, and caches each on disk (``__pycache__`` beside the source,
or numba's per-user cache where the package is not writable). On a 2-core machine the 8-lane
variants take about a minute together, the wide ones (32 lanes on AVX2, 64 with 512-bit vectors)
one to several minutes each (a tile row is unrolled into a block of registers, and LLVM's time
grows with it). The wide tiles run about 1.8 times faster per profile, which repays their
compile only over tens of thousands of passages: a first campaign should not wait for them.

So a solve takes wide tiles only where that variant is ready (compiled in this process or
found in the cache) or compiling it is allowed (`allow_wide`: ``python -m vbi_mc.warmup``,
``make test``, ``make bench`` and long campaigns); otherwise 8-lane tiles, whose results are the
same to the last bit (`vbi_mc.solve.kernel.lanes`). `vbi_mc.solve.precompile` finds which
variants are missing and compiles them ahead, in parallel processes.
"""

from __future__ import annotations

import contextlib
import os

from vbi_mc.solve.kernel.lanes import WIDTHS
from vbi_mc.solve.kernel.step import run_chunk

_ALLOW_WIDE = os.environ.get("VBI_MC_COMPILE_WIDE", "").strip() == "1"
_PROBE = None        # while probing: where `check` puts what it found


@contextlib.contextmanager
def allow_wide(allowed=True):
    """Within the block, a solve may compile the wide variant it needs (minutes, once)."""
    global _ALLOW_WIDE
    old, _ALLOW_WIDE = _ALLOW_WIDE, allowed
    try:
        yield
    finally:
        _ALLOW_WIDE = old


def ready(args):
    """Whether `run_chunk` is compiled for these arguments, loading it from numba's disk cache
    if it is there (what a call would do, without compiling on a miss)."""
    disp = run_chunk
    sig = tuple(disp.typeof_pyval(a) for a in args)
    if sig in disp.overloads:
        return True
    try:
        cres = disp._cache.load_overload(sig, disp.targetctx)
    except AttributeError:          # a numba without this cache interface
        return False
    if cres is None:
        return False
    # registered as numba's dispatcher registers an overload it finds in the cache
    disp.targetctx.insert_user_function(cres.entry_point, cres.fndesc, [cres.library])
    disp.add_overload(cres)
    return True


class Probed(Exception):
    """Ends a probing solve at its first call of the step."""


@contextlib.contextmanager
def probing():
    """Within the block, the integrator's first call of the step records whether its variant
    is ready (the list yielded) and raises `Probed` instead of stepping."""
    global _PROBE
    _PROBE = found = []
    try:
        yield found
    finally:
        _PROBE = None


def check(args, width):
    """Called by the integrator before its first step with the step's arguments: False when
    its wide tiles should give way to 8-lane ones (not ready, not allowed to compile)."""
    if _PROBE is not None:
        _PROBE.append(ready(args))
        raise Probed
    return width == WIDTHS[0] or _ALLOW_WIDE or ready(args)
