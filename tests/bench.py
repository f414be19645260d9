"""`make bench`: solver and generator throughput. Prints timings and ratios; asserts nothing.

Timings are wall time on this machine with BLAS pinned to one thread; the machine may be shared,
so every section prints ratios measured in the same run beside its timings, and the matrix
product rate of one core (a 2000 x 2000 dgemm) at the start and at the end.

Sections (``python tests/bench.py [section ...]``): ``matmul``, ``single`` (P1: one smooth
passage), ``batch`` (P2: 256 profiles; 1 and 2 workers; one worker and two in alternating rounds,
each round also timing the machine's own two-worker ratio on matrix products that share nothing;
peak memory; the largest change of any peak quantity against ``modes="all"``; flops per
profile-step), ``memory`` (the README's 64-profile example), ``campaign`` (run_unit against
simulate for a moving-force campaign), ``profiles`` (track generation), ``ballasted`` (the
ballasted track's cost per passage beside the rigid track's, linearised and separating Hertz
contact), ``moving_force`` (the EN 1991-2 case solved mode by mode against today's Newmark stepping
of moving forces), ``reuse`` (the case cache on and off: P2 in batches of 64 in one process and on
two workers, a subset level), ``deck_filter`` (the deck acceleration's filter against scipy's).
"""

from __future__ import annotations

import os
import sys
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import numpy as np  # noqa: E402

import vbi_mc as vm  # noqa: E402

PATHS = (("new", None), ("all", "all"))   # (label, modes)
REPEAT = 4          # batches each of two workers solves in a row (P2)
ROUNDS = 5          # alternations of one worker and two workers (P2)
STATE = {}


def best(fn, repeat=3):
    times = []
    out = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


def matmul_rate(n=2000):
    """GFLOP/s of one n x n dgemm on one thread (best of 3)."""
    a = np.random.default_rng(0).random((n, n))
    a @ a
    sec, _ = best(lambda: a @ a)
    return 2 * n**3 / sec / 1e9


def bench_matmul():
    rate = matmul_rate()
    STATE.setdefault("dgemm", []).append(rate)
    print(f"matrix product, 2000 x 2000 dgemm on one thread: {rate:6.1f} GFLOP/s")


def bench_single_passage():
    bridge = vm.bridges.song_choi_3span()
    passage = vm.Passage(vm.trains.ktx(18), 300.0)
    print("P1: one passage of KTX(18) over song_choi_3span at 300 km/h, 3d, dt = 1 ms, smooth "
          "track, from entry until the last axle has left (run_out = 0); best of 3")
    vm.simulate(bridge, passage, dt=1e-3, run_out=0.0, duration=0.1)    # compile / load
    sec = {}
    for label, modes in PATHS:
        sec[label], res = best(lambda m=modes: vm.simulate(bridge, passage, dt=1e-3,
                                                           run_out=0.0, modes=m))
        print(f"  {label:>4} (modes={modes!s:>4}): {sec[label]:6.3f} s  ({res.t.size} steps)")
    print(f"  ratio all / new: {sec['all'] / sec['new']:5.2f}")
    for model in ("2d", "moving_force", "static"):
        s, res = best(lambda m=model: vm.simulate(bridge, passage, model=m, dt=1e-3,
                                                   run_out=0.0))
        print(f"  {model:>12} (new path): {s:6.3f} s")


def bench_profiles():
    from vbi_mc.excitation import psd, track

    spectrum = psd.SNCF()

    def draw():
        for k in range(10):  # 10 batches of 100 keep the memory of one batch
            track.generate(spectrum, (0.0, 1000.0), n=100, seed=k)

    sec, _ = best(draw, repeat=2)
    prof = track.generate(spectrum, (0.0, 1000.0), n=1, seed=0)
    print("track profiles: 1000 profiles of 1 km, r and three derivatives on "
          f"{prof.n_points} points (dx = {prof.dx:.4f} m), 1024 terms, SNCF-type PSD:")
    print(f"  {sec:6.2f} s  ({1000 / sec:7.1f} profiles/s)")


# ----------------------------------------------------------------------------- batch


def _batch_setup(n):
    from vbi_mc import solve
    from vbi_mc.excitation import psd, track

    bridge = vm.bridges.song_choi_3span()
    passage = vm.Passage(vm.trains.ktx(18), 300.0)
    lo, hi = solve.profile_range(bridge, passage)
    prof = track.generate(psd.SNCF(), (lo - 1, hi + 1), n=n, seed=1)
    return bridge, passage, prof, ["A", "B", "C"]


def _solve(args, modes=None, table=False):
    """One batch solve with campaign recording: its wall time (simulate only) and, with
    ``table``, the peak quantities (`extract.passage_table`, not timed)."""
    from threadpoolctl import threadpool_limits

    from vbi_mc.assess import extract
    from vbi_mc.campaign import worker

    worker.no_leak_restarts()       # in a loky worker: kept, as a campaign's workers are
    bridge, passage, prof, points = args
    with threadpool_limits(limits=1):
        store = extract.channels_needed(bridge, points)
        t0 = time.perf_counter()
        res = vm.simulate(bridge, passage, model="3d", dt=1e-3, profiles=[prof], record=store,
                          modes=modes)
        sec = time.perf_counter() - t0
        return sec, (extract.passage_table(res, points) if table else None)


class _KernelClock:
    """Adds up the time spent in the compiled step (`vbi_mc.solve.kernel.run_chunk`)."""

    def __enter__(self):
        from vbi_mc.solve import kernel

        self.total, self.kernel, self.orig = 0.0, kernel, kernel.run_chunk

        def timed(*a):
            t0 = time.perf_counter()
            self.orig(*a)
            self.total += time.perf_counter() - t0

        kernel.run_chunk = timed
        return self

    def __exit__(self, *exc):
        self.kernel.run_chunk = self.orig


def _two_workers(args, modes):
    from joblib import Parallel, delayed, parallel_config

    bridge, passage, prof, points = args
    n = prof.batch
    halves = [(bridge, passage, prof[list(range(k, n, 2))], points) for k in (0, 1)]
    with parallel_config(backend="loky", n_jobs=2, inner_max_num_threads=1):
        Parallel()(delayed(_solve)(h, modes) for h in halves)     # start and warm the workers
        t0 = time.perf_counter()
        Parallel()(delayed(_solve)(h, modes) for h in halves)
        return time.perf_counter() - t0          # includes sending the profiles to the workers


def _wait_until(start_at):
    """Sleep until the wall-clock time ``start_at`` (None: return at once): how the workers of a
    two-worker timing start together."""
    while start_at is not None and time.time() < start_at:
        time.sleep(1e-3)


def _span(spans):
    """Seconds from the first start to the last end of (..., start, end) spans."""
    return max(sp[-1] for sp in spans) - min(sp[-2] for sp in spans)


def _half_in_worker(n, k, modes, start_at=None, repeat=1):
    """One worker's half of the batch, its profiles made in the worker as a campaign's worker
    makes them (from the seed), solved ``repeat`` times back to back from ``start_at`` (wall
    clock) when given: (seconds the set-up took, start, end of the last simulate)."""
    t0 = time.time()
    bridge, passage, prof, points = _batch_setup(n)
    half = (bridge, passage, prof[list(range(k, n, 2))], points)
    setup = time.time() - t0
    _wait_until(start_at)
    start = time.time()
    for _ in range(repeat):
        _solve(half, modes)
    return setup, start, time.time()


def _two_workers_local(n, modes):
    """Wall time from the first worker's start of simulate to the last one's end, both started
    at the same moment after making their profiles: the solver on two cores, without sending
    profiles (what `_two_workers` also counts) or waiting for the slower set-up.

    The warm-up solves a batch of the same size, so that each worker has loaded the compiled
    step of the same tile width before the timed call."""
    from joblib import Parallel, delayed, parallel_config

    with parallel_config(backend="loky", n_jobs=2, inner_max_num_threads=1):
        warm = Parallel()(delayed(_half_in_worker)(n, k, modes) for k in (0, 1))
        return _together(n, modes, warm)


def _together(n, modes, warm, repeat=1):
    """Both workers of the open pool make their half, wait for a common start and solve it
    ``repeat`` times in a row: seconds per batch of n, from the first start to the last end."""
    from joblib import Parallel, delayed

    start_at = time.time() + 1.5 * max(w[0] for w in warm) + 1.0
    spans = Parallel()(delayed(_half_in_worker)(n, k, modes, start_at, repeat) for k in (0, 1))
    return _span(spans) / repeat


def _whole_in_worker(n, modes, repeat):
    """The whole batch, made and solved ``repeat`` times in one worker: the seconds of each."""
    args = _batch_setup(n)
    return [_solve(args, modes)[0] for _ in range(repeat)]


def _products(count, start_at=None):
    """The machine's reference load: ``count`` products of two 128 x 128 matrices on one
    thread (their 384 KB stay in a core's own 1 MB L2 here, so nothing is shared between two
    such workers but the machine itself), from ``start_at`` (wall clock) when given: (start,
    end)."""
    from threadpoolctl import threadpool_limits

    a = np.random.default_rng(0).random((128, 128))
    c = np.empty_like(a)
    _wait_until(start_at)
    start = time.time()
    with threadpool_limits(limits=1):
        for _ in range(count):
            np.matmul(a, a, out=c)
    return start, time.time()


def _products_scaling(count):
    """One worker of the open pool doing ``count`` products alone, then both doing ``count``
    each, started together: (seconds alone, seconds for both from first start to last end)."""
    from joblib import Parallel, delayed

    (s, e), = Parallel()(delayed(_products)(count) for _ in (0,))
    start_at = time.time() + 0.5
    spans = Parallel()(delayed(_products)(count, start_at) for _ in (0, 1))
    return e - s, _span(spans)


PRODUCTS = 15_000     # about 1.5 s of one core here


def _alternating(n, rounds=ROUNDS):
    """One worker alone, then two together, in turns, in the same pool of two loky workers.

    The machine's speed drifts by 10-30 % within minutes here, more than the two-worker loss
    to be measured, so a ratio of two measurements taken minutes apart says more about the
    drift than about the scaling. Each round times one worker solving all n profiles three
    times (the other idle; the median of the three) and right after it both workers solving
    their halves REPEAT times in a row (as a campaign's workers take batch after batch); then
    the same for the machine's reference load (`_products`), which shares no data between the
    workers: its ratio is what two cores of this machine give a load that scales perfectly in
    principle. Returns per round (one worker, two workers) seconds per batch of n and the
    reference's two-worker ratio."""
    from joblib import Parallel, delayed, parallel_config

    out, reference = [], []
    with parallel_config(backend="loky", n_jobs=2, inner_max_num_threads=1):
        warm = Parallel()(delayed(_half_in_worker)(n, k, None) for k in (0, 1))
        Parallel()(delayed(_whole_in_worker)(n, None, 1) for _ in (0, 1))
        Parallel()(delayed(_products)(PRODUCTS // 10) for _ in (0, 1))
        for _ in range(rounds):
            # one task in the pool of two (n_jobs=1 would run it in this process)
            one = float(np.median(Parallel()(delayed(_whole_in_worker)(n, None, 3)
                                             for _ in (0,))[0]))
            out.append((one, _together(n, None, warm, REPEAT)))
            alone, both = _products_scaling(PRODUCTS)
            reference.append(2 * alone / both)
    return out, reference


def _peak_memory(fn):
    import tracemalloc

    tracemalloc.start()            # a separate run: tracing slows every allocation
    fn()
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return peak


def bench_batch():
    from vbi_mc.campaign import convergence

    n = 256
    args = _batch_setup(n)
    _solve((args[0], args[1], args[2][:16], args[3]))       # compile / load, warm caches
    _solve((args[0], args[1], args[2][:64], args[3]))
    rows = {}
    for label, modes in PATHS:
        runs = []
        for _ in range(2 if label == "new" else 1):
            with _KernelClock() as clock:
                sec, table = _solve(args, modes, table=True)
            runs.append((sec, clock.total, table))
        sec, kernel_s, table = min(runs, key=lambda r: r[0])
        rows[label] = dict(sec=sec, table=table, kernel=kernel_s, two=_two_workers(args, modes),
                           local=_two_workers_local(n, modes),
                           peak=_peak_memory(lambda m=modes: _solve(args, m)))
    new, ref = rows["new"], rows["all"]
    change = convergence.relative_change(new["table"], ref["table"])
    print(f"P2: {n} track profiles (SNCF-type PSD) of KTX(18) over song_choi_3span at 300 km/h, "
          "3d, dt = 1 ms, 100 m approach,")
    print("campaign recording (points A, B, C, mid-spans, twist windows); passages/s = 256 / "
          "wall time of simulate.")
    print("2 workers: each solves half the batch; 'sent' counts sending the profiles to the "
          "workers, 'made' has each make its")
    print("own from the seed (as a campaign's workers do), both started at once, from the first "
          "start to the last end.")
    print(f"  {'path':<16}{'1 process':>12}{'passages/s':>12}{'2 sent':>10}{'passages/s':>12}"
          f"{'2 made':>10}{'passages/s':>12}{'peak MiB':>10}")
    for label, modes in PATHS:
        r = rows[label]
        print(f"  {label + ' (modes=' + str(modes) + ')':<16}{r['sec']:>10.2f} s"
              f"{n / r['sec']:>12.1f}{r['two']:>8.2f} s{n / r['two']:>12.1f}"
              f"{r['local']:>8.2f} s{n / r['local']:>12.1f}{r['peak'] / 2**20:>10.0f}")
    print(f"  ratio all / new: 1 process {ref['sec'] / new['sec']:.2f}, 2 workers sent "
          f"{ref['two'] / new['two']:.2f}, made {ref['local'] / new['local']:.2f}; 2 workers / "
          f"1 process (new): made {new['sec'] / new['local']:.2f}")
    rounds, reference = _alternating(n)
    print(f"Alternating (new), {len(rounds)} rounds in one pool of two loky workers: one worker "
          "solving all 256 (median of 3), then")
    print(f"both solving their halves {REPEAT} times in a row (per batch of 256, first start to "
          "last end); passages/s. Then, as the")
    print(f"machine's reference, {PRODUCTS} products of 128 x 128 matrices (in a core's own L2) "
          "by one worker and by both at once:")
    print("the two-worker ratio this machine gives a load that shares nothing.")
    for k, ((one, two), ref) in enumerate(zip(rounds, reference, strict=True)):
        print(f"  round {k + 1}: 1 worker {n / one:6.1f}, 2 workers {n / two:6.1f}, "
              f"ratio {one / two:.2f}; reference ratio {ref:.2f}")
    ones, twos = np.array(rounds).T
    ratios, reference = ones / twos, np.array(reference)
    print(f"  median: 1 worker {n / np.median(ones):.1f}, 2 workers {n / np.median(twos):.1f}; "
          f"ratio of the medians {np.median(ones) / np.median(twos):.2f}, median of the ratios "
          f"{np.median(ratios):.2f} (range {np.min(ratios):.2f}-{np.max(ratios):.2f})")
    print(f"  reference: median ratio {np.median(reference):.2f} (range {np.min(reference):.2f}-"
          f"{np.max(reference):.2f}); P2's ratio over the reference's, median of the rounds "
          f"{np.median(ratios / reference):.2f}")
    print(f"  largest change of any peak quantity, new against all: {100 * change.max():.3f} % "
          f"({change.idxmax()}); contact force {100 * change['contact_force_min_N']:.3f} %, "
          f"unloading {100 * change['unloading_ratio_max']:.3f} %")
    _print_flops(args, rows)


# ----------------------------------------------------------------------------- flops


def _mean_axles_on_bridge(bridge, passage, dt=1e-3):
    from vbi_mc import solve
    from vbi_mc.solve.passage import Axles, time_grid

    t = time_grid(bridge, [passage], dt, None, solve.DEFAULT_APPROACH,
                          solve.DEFAULT_RUN_OUT)
    axles = Axles(bridge, [passage], "3d")
    return float(axles.on_bridge(axles.positions(t)).sum(axis=1).mean()), t.size


def flops_per_profile_step(bridge, passage, n_out, n_modes, formulation):
    """Floating-point operations per profile and step, counted from the array shapes.

    ``formulation``: "old" (the step before this issue: the vehicle in the basis where the
    Newmark matrix is the identity, dense 69 x 69 products, S̃ᵀq per chunk, all modes) or
    "new" (`vbi_mc.solve.kernel`). Counts a multiply-add as 2; includes the output rows (n_out) and,
    for the new step, the residual mode. r̄ is the mean number of axles on the bridge. The new
    step computes the output rows only once a load has reached the bridge: their flops are
    averaged over all steps.
    """
    mats = passage.train.vehicle.matrices
    nv, na = mats.n_dof, passage.train.n_axles
    r, _ = _mean_axles_on_bridge(bridge, passage)
    nb = n_modes
    if formulation == "old":
        irr = 7 * na + 2 * nv * na + 7 * r
        vehicle = nv + 2 * nv * nv + 8 * r * nv
        bridge_ = 12 * r * nb + nb + 9 * (nb + nv)
        return irr + vehicle + bridge_ + 2 * n_out * nb
    k_eff = mats.stiffness + mats.damping + mats.mass
    rows, cols = np.nonzero(k_eff)
    w = int(np.abs(rows - cols).max())
    nnz = np.count_nonzero(mats.mass) + np.count_nonzero(mats.damping)
    irr = 17 * na + 12 * r
    vehicle = 2 * nnz + 4 * na + 2 * nv * (2 * w + 1) + 2 * r * nv + 14 * r
    coupling = 8 * r * nb + 4 * r * r + 2 * r * nb + 4 * nb
    record = 2 * nb + 2 * nv + 4 * mats.body_rows.shape[0] + 3 * r
    newmark = 6 * (nb + nv)
    outputs = 2 * n_out * nb + 2 * n_out * r + 10 * n_out
    return irr + vehicle + coupling + record + newmark + outputs * _loaded_share(bridge, passage)


def _loaded_share(bridge, passage, dt=1e-3):
    """Share of the steps from the first axle reaching the bridge on (`solver` skips the output
    rows before)."""
    from vbi_mc import solve
    from vbi_mc.solve.passage import Axles, time_grid

    t = time_grid(bridge, [passage], dt, None, solve.DEFAULT_APPROACH,
                          solve.DEFAULT_RUN_OUT)
    axles = Axles(bridge, [passage], "3d")
    loaded = axles.on_bridge(axles.positions(t)).any(axis=1)
    return 1.0 - np.argmax(loaded) / t.size


def _print_flops(args, rows):
    from vbi_mc.assess import extract
    from vbi_mc.solve import modal

    bridge, passage, prof, points = args
    store = extract.channels_needed(bridge, points)
    n_out = len(store.histories) + len(store.peaks)
    r, steps = _mean_axles_on_bridge(bridge, passage)
    n_new, n_all = modal.ModalBasis(bridge).n, modal.ModalBasis(bridge, "all").n
    old = flops_per_profile_step(bridge, passage, n_out, n_all, "old")
    new = flops_per_profile_step(bridge, passage, n_out, n_new, "new")
    new_all = flops_per_profile_step(bridge, passage, n_out, n_all, "new")
    profile_steps = prof.batch * steps
    rate = np.mean(STATE.get("dgemm") or [matmul_rate()])
    print(f"  flops per profile and step (counted from the shapes; r̄ = {r:.1f} axles on the "
          f"bridge, {n_out} output rows, from the first axle on in the new step: "
          f"{_loaded_share(bridge, passage):.0%} of the steps):")
    print(f"    step before this issue (all {n_all} modes): {old / 1e3:6.1f} k")
    print(f"    new step, modes = all ({n_all}):          {new_all / 1e3:6.1f} k")
    print(f"    new step, default ({n_new} modes):          {new / 1e3:6.1f} k")
    for label, flops in (("new", new), ("all", new_all)):
        r_ = rows[label]
        solve = flops * profile_steps / r_["sec"] / 1e9
        step = flops * profile_steps / r_["kernel"] / 1e9 if r_["kernel"] else float("nan")
        print(f"    {label}: whole solve {solve:5.1f} GFLOP/s = {solve / rate:5.1%} of the "
              f"matrix-product rate ({rate:.1f} GFLOP/s); the compiled step alone "
              f"{r_['kernel']:.2f} s ({1e9 * r_['kernel'] / profile_steps:.0f} ns per "
              f"profile-step): {step:5.1f} GFLOP/s = {step / rate:5.1%}")


# ----------------------------------------------------------------------------- memory


def bench_memory():
    from vbi_mc import solve
    from vbi_mc.excitation import psd, track

    bridge = vm.bridges.song_choi_3span()
    passage = vm.Passage(vm.trains.ktx(15), 300.0)
    lo, hi = solve.profile_range(bridge, passage)
    prof = track.generate(psd.SNCF(), (lo, hi), n=64, seed=1)
    print("memory of the README's example: 64 profiles of KTX(15) at 300 km/h (peak, "
          "tracemalloc; the profiles themselves "
          f"{prof.samples.nbytes / 2**20:.0f} MiB):")
    for label, kw in (("keep everything", {}), ("record_points=A,B,C", dict(
            record_points=["A", "B", "C"]))):
        peak = _peak_memory(lambda k=kw: vm.simulate(bridge, passage, profiles=[prof], **k))
        print(f"  {label:<22} {peak / 2**20:7.0f} MiB")


CAMPAIGN = """[campaign]
name = "bench moving force"
model = "moving_force"
dt = 0.001
[bridge]
builtin = "song_choi_3span"
[train]
kind = "ktx"
n_passenger = 18
[sampling]
speeds_kmh = [200.0, 250.0, 300.0, 350.0]
[outputs]
points = ["A", "B", "C"]
"""


def bench_campaign():
    """Campaign overhead: a whole `campaign.run` per passage against `simulate` alone."""
    import tempfile
    from pathlib import Path

    from vbi_mc import campaign
    from vbi_mc.assess import extract

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.toml"
        path.write_text(CAMPAIGN)
        camp = campaign.load(path)
        cases = camp.cases.to_dict("records")
        campaign.run_task(str(path), CAMPAIGN, camp.batch_size, [(cases[0], [0], [])])  # warm
        counter = iter(range(100))

        def whole():
            campaign.run(camp, out=Path(tmp) / f"r{next(counter)}", jobs=1, progress=False)

        def solves():
            for case in cases:
                bridge, passages = camp.build(case)
                vm.simulate(bridge, passages, model=case["model"], dt=camp.dt,
                            record=extract.channels_needed(bridge, camp.points, camp.details))

        run_s, _ = best(whole, repeat=2)
        solve_s, _ = best(solves, repeat=2)
    n = len(cases)
    print(f"campaign: moving-force KTX(18) over song_choi_3span, dt = 1 ms, {n} speeds, one "
          "process:")
    print(f"  campaign.run {run_s / n:6.3f} s per passage (load, solve, reduce, store, gather, "
          f"meta), simulate alone {solve_s / n:6.3f} s: ratio {run_s / solve_s:4.2f}")


def bench_ballasted():
    """The ballasted track beside the rigid one, same passages, same run (campaign recording)."""
    from vbi_mc import solve
    from vbi_mc.assess import extract
    from vbi_mc.excitation import psd, track

    bridge = vm.bridges.song_choi_3span()
    passage = vm.Passage(vm.trains.ktx(15), 300.0)
    lo, hi = solve.profile_range(bridge, passage)
    n = 64
    prof = track.generate(psd.SNCF(), (lo - 1, hi + 1), n=n, seed=1)
    store = lambda: extract.channels_needed(bridge, ["A", "B", "C"])   # noqa: E731

    def run(**kw):
        return vm.simulate(bridge, passage, dt=1e-3, profiles=[prof], record=store(), **kw)

    vm.simulate(bridge, vm.Passage(vm.trains.ktx(2), 300.0), duration=0.05,
                track="ballasted", contact="hertz")        # compile the kernels, cache modes
    rigid_s, res = best(run, repeat=2)
    lin_s, _ = best(lambda: run(track="ballasted"), repeat=1)
    nl_s, _ = best(lambda: run(track="ballasted", contact="hertz"), repeat=1)
    one_s, _ = best(lambda: vm.simulate(bridge, passage, dt=1e-3, profiles=[prof[0]],
                                        record=store(), track="ballasted"), repeat=1)
    print("ballasted track: 64 track profiles (SNCF-type PSD) of KTX(15) over song_choi_3span at "
          "300 km/h, 3d, dt = 1 ms,")
    print(f"100 m approach, {res.t.size} steps, campaign recording, one process, BLAS on one "
          "thread, one batch of 64:")
    print(f"  rigid track:                       {rigid_s:7.2f} s = {rigid_s / n:6.3f} s per "
          "passage")
    print(f"  ballasted, linearised Hertz:       {lin_s:7.2f} s = {lin_s / n:6.3f} s per "
          f"passage ({lin_s / rigid_s:5.1f} x rigid)")
    print(f"  ballasted, Hertz with separation:  {nl_s:7.2f} s = {nl_s / n:6.3f} s per "
          f"passage ({nl_s / rigid_s:5.1f} x rigid)")
    print(f"  ballasted, linearised, one profile:{one_s:7.2f} s per passage")


def _en1991_case():
    """The EN 1991-2 campaign's girder (its first case: the lower-bound mass), its recording
    and HSLM-A1."""
    from pathlib import Path

    from vbi_mc import campaign

    camp = campaign.load(Path(vm.__file__).parent / "campaign" / "examples" / "en1991_hslm.toml")
    bridge, _ = camp.build(camp.cases.iloc[0].to_dict())
    return camp, bridge, vm.trains.hslm("A1")


def _clock(fn, repeat=3):
    """(best wall s, best CPU s) of ``fn`` over ``repeat`` runs."""
    wall, cpu = [], []
    for _ in range(repeat):
        w0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall.append(time.perf_counter() - w0)
        cpu.append(time.process_time() - c0)
    return min(wall), min(cpu)


def bench_moving_force():
    """Moving forces, the EN 1991-2 case: HSLM-A1 over the 25 m span at 100-420 km/h (5 km/h),
    dt = 2 ms, campaign recording (`extract.channels_needed`), one process, BLAS on one thread:
    today's solver (Newmark, ``method="newmark"``) passage by passage, the exact modal path
    passage by passage (`simulate`) and as one batch (`moving_force_batch`, what a campaign's
    worker calls), then the batch with its table (`extract.passage_table`)."""
    from threadpoolctl import threadpool_limits

    from vbi_mc.assess import extract
    from vbi_mc.campaign import convergence
    from vbi_mc.solve.integrators import exact_modal

    camp, bridge, train = _en1991_case()
    speeds = np.arange(100.0, 420.0 + 1e-9, 5.0)
    some = speeds[::8]                      # today's solver on every 8th speed (9 of 65)

    def store():
        return extract.channels_needed(bridge, camp.points, camp.details)

    def one_by_one(method, which):
        return [vm.simulate(bridge, vm.Passage(train, float(v)), model="moving_force",
                            dt=camp.dt, record=store(), method=method) for v in which]

    def batch():
        return exact_modal.moving_force_batch(bridge, [vm.Passage(train, float(v))
                                                       for v in speeds], store(), dt=camp.dt)

    def table(res):
        return extract.passage_table(res, camp.points, camp.details, camp.checks, camp.residue,
                                     camp.partial_factors, camp.design_twist)

    with threadpool_limits(limits=1):
        one_by_one("newmark", some[:1])                     # compile / load
        batch()
        table(batch())
        old = _clock(lambda: one_by_one("newmark", some), repeat=2)
        exact = _clock(lambda: one_by_one("exact", speeds), repeat=2)
        fast = _clock(batch)
        both = _clock(lambda: table(batch()))
        res = batch()
        change = convergence.relative_change(
            table(res), pd_concat([table(r) for r in one_by_one("newmark", speeds)]))
    b = exact_modal.basis(bridge, dt=camp.dt)
    k = exact_modal.substeps(np.append(b.omega, b.omega_r), camp.dt)
    per = {"newmark": (old[0] / some.size, old[1] / some.size),
           "exact, one by one": (exact[0] / speeds.size, exact[1] / speeds.size),
           "exact, one batch": (fast[0] / speeds.size, fast[1] / speeds.size),
           "exact batch + table": (both[0] / speeds.size, both[1] / speeds.size)}
    print(f"moving forces, EN 1991-2 case: HSLM-A1 over the 25 m span of en1991_hslm.toml, "
          f"{speeds.size} speeds 100-420 km/h, dt = {camp.dt * 1e3:g} ms, campaign recording, "
          "one process;")
    print(f"exact path: {b.label}, {k} load samples per step (today's solver timed on "
          f"{some.size} of the speeds)")
    print(f"  {'path':<22}{'ms/passage':>12}{'passages/s':>12}{'CPU ms':>10}"
          f"{'CPU passages/s':>16}{'x newmark (CPU)':>17}")
    for label, (w, c) in per.items():
        print(f"  {label:<22}{1e3 * w:>12.3f}{1 / w:>12.1f}{1e3 * c:>10.3f}{1 / c:>16.1f}"
              f"{per['newmark'][1] / c:>17.1f}")
    print(f"  largest change of a peak column, exact against newmark at the same dt (newmark's "
          f"step error, see tests/test_exact_modal.py): {100 * change.max():.2f} % "
          f"({change.idxmax()})")


# ----------------------------------------------------------------------------- case-level reuse


def _pieces(args, sizes, cached):
    """Seconds of simulate for the batch solved in pieces of ``sizes`` profiles, one after
    another in this process, with the case cache (`vbi_mc.solve.case_cache`) on or off and
    emptied first; and the chunks of coupling matrices it computed."""
    from vbi_mc.campaign import worker
    from vbi_mc.solve import case_cache

    worker.no_leak_restarts()
    os.environ[case_cache.ENV] = "1" if cached else "0"
    case_cache.reset()
    bridge, passage, prof, points = args
    total, k = 0.0, 0
    for n in sizes:
        sec, _ = _solve((bridge, passage, prof[[(k + j) % prof.batch for j in range(n)]],
                         points))
        total, k = total + sec, k + n
    builds = case_cache.chunks_built()
    os.environ.pop(case_cache.ENV)
    case_cache.reset()
    return total, builds


def _pieces_on_two(args, sizes, cached):
    """Wall time of two workers each solving half of the batch in pieces of ``sizes`` (as a
    campaign's per-batch tasks reach them), the profiles sent to them."""
    from joblib import Parallel, delayed, parallel_config

    bridge, passage, prof, points = args
    n = prof.batch
    halves = [(bridge, passage, prof[list(range(k, n, 2))], points) for k in (0, 1)]
    with parallel_config(backend="loky", n_jobs=2, inner_max_num_threads=1):
        t0 = time.perf_counter()
        out = Parallel()(delayed(_pieces)(h, sizes, cached) for h in halves)
        return time.perf_counter() - t0, sum(b for _, b in out)


def bench_reuse():
    """The case cache on and off, same run: P2's 256 profiles in batches of 64 (a campaign's
    default batch_size) in one process and on two workers, and a subset-simulation level."""
    from joblib import Parallel, delayed, parallel_config

    n, size = 256, 64
    args = _batch_setup(n)
    _solve((args[0], args[1], args[2][:size], args[3]))            # compile / load, warm
    with parallel_config(backend="loky", n_jobs=2, inner_max_num_threads=1):
        Parallel()(delayed(_pieces)((args[0], args[1], args[2][:size], args[3]), [size], False)
                   for _ in (0, 1))                                 # start and warm the workers
    level = [32] * 10           # n_per_level = 320, p0 = 0.1: 10 MCMC steps of 32 chains
    rows = []
    for label, fn, sizes in (("P2, 1 process", _pieces, [size] * (n // size)),
                             ("P2, 2 workers", _pieces_on_two, [size] * (n // size // 2)),
                             ("subset level", _pieces, level)):
        off = min((fn(args, sizes, False) for _ in range(2)), key=lambda r: r[0])
        on = min((fn(args, sizes, True) for _ in range(2)), key=lambda r: r[0])
        rows.append((label, sum(sizes) * (2 if fn is _pieces_on_two else 1), off, on))
    print(f"case cache: KTX(18) over song_choi_3span at 300 km/h, 3d, dt = 1 ms, campaign "
          f"recording, batches of {size} (P2: {n} profiles; 2 workers: half each) and a")
    print("subset-simulation level of 10 MCMC steps of 32 passages; the cache emptied before "
          "each run (the first solve builds). passages/s = passages / simulate time; chunks:")
    print("chunks of coupling matrices computed (a solve that falls back from 64- to 8-lane "
          "tiles computes its first chunk again without the cache)")
    print(f"  {'run':<16}{'passages':>9}{'cache off':>12}{'/s':>8}{'chunks':>8}"
          f"{'cache on':>12}{'/s':>8}{'chunks':>8}{'on / off':>10}")
    for label, passages, (t_off, b_off), (t_on, b_on) in rows:
        print(f"  {label:<16}{passages:>9}{t_off:>10.2f} s{passages / t_off:>8.1f}{b_off:>8}"
              f"{t_on:>10.2f} s{passages / t_on:>8.1f}{b_on:>8}{t_off / t_on:>9.2f}x")


def bench_deck_filter():
    """The deck acceleration's zero-phase filter (`vbi_mc.assess.limits.deck_filter`) against
    scipy.signal.sosfiltfilt of the same batch, the numbers being the same to the last bit."""
    import scipy.signal

    from vbi_mc.assess import limits

    rng = np.random.default_rng(3)
    dt, f_max = 1e-3, 30.0
    sos, _ = limits._butter(limits.DECK_FILTER_ORDER,
                            limits.DECK_FILTER_FACTOR * f_max / (0.5 / dt))
    print(f"deck filter (order {limits.DECK_FILTER_ORDER}, zero phase) of a batch of "
          "histories, compiled against scipy.signal.sosfiltfilt (axis 0), best of 5:")
    for steps, columns in ((7200, 64), (3000, 100)):
        x = rng.standard_normal((steps, columns))
        ours, _ = best(lambda x=x: limits.deck_filter(x, dt, f_max), repeat=5)
        ref, _ = best(lambda x=x: scipy.signal.sosfiltfilt(sos, x, axis=0), repeat=5)
        print(f"  {columns} histories of {steps} steps: {1e3 * ours:6.2f} ms "
              f"({1e6 * ours / columns:5.1f} us each), scipy {1e3 * ref:6.2f} ms: "
              f"{ref / ours:4.1f} x faster")


def pd_concat(frames):
    import pandas as pd

    return pd.concat(frames, ignore_index=True)


SECTIONS = {"matmul": bench_matmul, "single": bench_single_passage, "batch": bench_batch,
            "memory": bench_memory, "campaign": bench_campaign, "profiles": bench_profiles,
            "ballasted": bench_ballasted, "moving_force": bench_moving_force,
            "reuse": bench_reuse, "deck_filter": bench_deck_filter}


def main(argv):
    names = argv or ["matmul", "single", "batch", "memory", "campaign", "profiles", "ballasted",
                     "moving_force", "reuse", "deck_filter", "matmul"]
    for name in names:
        SECTIONS[name]()
        print()


if __name__ == "__main__":
    main(sys.argv[1:])
