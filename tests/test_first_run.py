"""A campaign's first run: the compiled step's variants it needs, compiled ahead with a message."""

import io
import re

import pytest

from vbi_mc.campaign import executors, first_run, loader, runner
from vbi_mc.solve import kernel, precompile
from vbi_mc.solve.kernel import variants

TEXT = """\
[campaign]
name = "first"
seed = 1
dt = 0.002
batch_size = {batch}

[bridge]
builtin = "song_choi_3span"

[train]
kind = "ktx"
n_passenger = 3

{second}

[sampling]
speeds_kmh = [300.0]
{dx}
profiles_per_case = {n}

[track]
psd = "{psd}"
{model}
"""


def _campaign(batch=64, two=True, psd="sncf", model=""):
    text = TEXT.format(batch=batch, second="[second_train]\ntrack = 1" if two else "",
                       dx='dx_m = ["none", 0.0]' if two else "", psd=psd, model=model,
                       n=1 if psd == "none" else 4)
    camp = loader.loads(text, "first.toml")
    return camp, camp.cases


def test_the_variants_a_campaign_needs():
    camp, cases = _campaign()
    assert first_run.wanted(camp, cases, 8) == [(8, 1), (8, 2)]
    # the wide tiles only where they repay minutes of compiling
    wide = kernel.WIDE
    big = first_run.wanted(camp, cases, first_run.WIDE_PAYS_PASSAGES[wide])
    assert big == [(8, 1), (8, 2), (wide, 1), (wide, 2)]
    assert first_run.wanted(camp, cases, first_run.WIDE_PAYS_PASSAGES[wide] - 1) == [(8, 1),
                                                                                   (8, 2)]
    camp, cases = _campaign(batch=16)                  # a batch that runs in 8-lane tiles
    assert (wide, 1) not in first_run.wanted(camp, cases, 10**6)
    camp, cases = _campaign(two=False)
    assert first_run.wanted(camp, cases, 8) == [(8, 1)]
    camp, cases = _campaign(psd="none")          # smooth: one zero profile
    assert first_run.wanted(camp, cases, 8) == [(8, 1)]
    camp, cases = _campaign(model='model = "ballasted"')
    assert first_run.wanted(camp, cases, 8) == []


def test_missing_variants_are_compiled_ahead_with_a_message(monkeypatch):
    camp, cases = _campaign()
    compiled = []
    monkeypatch.setattr(precompile, "missing", lambda wanted: [v for v in wanted if v[1] == 2])
    monkeypatch.setattr(precompile, "compile_ahead", lambda todo: compiled.extend(todo))
    out = io.StringIO()
    first_run.compile_step(camp, cases, 8, stream=out)
    assert compiled == [(8, 2)]
    text = out.getvalue()
    assert "compiling the solver's step (first run only): 8-lane tiles on 2 tracks" in text
    assert "about a minute" in text and "compiled in" in text
    quiet = io.StringIO()
    first_run.compile_step(camp, cases, 8, stream=quiet, quiet=True)
    assert quiet.getvalue() == ""
    # nothing missing: no message, nothing compiled
    monkeypatch.setattr(precompile, "missing", lambda wanted: [])
    compiled.clear()
    out = io.StringIO()
    assert first_run.compile_step(camp, cases, 8, stream=out) == 0.0
    assert compiled == [] and out.getvalue() == ""


def test_a_solved_variant_is_ready_and_probing_compiles_nothing():
    precompile.solve_briefly(8, 1)
    assert precompile.is_ready(8, 1)
    # a probe stops at the step's first call: it takes no step, so a missing variant costs
    # no compile (here: the probe of a cached one returns before any step too)
    before = dict(variants.run_chunk.stats.cache_misses)
    precompile.is_ready(8, 2)
    assert dict(variants.run_chunk.stats.cache_misses) == before


def test_the_eta_counts_the_work_left_not_the_passages(monkeypatch):
    # passages at half the speed take twice the steps: an ETA in passages alone reads the
    # slow cases first as if every case were as slow
    camp, cases = _campaign()
    run = runner.Runner(camp, None, executors.Serial(), progress=True)
    one = cases[cases.dx_m.isna()].iloc[0].to_dict()
    slow, fast = dict(one, speed_kmh=200.0), dict(one, speed_kmh=400.0)
    assert run.passage_work(slow) == pytest.approx(2 * run.passage_work(fast))
    two = cases[cases.dx_m.notna()].iloc[0].to_dict()
    assert run.passage_work(two) > run.passage_work(one)        # two trains, dx
    clock = iter([0.0, 0.0, 0.0, 10.0])
    monkeypatch.setattr(runner.time, "perf_counter", lambda: next(clock))
    out = io.StringIO()
    bar = runner.Progress(8, stream=out)
    bar.update(0)                  # the clock starts
    bar.queue(4.0)                 # e.g. one slow task (3 units) and one fast (1 unit)
    bar.update(4, work=3.0)        # the slow one took 10 s: 1 unit left, 3.3 s
    assert "4/8 passages" in out.getvalue() and "ETA 00:03" in out.getvalue()


# -------------------------------------------------------- the kernel's cache follows its sources


def _touch(folder, names):
    for name in names:
        (folder / name).write_bytes(b"x")


def test_a_changed_kernel_source_removes_the_kernels_cache_and_nothing_else(tmp_path):
    from vbi_mc.solve.kernel import stale_cache

    kernel_files = ["step.run_chunk-176.py311.nbi", "step.run_chunk-176.py311.1.nbc",
                    "rows.channels-49.py311.nbi", "lanes.put-90.py311.1.nbc",
                    "tile_products.gemm-30.py311.nbi"]
    others = ["limits._filtfilt-237.py311.nbi", "step.cpython-311.pyc"]
    _touch(tmp_path, kernel_files + others)
    (tmp_path / stale_cache.DIGEST_FILE).write_text("old\n")
    removed = stale_cache.drop_if_stale(tmp_path, "new")
    assert sorted(p.name for p in removed) == sorted(kernel_files)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(others + [stale_cache.DIGEST_FILE])
    assert (tmp_path / stale_cache.DIGEST_FILE).read_text().strip() == "new"
    # the same sources again: what was compiled since is kept
    _touch(tmp_path, kernel_files)
    assert stale_cache.drop_if_stale(tmp_path, "new") == []
    assert all((tmp_path / n).exists() for n in kernel_files)
    # a cache without a digest (written before the digest was kept) is not trusted
    (tmp_path / stale_cache.DIGEST_FILE).unlink()
    assert len(stale_cache.drop_if_stale(tmp_path, "new")) == len(kernel_files)


def test_the_digest_changes_with_each_of_the_kernels_sources(tmp_path):
    from vbi_mc.solve.kernel import stale_cache

    names = {p.name for p in stale_cache.sources()}
    assert {"step.py", "rows.py", "lanes.py", "tile_products.py", "vector_width.py"} <= names
    # every module of the kernel that numba compiles is covered
    compiled = re.compile(r"^@(jit|_lane|intrinsic|overload|numba)", re.MULTILINE)
    jitted = {p.stem for p in stale_cache.KERNEL.glob("*.py") if compiled.search(p.read_text())}
    assert {"step", "rows", "lanes", "tile_products"} <= jitted
    assert jitted <= set(stale_cache.MODULES)
    copies = []
    for p in stale_cache.sources():
        copy = tmp_path / p.name
        copy.write_bytes(p.read_bytes())
        copies.append(copy)
    base = stale_cache.digest(copies)
    assert base == stale_cache.digest(stale_cache.sources())
    for copy in copies:
        text = copy.read_bytes()
        copy.write_bytes(text + b"\n# edited\n")
        assert stale_cache.digest(copies) != base, copy.name
        copy.write_bytes(text)


def test_the_kernel_keeps_the_digest_of_its_sources_where_numba_caches_it():
    from vbi_mc.solve.kernel import stale_cache

    where = stale_cache.cache_dir_of(kernel.run_chunk)
    assert where is not None
    kept = (stale_cache.Path(where) / stale_cache.DIGEST_FILE).read_text().strip()
    assert kept == stale_cache.digest(stale_cache.sources())
