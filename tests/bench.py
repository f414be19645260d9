"""`make bench`: solver and generator throughput. Prints timings; asserts nothing.

Each figure is the best of a few repetitions (wall time on this machine, BLAS pinned to one
thread unless said otherwise).
"""

from __future__ import annotations

import os
import sys
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import vbi_mc as vm  # noqa: E402


def best(fn, repeat=3):
    times = []
    out = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


def bench_single_passage():
    bridge = vm.bridges.song_choi_3span()
    train = vm.trains.ktx(18)
    passage = vm.Passage(train, 300.0)
    print("one passage: KTX(18) over song_choi_3span at 300 km/h, dt = 1 ms, smooth track,")
    print("from entry until the last axle has left (run_out = 0)")
    for model in ("3d", "2d", "moving_force", "static"):
        sec, res = best(lambda m=model: vm.simulate(bridge, passage, model=m, dt=1e-3,
                                                      run_out=0.0))
        print(f"  {model:>12}: {sec:6.3f} s  ({res.t.size} steps, {res.t.size / sec:8.0f} "
              "steps/s)")


def bench_profiles():
    from vbi_mc import psd, track

    spectrum = psd.SNCF()

    def draw():
        for k in range(10):  # 10 batches of 100 keep the memory of one batch
            track.generate(spectrum, (0.0, 1000.0), n=100, seed=k)

    sec, _ = best(draw, repeat=2)
    prof = track.generate(spectrum, (0.0, 1000.0), n=1, seed=0)
    print("track profiles: 1000 profiles of 1 km, r and three derivatives on "
          f"{prof.n_points} points (dx = {prof.dx:.4f} m), 1024 terms, SNCF-type PSD:")
    print(f"  {sec:6.2f} s  ({1000 / sec:7.1f} profiles/s)")


SECTIONS = {"single": bench_single_passage, "profiles": bench_profiles}


def main(argv):
    names = argv or list(SECTIONS)
    for name in names:
        SECTIONS[name]()
        print()


if __name__ == "__main__":
    main(sys.argv[1:])
