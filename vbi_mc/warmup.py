"""Compile every variant of the coupled step ahead: ``python -m vbi_mc.warmup``.

The step is compiled per tile width (8 lanes, and the wide tiles: 32 lanes with 256-bit
vectors, 64 with 512-bit ones, `vbi_mc.solve.kernel.lanes.WIDE`) and per number of tracks carrying
profiles (`vbi_mc.solve.kernel.variants`, `vbi_mc.solve.precompile`). The wide variants, 1.8 times
faster per profile, take one to several minutes each (217 s for a 64-lane one on 2 cores, 76-96 s
for a 32-lane one, two side by side): they are compiled only here,
by ``make bench`` (which runs this first), by the slow tests and by campaigns long enough to
repay them. The variants compile side by side, one process per core, each running a few steps
of a real passage, so that what it caches is exactly what a solve then loads.
``python -m vbi_mc.warmup 8x1 8x2`` compiles only the variants named: ``make test`` compiles the
8-lane ones (its solves run in 8-lane tiles, the same results; the wide tiles are checked
against them by ``make test-slow``). A variant is named ``WIDTHxTRACKS``, ``32x1`` say.
"""

from __future__ import annotations

import sys
import time

from vbi_mc.solve import precompile
from vbi_mc.solve.kernel import WIDE

# (tile width, tracks with profiles): the wide ones first, the longest
VARIANTS = ((WIDE, 1), (WIDE, 2), (8, 1), (8, 2))


def parse(names):
    """Variants named as ``32x1`` (tile width x tracks); none: all of them."""
    if not names:
        return VARIANTS
    out = []
    for name in names:
        width, _, tracks = name.partition("x")
        if not (width.isdigit() and tracks.isdigit() and (int(width), int(tracks)) in VARIANTS):
            print(f"variant {name!r} is unknown: allowed "
                  + ", ".join(f"{w}x{t}" for w, t in VARIANTS), file=sys.stderr)
            raise SystemExit(2)
        out.append((int(width), int(tracks)))
    return tuple(out)


def main(argv=()):
    wanted = parse(argv)
    t0 = time.perf_counter()
    for (width, tracks), seconds in precompile.compile_ahead(wanted).items():
        print(f"compiled step, {width}-lane tiles, profiles on {tracks} track(s): "
              f"{seconds:.0f} s", flush=True)
    print(f"warm-up: {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
