"""Probabilities that mean what they say, at the level of a campaign (issue 11): one per design
case, pooled only with the campaign's weights, subset simulation as a campaign design."""

import json

import numpy as np
import pandas as pd
import pytest
from campaign_texts import slab_bridge

from vbi_mc import campaign, cli
from vbi_mc.assess.reliability import subset
from vbi_mc.campaign import subset_runner
from vbi_mc.output import report, results

SMALL = """\
[campaign]
name = "two speeds"
seed = 7
model = "3d"
dt = 0.004

""" + slab_bridge() + """
[train]
kind = "ktx"
n_passenger = 2
axle_load = "masses"

[sampling]
speeds_kmh = [200.0, 300.0]
profiles_per_case = 48

[track]
psd = "sncf"
approach_m = 20.0
n_terms = 256

[outputs]
points = ["M"]

[traffic]
trains_per_day = 100
design_life_years = 100
"""


def _run(tmp_path, text, name="c.toml"):
    path = tmp_path / name
    path.write_text(text)
    out = campaign.run(campaign.load(path), out=tmp_path / "r", jobs=1, progress=False)
    return results.open_results(out)


@pytest.fixture(scope="module")
def two_speeds(tmp_path_factory):
    weighted = SMALL + "\n[sampling.weights]\nspeeds_kmh = [0.25, 0.75]\n"
    return _run(tmp_path_factory.mktemp("speeds"), weighted)


def test_a_campaign_with_two_speeds_gives_one_probability_per_speed(two_speeds):
    res = two_speeds
    assert res.design_columns == ["model", "train", "speed_kmh"]
    threshold = float(np.quantile(res.runs.body_acc_max_m_s2, 0.9))
    table = res.probabilities({"body_acc_max_m_s2": threshold})
    assert list(table.speed_kmh) == [200.0, 300.0]
    assert (table.kind == "probability").all() and (table.n == 48).all()
    for _, row in table.iterrows():
        sel = res.runs[res.runs.speed_kmh == row.speed_kmh]
        assert row.k == int((sel.body_acc_max_m_s2 > threshold).sum())
    # per year with the campaign's traffic: 1 − (1 − p)^(100·365)
    p = table.p.to_numpy()
    assert np.allclose(table.p_year, 1 - (1 - p) ** 36500, rtol=1e-9)


def test_with_speed_weights_the_pooled_probability_is_the_weighted_sum(two_speeds):
    res = two_speeds
    threshold = float(np.quantile(res.runs.body_acc_max_m_s2, 0.8))
    per_case = res.probabilities({"body_acc_max_m_s2": threshold}).set_index("speed_kmh")
    pooled = res.pooled({"body_acc_max_m_s2": threshold})
    assert len(pooled) == 1
    expected = 0.25 * per_case.p[200.0] + 0.75 * per_case.p[300.0]
    assert pooled.p.iloc[0] == pytest.approx(expected, rel=1e-12)
    assert pooled.p_low.iloc[0] <= expected <= pooled.p_high.iloc[0]


def test_without_weights_nothing_is_pooled_and_a_smooth_sweep_gives_no_probability(tmp_path):
    smooth = SMALL.replace('psd = "sncf"', 'psd = "none"').replace("profiles_per_case = 48",
                                                                 "profiles_per_case = 1")
    res = _run(tmp_path, smooth.replace("n_terms = 256\n", ""))
    assert res.pooled() is None
    table = res.probabilities()
    assert (table.kind == "deterministic").all() and table.p.isna().all()
    built = report.build(res.dir, formats=("html",), out_dir=tmp_path / "rep")
    html = built["html"].read_text(encoding="utf-8")
    assert "no probability is given" in html and "P(exceed)" not in html


SUBSET = SMALL.replace("speeds_kmh = [200.0, 300.0]\nprofiles_per_case = 48",
                       'speeds_kmh = [300.0]\ndesign = "subset"') + """
[subset]
limit_states = [{ quantity = "body_acc_max_m_s2", threshold = 0.25 }]
n_per_level = 200
"""


def test_subset_simulation_campaign_keeps_its_levels_and_resumes(tmp_path):
    res = _run(tmp_path, SUBSET)
    sub = res.subset()
    assert len(sub) == 1 and sub.n.iloc[0] > 200 and 0 < sub.p.iloc[0] < 0.05
    levels = res.subset_levels(0, 0)
    assert levels.threshold.iloc[-1] == pytest.approx(0.25)
    assert np.all(np.diff(levels.threshold.to_numpy()) > 0)
    samples = res.subset_samples(0, 0)
    assert len(samples) == sub.n.iloc[0] and set(samples.level) == set(levels.level)
    assert len(res.runs) == 200                           # level 0: an independent sample
    # a lost batch is solved again, to the same estimate
    folder = res.dir / "subset" / "case000000_ls0"
    last = sorted(folder.glob("L*_S*.npz"))[-1]
    last.unlink()
    (res.dir / "subset" / "results.parquet").unlink()
    again = _run(tmp_path, SUBSET)
    pd.testing.assert_frame_equal(again.subset(), sub)


def test_subset_estimates_are_probabilities_per_design_case(tmp_path, capsys):
    res = _run(tmp_path, SUBSET)
    sub = res.subset().iloc[0]
    table = res.probabilities()
    row = table[(table.kind == "subset") & (table.quantity == "body_acc_max_m_s2")]
    assert len(row) == 1
    row = row.iloc[0]
    assert row.p == sub.p and row.speed_kmh == 300.0 and row.threshold == pytest.approx(0.25)
    # k counts the last level's passages above the threshold, n every passage solved
    assert row.k > 0 and row.n == sub.n and not row.ok
    assert row.p_low < row.p < row.p_high and row["cov_upper"] >= row["cov"]
    assert (table.kind == "probability").any()           # the code checks, from level 0
    assert cli.main(["summary", str(res.dir)]) == 0
    text = capsys.readouterr().out
    assert "body_acc_max_m_s2" in text and "subset" in text
    meta = json.loads((res.dir / "meta.json").read_text())
    assert meta["subset_passages"] == int(sub.n) and meta["n_passages"] == 200
    line = subset_runner.console_line(0, "x", subset.SubsetResult.load(
        res.dir / "subset" / "case000000_ls0.npz"))
    assert f"= {int(sub.n)} in all" in line and line.count(",") >= 3


def test_subset_design_needs_the_irregularity_and_grid_parameters(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text(SUBSET.replace('psd = "sncf"', 'psd = "none"').replace("n_terms = 256\n",
                                                                          ""))
    with pytest.raises(campaign.SpecError, match="subset simulation moves the track"):
        campaign.load(path)
    path.write_text(SUBSET + '\n[uncertain.bridge]\ndamping_ratio = { dist = "uniform", '
                    'loc = 0.01, scale = 0.02 }\n')
    with pytest.raises(campaign.SpecError, match="as grid values"):
        campaign.load(path)
