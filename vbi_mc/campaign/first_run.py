"""Before a campaign's first run: compile the solver's step once, in the open.

On a fresh installation the compiled step (`vbi_mc.solve.kernel.variants`) is not in numba's
cache yet. Left to the workers, each would compile the same variants at once while the progress
line showed nothing; here the variants the campaign needs are compiled first, in parallel
processes, with a message saying so and how long it took, and the workers then load them. The
progress line's rate and ETA start after it.

The wide tiles (`vbi_mc.solve.kernel.lanes.WIDE`: 32 or 64 lanes) are compiled only for
campaigns long enough to repay them. Measured on 2 AVX2 cores (2026-12-24), the default campaign
(`campaigns/default.toml`, 2560 passages, two loky workers) ran at 64-66 passages/s in 8-lane
tiles and 86/s in 32-lane ones, 3.7 ms less per passage, and its two 32-lane variants compiled
side by side in 85 s: they pay from about 23,000 passages on, so from 30,000 they are compiled
first. A 64-lane variant took 217-300 s to compile on the same machine; its saving on an
AVX-512 machine was not measured, so for 64 lanes the threshold stays at 100,000, where it pays
if the saving is the same as with 32 lanes. Once compiled (here, or by ``python -m
vbi_mc.warmup``) every campaign uses them.
"""

from __future__ import annotations

import sys
import threading
import time

from vbi_mc.solve import kernel, precompile

WIDE_PAYS_PASSAGES = {32: 30_000, 64: 100_000}     # by the wide tiles' lanes
ANNOUNCE_AFTER_S = 2.0   # loading cached variants takes about a second


def wanted(camp, cases, passages):
    """The step's variants (tile width, tracks with profiles) that ``passages`` passages of
    these cases solve; none for the ballasted track or the force models (no coupled step:
    moving forces are solved mode by mode, `vbi_mc.solve.integrators.exact_modal`)."""
    if camp.track.model != "rigid" or set(camp.models) <= {"static", "moving_force"}:
        return []
    tracks = [1]
    if (camp.second is not None and not camp.smooth and "dx_m" in cases
            and cases.dx_m.notna().any()):
        tracks.append(2)
    widths = [8]
    # a batch too small for a wide tile runs in 8-lane tiles anyway
    wide = kernel.WIDE
    if kernel.tile_width(camp.batch_size) == wide and passages >= WIDE_PAYS_PASSAGES[wide]:
        widths.append(wide)
    return [(w, t) for w in widths for t in tracks]


def compile_step(camp, cases, passages, stream=None, quiet=False):
    """Compile the variants the campaign needs that are not cached; returns the seconds spent
    (0.0 when nothing was missing). Finding out loads what is cached and compiles the smaller
    functions the step's setup calls, so the message comes as soon as that takes a while."""
    stream = sys.stderr if stream is None else stream     # the stderr of the moment
    wanted_now = wanted(camp, cases, passages)
    if not wanted_now:
        return 0.0
    said = threading.Event()
    lock = threading.Lock()
    t0 = time.perf_counter()

    def announce(todo=None):
        with lock:
            if said.is_set() or quiet:
                said.set()
                return
            said.set()
            what = ""
            if todo:
                what = ": " + ", ".join(f"{w}-lane tiles on {t} track{'s' if t > 1 else ''}"
                                        for w, t in todo)
            long = todo and any(w > 8 for w, _ in todo)
            stream.write(f"compiling the solver's step (first run only){what}; "
                         f"{'several minutes' if long else 'about a minute'} on 2 cores ...\n")
            stream.flush()

    timer = threading.Timer(ANNOUNCE_AFTER_S, announce)
    timer.start()
    try:
        todo = precompile.missing(wanted_now)
        timer.cancel()
        if todo:
            announce(todo)
            precompile.compile_ahead(todo)
    finally:
        timer.cancel()
    seconds = time.perf_counter() - t0
    if said.is_set() and not quiet:
        stream.write(f"compiled in {seconds:.0f} s; cached for every later run\n")
        stream.flush()
    return seconds if said.is_set() else 0.0
