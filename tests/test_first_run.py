"""A campaign's first run: the compiled step's variants it needs, compiled ahead with a message."""

import io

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
    big = first_run.wanted(camp, cases, first_run.WIDE_PAYS_PASSAGES)
    wide = kernel.WIDE
    assert big == [(8, 1), (8, 2), (wide, 1), (wide, 2)]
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
