"""Tails you can trust (issue 25): every extreme-value fit carries its goodness of fit and is
flagged below a stated level, and a fit over a mixture of design cases is refused."""

import json

import numpy as np
import pandas as pd
import pytest
import scipy.stats
from campaign_texts import slab_bridge

from vbi_mc import campaign, cli
from vbi_mc.assess import reliability
from vbi_mc.output import results

SPEEDS = np.arange(200.0, 400.0, 25.0)          # eight design speeds, 64 passages each


def mixture_of_speeds(seed=1, n=64):
    """Peak stress (MPa) of the shape the issue met: seven speeds of 6-12 MPa and a resonant
    one near 19 MPa, each a Gumbel sample of its own; 512 values in all."""
    rng = np.random.default_rng(seed)
    means = np.r_[np.linspace(6.0, 12.0, 7), 19.0]
    scales = np.r_[np.full(7, 0.15), 1.0]
    stress = np.concatenate([scipy.stats.gumbel_r.rvs(m, s, size=n, random_state=rng)
                             for m, s in zip(means, scales, strict=True)])
    return pd.DataFrame({"model": "3d", "train": "ktx", "speed_kmh": np.repeat(SPEEDS, n),
                         "dx_m": np.nan, "stress_bottom_B_max_MPa": stress})


def test_the_issue_mixture_reproduced_is_flagged_by_its_fit_and_refused_by_the_table():
    runs = mixture_of_speeds()
    x = runs.stress_bottom_B_max_MPa.to_numpy()
    # the symptom: one GEV over all speeds puts the 100-passage level above the largest of
    # the 512 values (an empirical exceedance of 1/513) and fits poorly
    row = reliability.tail_fit(x, "gev", [100], intervals=False, gof_samples=39)[0]
    assert x.size == 512 and row["return_level"] > x.max()
    assert row["gof_ppcc"] < 0.95 and row["gof_ad"] > 2.5
    # now: the bootstrap p-value of A² (39 refits: the smallest p is 1/40) flags it
    assert row["gof_ad_pvalue"] < reliability.GOF_LEVEL
    assert row["gof_ok"] is False and "poor fit" in row["gof_note"]
    # and the table refuses rows of eight speeds as one sample, naming what varies
    with pytest.raises(ValueError, match=r"mixture of design cases \(speed_kmh: 8 values"):
        reliability.tail_table(runs, ["stress_bottom_B_max_MPa"])
    with pytest.raises(ValueError, match="speed_kmh: 8 values"):
        reliability.tail_table(runs, ["stress_bottom_B_max_MPa"], by=["train"])
    forced = reliability.tail_table(runs, ["stress_bottom_B_max_MPa"], return_periods=[100],
                                    intervals=False, gof_samples=0, allow_mixture=True)
    assert len(forced) == 1 and forced.gof_ok.tolist() == [False]
    assert "mixture" in forced.gof_note.iloc[0]


def test_per_speed_fits_of_the_same_rows_pass():
    runs = mixture_of_speeds()
    tails = reliability.tail_table(runs, ["stress_bottom_B_max_MPa"], by=["speed_kmh"],
                                   kind="gumbel", return_periods=[100], intervals=False,
                                   gof_samples=39)
    assert len(tails) == 8 and tails.speed_kmh.tolist() == SPEEDS.tolist()
    # each case is one Gumbel sample: at the 5 % level one false flag in 8 is plausible, more
    # than two is not (binomial P(>= 3 of 8) = 0.6 %)
    assert int(tails.gof_ok.eq(True).sum()) >= 6
    within = tails.return_level.to_numpy() < runs.groupby("speed_kmh")[
        "stress_bottom_B_max_MPa"].max().to_numpy() + 4 * np.r_[np.full(7, 0.15), 1.0]
    assert within.all()


def test_untested_fit_says_so_and_the_sequential_p_value_keeps_its_verdicts():
    rng = np.random.default_rng(4)
    gumbel = scipy.stats.gumbel_r.rvs(1.0, 0.2, size=200, random_state=rng)
    untested = reliability.tail_fit(gumbel, "gumbel", [100], intervals=False, gof_samples=0)[0]
    assert np.isnan(untested["gof_ad_pvalue"]) and untested["gof_ok"] is None
    assert "not tested" in untested["gof_note"]
    good = reliability.tail_fit(gumbel, "gumbel", [100], intervals=False, gof_samples=99)[0]
    # Besag-Clifford: a good fit stops at 10 bootstrap A² above the data's, p = 10/l
    assert good["gof_ok"] is True and good["gof_ad_pvalue"] > 0.05
    assert (reliability.extremes.GOF_STOP / good["gof_ad_pvalue"]) % 1 == pytest.approx(0)
    strict = reliability.tail_fit(gumbel, "gumbel", [100], intervals=False, gof_samples=99,
                                  gof_level=0.99)[0]
    assert strict["gof_ok"] is False              # the level is the one stated, not fixed


def test_pooled_tables_keep_their_row_and_say_it_is_a_mixture():
    runs = mixture_of_speeds().assign(limit_x_utilisation=lambda r: r.stress_bottom_B_max_MPa
                                      / 30.0, track0_sigma_d1_m=4e-4)
    lim = reliability.limit_table(runs)
    assert len(lim) == 1 and "mixture" in lim.fit_note.iloc[0]
    assert reliability.limit_table(runs, by=reliability.design_columns(runs)).fit_note.eq(
        "").all()


SMALL = """\
[campaign]
name = "tails"
seed = 7
model = "2d"
dt = 0.004

""" + slab_bridge(element_m=4.0) + """
[train]
kind = "ktx"
n_passenger = 2
axle_load = "masses"

[sampling]
speeds_kmh = [200.0, 300.0]
profiles_per_case = 200

[track]
psd = "sncf"

[reliability]
gof_samples = 39
"""


@pytest.fixture
def synthetic_results(tmp_path):
    """A results directory of two speeds without solving: 300 km/h is a bimodal sample."""
    (tmp_path / "campaign.toml").write_text(SMALL)
    camp = campaign.load(tmp_path / "campaign.toml")
    rng = np.random.default_rng(3)
    n = 200
    util = np.r_[scipy.stats.gumbel_r.rvs(0.5, 0.03, size=n, random_state=rng),
                 scipy.stats.gumbel_r.rvs(0.5, 0.01, size=n // 2, random_state=rng),
                 scipy.stats.gumbel_r.rvs(0.8, 0.01, size=n // 2, random_state=rng)]
    runs = pd.DataFrame({"case_id": np.repeat([0, 1], n), "sample": np.tile(np.arange(n), 2),
                         "model": "2d", "train": camp.labels[0],
                         "speed_kmh": np.repeat([200.0, 300.0], n),
                         "track0_sigma_d1_m": rng.uniform(3e-4, 5e-4, 2 * n),
                         "limit_x_utilisation": util})
    runs.to_parquet(tmp_path / "runs.parquet")
    (tmp_path / "meta.json").write_text(json.dumps(
        {"campaign": "tails", "spec_hash": camp.spec_hash, "n_passages": 2 * n}))
    return results.open_results(tmp_path)


def test_results_tails_take_return_periods_and_gof_samples_and_flag(synthetic_results,
                                                                      capsys):
    res = synthetic_results
    tails = res.tails(["limit_x_utilisation"], intervals=False, return_periods=[10, 100, 1000])
    assert tails.return_period.tolist() == [10, 100, 1000] * 2
    verdict = tails.drop_duplicates("speed_kmh").set_index("speed_kmh")
    # [reliability] gof_samples = 39 reaches the fits: the p-values are of a bootstrap
    assert verdict.gof_ad_pvalue.notna().all()
    assert verdict.gof_ok.tolist() == [True, False]
    none = res.tails(["limit_x_utilisation"], intervals=False, gof_samples=0)
    assert none.gof_ok.isna().all()
    assert cli.main(["summary", str(res.dir)]) == 0
    out = capsys.readouterr().out
    title, header, *rows = out[out.index("tail fits flagged"):].split("\n\n")[0].splitlines()
    assert "A² bootstrap p < 0.05" in title and header.split()[:3] == ["model", "train",
                                                                      "speed_kmh"]
    assert [r.split()[2] for r in rows] == ["300"]      # only the bimodal case
