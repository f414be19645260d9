"""Compile every variant of the coupled step ahead: ``python -m vbi_mc.warmup``.

The step is compiled per tile width (8 or 64 lanes) and per number of tracks carrying profiles
(`vbi_mc.solve.kernel.variants`, `vbi_mc.solve.precompile`). The 64-lane variants, 1.8 times
faster per profile, take minutes each: they are compiled only here, by ``make test`` and
``make bench`` (which run this first), and by campaigns long enough to repay them. The variants
compile side by side, one process per core, each running a few steps of a real passage, so that
what it caches is exactly what a solve then loads.
"""

from __future__ import annotations

import sys
import time

from vbi_mc.solve import precompile

# (tile width, tracks with profiles): the 64-lane ones first, the longest
VARIANTS = ((64, 1), (64, 2), (8, 1), (8, 2))


def main():
    t0 = time.perf_counter()
    for (width, tracks), seconds in precompile.compile_ahead(VARIANTS).items():
        print(f"compiled step, {width}-lane tiles, profiles on {tracks} track(s): "
              f"{seconds:.0f} s", flush=True)
    print(f"warm-up: {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
