"""Case-level reuse in the VBI path (issue 27, item 2): the per-chunk coupling matrices of a case
are built once per process and read by every later batch and subset-simulation step of it,
without changing a bit of any result (`vbi_mc.solve.case_cache`)."""

import numpy as np
import pandas as pd
import pytest
from campaign_texts import slab_bridge

from vbi_mc import campaign
from vbi_mc.campaign import store
from vbi_mc.output import results
from vbi_mc.solve import case_cache

BASE = """\
[campaign]
name = "reuse"
seed = 11
model = "3d"
dt = 0.004
batch_size = 16

""" + slab_bridge() + """
[train]
kind = "ktx"
n_passenger = 2
axle_load = "masses"

[sampling]
speeds_kmh = [250.0, 300.0]
profiles_per_case = 40

[track]
psd = "sncf"
approach_m = 20.0
n_terms = 256

[outputs]
points = ["M"]
"""

SUBSET = BASE.replace("speeds_kmh = [250.0, 300.0]\nprofiles_per_case = 40",
                      'speeds_kmh = [300.0]\ndesign = "subset"') + """
[subset]
limit_states = [{ quantity = "body_acc_max_m_s2", threshold = 0.2 }]
n_per_level = 100
max_levels = 3
"""


def _run(tmp_path, text, name):
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    out = campaign.run(campaign.load(path), out=tmp_path / name, jobs=1, progress=False)
    return results.open_results(out)


@pytest.fixture
def counted(monkeypatch):
    monkeypatch.delenv(case_cache.ENV, raising=False)
    case_cache.reset()
    yield
    case_cache.reset()


def test_a_subset_simulation_builds_its_case_once(tmp_path, counted):
    res = _run(tmp_path, SUBSET, "sus")
    sub = res.subset()
    steps = len(list((res.dir / "subset" / "case000000_ls0").glob("L*_S*.npz")))
    assert steps > 3                 # level 0 and the MCMC steps: separate evaluate() calls
    # every batch of every step solved the one case, and only the first built its matrices
    assert case_cache.builds() == 1
    assert case_cache.hits() >= steps - 1
    # no chunk's per-step matrices were computed twice: those computed are those held
    assert case_cache.chunks_built() == case_cache.held_chunks() > 1
    assert int(sub.n.iloc[0]) > 100
    assert 0 < case_cache.held_bytes() <= case_cache.MAX_BYTES


def test_a_campaign_table_is_bit_identical_without_the_cache(tmp_path, counted, monkeypatch):
    cached = _run(tmp_path, BASE, "on").runs
    assert case_cache.builds() == 2 and case_cache.hits() == 4    # 2 cases of 3 batches
    per_solve = case_cache.held_chunks() / 2
    assert case_cache.chunks_built() == case_cache.held_chunks()
    case_cache.reset()
    monkeypatch.setenv(case_cache.ENV, "0")
    plain = _run(tmp_path, BASE, "off").runs
    assert case_cache.builds() == 6 and case_cache.hits() == 0
    assert case_cache.chunks_built() >= 6 * per_solve
    assert case_cache.held_bytes() == 0
    assert len(plain) == 80
    pd.testing.assert_frame_equal(cached, plain, check_exact=True)
    a = store.read_chunks(tmp_path / "on" / "chunks").sort_values(["case_id", "sample"])
    b = store.read_chunks(tmp_path / "off" / "chunks").sort_values(["case_id", "sample"])
    pd.testing.assert_frame_equal(a.reset_index(drop=True), b.reset_index(drop=True),
                                  check_exact=True)


def test_the_cache_keeps_a_few_cases_at_most(counted, monkeypatch):
    monkeypatch.setattr(case_cache, "MAX_ENTRIES", 2)
    for name in ("a", "b", "c"):
        ent = case_cache.entry(case_cache.digest(name))
        case_cache.chunk(ent, 0, lambda: _Blob(1000))
    assert case_cache.builds() == 3 and case_cache.entries() == 2
    assert case_cache.entry(case_cache.digest("c")) is not None and case_cache.hits() == 1
    assert case_cache.entry(case_cache.digest("a")).chunks == []   # the oldest went first
    monkeypatch.setattr(case_cache, "MAX_BYTES", 4000)
    case_cache.reset()
    ent = case_cache.entry(case_cache.digest("big"))
    for i in range(3):
        case_cache.chunk(ent, i, lambda: _Blob(200))              # 1600 bytes each
    assert case_cache.held_bytes() == 0 and not ent.kept          # over the budget: not kept


class _Blob:
    def __init__(self, n):
        self.a = np.zeros(n)


def test_a_batch_memory_counts_the_case_cache_where_solves_fill_it(tmp_path, counted,
                                                                   monkeypatch):
    from vbi_mc.campaign import memory

    def need(text, name):
        path = tmp_path / f"{name}.toml"
        path.write_text(text)
        camp = campaign.load(path)
        bridge, passages = camp.build({"speed_kmh": 250.0})
        return memory.batch_memory(camp, passages[0].train, bridge)

    coupled = need(BASE, "coupled")
    force_text = (BASE.replace('model = "3d"', 'model = "moving_force"')
                  .replace("profiles_per_case = 40", "profiles_per_case = 1"))
    forces = need(force_text, "forces")
    monkeypatch.setenv(case_cache.ENV, "0")
    assert case_cache.budget() == 0
    assert coupled - need(BASE, "off") == case_cache.MAX_BYTES      # the cache's whole budget
    assert forces == need(force_text, "forces_off")                  # nothing kept there
