"""Compiling the step's variants ahead of the solves that need them.

`vbi_mc.solve.kernel.variants` says which variants exist and when a solve may compile the
wide ones. Here: `solve_briefly` runs a few steps of a real passage in a given variant, so
that it compiles (or loads) exactly what a campaign's solve then uses; `is_ready` finds out
without compiling the step (a probe that stops at its first call); `missing` and
`compile_ahead` serve ``python -m vbi_mc.warmup`` and a campaign's first run
(`vbi_mc.campaign.first_run`), compiling in parallel processes, one per core.
"""

from __future__ import annotations

import concurrent.futures
import multiprocessing
import os
import time

from vbi_mc.excitation import psd, track
from vbi_mc.model import bridges, trains
from vbi_mc.solve import case_cache
from vbi_mc.solve.kernel import variants
from vbi_mc.solve.kernel.lanes import WIDTHS
from vbi_mc.solve.passage import Passage, profile_range
from vbi_mc.solve.simulate import simulate

_READY = set()       # variants found ready in this process (they stay loaded)


def solve_briefly(width, tracks):
    """50 steps of KTX(4) over the built-in bridge in tiles of ``width`` lanes with profiles
    on ``tracks`` tracks (two trains when 2), as a campaign solves (a point recording):
    compiles, or loads, exactly the variant a campaign's solve then uses. Returns seconds."""
    t0 = time.perf_counter()
    bridge = bridges.song_choi_3span()
    passages = [Passage(trains.ktx(4), 300.0, track=i, direction=1 - 2 * i)
                for i in range(tracks)]
    kw = dict(duration=0.05, approach_length=5.0)
    batch = 1 if width == WIDTHS[0] else width
    profiles = []
    for p in passages:
        lo, hi = profile_range(bridge, p, passages=passages, **kw)
        profiles.append(track.generate(psd.SNCF(), (lo - 1, hi + 1), n=batch, seed=0))
    with variants.allow_wide(), case_cache.bypass():
        simulate(bridge, passages, profiles=profiles, record_points=["B"], **kw)
    return time.perf_counter() - t0


def is_ready(width, tracks):
    """Whether the variant (``width`` lanes, profiles on ``tracks`` tracks) is compiled or
    cached; loads it into this process if cached, compiles nothing."""
    if (width, tracks) in _READY:
        return True
    with variants.probing() as found:
        try:
            solve_briefly(width, tracks)
        except variants.Probed:
            pass
    if found and found[0]:
        _READY.add((width, tracks))
    return (width, tracks) in _READY


def missing(wanted):
    """The variants of ``wanted`` ((width, tracks) pairs) that are neither compiled nor cached."""
    return [v for v in wanted if not is_ready(*v)]


def compile_ahead(wanted, processes=None):
    """Compile the variants ``wanted`` in parallel processes (one per core at most; the longest
    first); returns {variant: seconds}."""
    wanted = sorted(wanted, reverse=True)
    workers = max(1, min(len(wanted), processes or os.cpu_count() or 1))
    ctx = multiprocessing.get_context("spawn")
    with concurrent.futures.ProcessPoolExecutor(workers, mp_context=ctx) as pool:
        jobs = {v: pool.submit(solve_briefly, *v) for v in wanted}
        return {v: job.result() for v, job in jobs.items()}
