"""Reliability statistics against synthetic models with known answers."""

import math

import numpy as np
import pandas as pd
import pytest
import scipy.stats

from vbi_mc.assess import reliability
from vbi_mc.assess.reliability import subset


def test_interval_covers_a_known_exceedance_probability():
    # utilisation ~ N(0.7, 0.15): P(u > 1) = Φ(-2) = 0.02275
    p_true = scipy.stats.norm.sf(2.0)
    rng = np.random.default_rng(2026)
    one = reliability.exceedance(rng.normal(0.7, 0.15, 4000))
    assert one["p_low"] <= p_true <= one["p_high"]
    assert one["beta"] == pytest.approx(scipy.stats.norm.isf(one["p"]), rel=1e-12)
    # and over repetitions the exact interval covers at least its 95 % (it is conservative)
    for method in ("exact", "wilson"):
        hits = 0
        for _ in range(400):
            r = reliability.exceedance(rng.normal(0.7, 0.15, 500), method=method)
            hits += r["p_low"] <= p_true <= r["p_high"]
        floor = 0.94 if method == "exact" else 0.92
        assert hits / 400 >= floor


def test_cov_and_samples_needed():
    values = np.r_[np.full(10, 2.0), np.zeros(990)]     # 10 exceedances in 1000
    r = reliability.exceedance(values, target_cov=0.1)
    assert r["k"] == 10 and r["p"] == 0.01
    assert r["cov"] == pytest.approx(math.sqrt(0.99 / 10), rel=1e-12)
    assert r["n_for_target_cov"] == 9900                # (1 - p)/(p·0.1²)
    none = reliability.exceedance(np.zeros(100))
    assert none["p"] == 0.0 and none["beta"] == math.inf and none["p_high"] > 0
    with pytest.raises(ValueError, match="method"):
        reliability.exceedance(values, method="wald")


# ----------------------------------------------------------------------------- design cases


def two_speed_runs(rng, n=400):
    """Utilisation ~ N(0.7, 0.15) at 200 km/h and N(0.8, 0.1) at 300 km/h, with profiles."""
    return pd.DataFrame({
        "model": "3d", "speed_kmh": np.repeat([200.0, 300.0], n), "dx_m": np.nan,
        "track0_sigma_d1_m": rng.uniform(3e-4, 5e-4, 2 * n),
        "limit_x_utilisation": np.r_[rng.normal(0.7, 0.15, n), rng.normal(0.8, 0.1, n)],
        "defl_A_max_m": rng.gumbel(3e-4, 2e-5, 2 * n)})


P_TRUE = {200.0: scipy.stats.norm.sf(2.0), 300.0: scipy.stats.norm.sf(2.0)}


def test_two_speeds_give_one_probability_per_speed():
    runs = two_speed_runs(np.random.default_rng(1))
    table = reliability.case_table(runs, ["model", "speed_kmh", "dx_m"],
                                   reliability.limit_targets(runs))
    assert table.speed_kmh.tolist() == [200.0, 300.0]
    assert table.dx_m.isna().all()                    # NaN (no second train) kept as a case
    assert (table.kind == "probability").all() and (table.n == 400).all()
    for row in table.itertuples():
        sel = runs[runs.speed_kmh == row.speed_kmh].limit_x_utilisation
        assert row.k == int((sel > 1.0).sum())
        assert row.p_low <= P_TRUE[row.speed_kmh] <= row.p_high
    lim = reliability.limit_table(runs, by=["model", "speed_kmh", "dx_m"])
    assert lim.limit.tolist() == ["x", "x"] and lim.k.tolist() == table.k.tolist()
    # the old call without design columns still gives one pooled row (callers migrate to by=)
    assert len(reliability.limit_table(runs)) == 1
    with pytest.raises(ValueError, match="design column"):
        reliability.case_table(runs, ["train"], {"limit_x_utilisation": 1.0})


def test_weighted_speeds_pool_to_the_weighted_sum():
    runs = two_speed_runs(np.random.default_rng(2))
    cols = ["model", "speed_kmh", "dx_m"]
    table = reliability.case_table(runs, cols, {"limit_x_utilisation": 1.0})
    pooled = reliability.pool(table, {"speed_kmh": {200: 0.3, 300: 0.7}})
    k = {v: int((runs[runs.speed_kmh == v].limit_x_utilisation > 1).sum()) for v in (200, 300)}
    assert len(pooled) == 1 and pooled.model.iloc[0] == "3d"
    assert pooled.p.iloc[0] == pytest.approx(0.3 * k[200] / 400 + 0.7 * k[300] / 400,
                                             rel=1e-12)
    # shares are normalised: 3:7 is 0.3/0.7
    again = reliability.pool(table, {"speed_kmh": {200: 3, 300: 7}})
    assert again.p.iloc[0] == pytest.approx(pooled.p.iloc[0], rel=1e-12)
    with pytest.raises(ValueError, match="miss"):
        reliability.pool(table, {"speed_kmh": {200: 1.0}})
    with pytest.raises(ValueError, match="method"):
        reliability.pool(table, {"speed_kmh": {200: 1, 300: 1}}, method="wald")


def test_pooling_across_models_is_refused():
    rng = np.random.default_rng(3)
    a, b = two_speed_runs(rng), two_speed_runs(rng)
    b["model"] = "2d"
    runs = pd.concat([a, b], ignore_index=True)
    table = reliability.case_table(runs, ["model", "speed_kmh"], {"limit_x_utilisation": 1.0})
    with pytest.raises(ValueError, match="across models"):
        reliability.pool(table, {"model": {"3d": 0.5, "2d": 0.5}})
    # pooling the speeds keeps the models apart
    pooled = reliability.pool(table, {"speed_kmh": {200: 0.5, 300: 0.5}})
    assert sorted(pooled.model) == ["2d", "3d"]


@pytest.mark.parametrize("method,floor", [("jeffreys", 0.92), ("bonferroni", 0.95)])
def test_pooled_interval_covers_the_total_probability(method, floor):
    # three cases with p = 0.02, 0.005, 0.05 and weights 0.5, 0.3, 0.2: P = 0.0215 exactly.
    # 300 repetitions of 500 passages per case: the Jeffreys mixture is approximately
    # calibrated (its coverage is near 95 %, floor 92 % = 3 binomial standard deviations);
    # Bonferroni with exact intervals is conservative by construction (floor 95 %).
    p = np.array([0.02, 0.005, 0.05])
    w = np.array([0.5, 0.3, 0.2])
    truth = float(w @ p)
    rng = np.random.default_rng(4)
    hits = 0
    for r in range(300):
        k = rng.binomial(500, p)
        table = pd.DataFrame(dict(model="3d", speed_kmh=[100.0, 200.0, 300.0],
                                  quantity="q", threshold=1.0, kind="probability", n=500, k=k,
                                  p=k / 500, cov=np.nan, ok=k == 0))
        out = reliability.pool(table, {"speed_kmh": dict(zip([100, 200, 300], w,
                                                            strict=True))},
                               design_columns=["model", "speed_kmh"], method=method, seed=r,
                               draws=4000)
        hits += out.p_low.iloc[0] <= truth <= out.p_high.iloc[0]
    assert hits / 300 >= floor


def test_a_deterministic_case_is_a_value_not_a_probability():
    # a speed sweep of a moving-force model: no profile, no random parameter
    runs = pd.DataFrame({"model": "moving_force", "speed_kmh": [200.0, 250.0, 300.0],
                         "limit_x_utilisation": [0.6, 1.2, 0.9]})
    table = reliability.limit_table(runs, by=["model", "speed_kmh"])
    assert (table.kind == "deterministic").all()
    assert table.p.isna().all() and table.beta.isna().all()
    assert table.value.tolist() == [0.6, 1.2, 0.9]
    assert table.ok.tolist() == [True, False, True]
    # even pooled as one "case", three deterministic values are not a probability of 1/3
    assert reliability.limit_table(runs).p.isna().all()
    # a weighted pool of deterministic cases is the weight of the failing ones, no interval
    pooled = reliability.pool(table, {"speed_kmh": {200: 0.2, 250: 0.5, 300: 0.3}})
    assert pooled.p.iloc[0] == pytest.approx(0.5) and pooled.p_high.iloc[0] == pytest.approx(0.5)
    # an uncertain parameter that varies within a case makes it random
    runs["bridge.damping_ratio"] = [0.01, 0.02, 0.03]
    assert (reliability.limit_table(runs, by=["model"]).kind == "probability").all()


def test_subset_rows_pool_with_binomial_rows():
    res = subset.run(lambda u: u[:, 0], 5, 3.0, n_per_level=500, seed=0)
    row = reliability.subset_row(res, model="3d", speed_kmh=300.0, quantity="q")
    binom = dict(model="3d", speed_kmh=200.0, quantity="q", threshold=3.0, kind="probability",
                 n=10_000, k=10, p=1e-3, cov=math.sqrt(0.999 / 10), ok=False)
    table = pd.DataFrame([binom, row])
    out = reliability.pool(table, {"speed_kmh": {200: 0.5, 300: 0.5}},
                           design_columns=["model", "speed_kmh"])
    assert out.p.iloc[0] == pytest.approx(0.5e-3 + 0.5 * res.probability, rel=1e-12)
    assert out.p_low.iloc[0] < out.p.iloc[0] < out.p_high.iloc[0]


# ----------------------------------------------------------------------------- per period


def test_annual_and_reference_period_probabilities():
    # EN 1990 Table C.2 (RC2): β = 4.7 for 1 year corresponds to β = 3.8 for 50 years
    table = pd.DataFrame(dict(p=[scipy.stats.norm.sf(4.7)], p_low=[scipy.stats.norm.sf(4.8)],
                              p_high=[scipy.stats.norm.sf(4.6)]))
    out = reliability.period_table(table, passages_per_year=1, design_life_years=50)
    assert out.beta_year.iloc[0] == pytest.approx(4.7, abs=1e-9)
    assert out.beta_life.iloc[0] == pytest.approx(3.8, abs=0.05)
    assert out.beta_life_low.iloc[0] < out.beta_life.iloc[0] < out.beta_life_high.iloc[0]
    # the defining relation Φ(β_T) = Φ(β_1)^T
    assert scipy.stats.norm.cdf(out.beta_life.iloc[0]) == pytest.approx(
        scipy.stats.norm.cdf(4.7) ** 50, rel=1e-12)
    # tiny p: 1 - (1 - p)^n by the series n·p − C(n,2)·p², where the naive form rounds to 0
    p, n = 1e-17, 1e6
    assert float(1 - (1 - p) ** n) == 0.0
    got = reliability.annual_probability(p, n)
    assert got == pytest.approx(n * p - n * (n - 1) / 2 * p * p, rel=1e-9)
    # one exceedance a year at 100 trains a day: p = 1/36500 gives P₁ = 1 − e^{−1} closely
    assert reliability.annual_probability(1 / 36500, 36500) == pytest.approx(
        1 - math.exp(-1), rel=1e-4)
    with pytest.raises(ValueError, match="passages_per_year"):
        reliability.period_table(table, 0)


# ----------------------------------------------------------------------------- tails


def test_gumbel_and_gev_fits_recover_return_levels():
    rng = np.random.default_rng(7)
    loc, scale = 1.0, 0.2
    x = scipy.stats.gumbel_r.rvs(loc, scale, size=3000, random_state=rng)
    true = scipy.stats.gumbel_r.ppf(1 - 1 / 1000, loc, scale)
    for kind in ("gumbel", "gev"):
        fit = reliability.fit_extreme(x, kind)
        assert fit[0].startswith(kind)
        assert reliability.return_level(fit, 1000) == pytest.approx(true, rel=0.05)
    assert reliability.fit_extreme(x[:10]) is None
    # the maximum likelihood is at least as high as scipy's own fitter finds
    y = scipy.stats.genextreme.rvs(-0.15, 2.0, 0.5, size=500, random_state=rng)
    _, c, lo, sc = reliability.fit_extreme(y)
    ours = scipy.stats.genextreme.logpdf(y, c, lo, sc).sum()
    theirs = scipy.stats.genextreme.logpdf(y, *scipy.stats.genextreme.fit(y)).sum()
    assert ours >= theirs - 1e-6
    assert c == pytest.approx(-0.15, abs=0.1)


@pytest.mark.parametrize("kind,c", [("gumbel", 0.0), ("gev", -0.1)])
def test_return_level_interval_covers_the_truth(kind, c):
    # 40 samples of 300 peaks; the 1-in-1000 level (within 10 × n). Profile-likelihood
    # intervals are asymptotically exact: coverage near 95 %; the floor 85 % allows three
    # binomial standard deviations (3.4 % each) of 40 repetitions.
    m = 1000
    dist = scipy.stats.genextreme(c, 1.0, 0.2)
    truth = dist.isf(1 / m)
    rng = np.random.default_rng(11)
    hits, width = 0, []
    for _ in range(40):
        rows = reliability.tail_fit(dist.rvs(300, random_state=rng), kind, return_periods=[m],
                                    gof_samples=0)          # intervals only: no bootstrap
        r = rows[0]
        assert r["interval"] == "profile likelihood"
        assert r["return_low"] < r["return_level"] < r["return_high"]
        hits += r["return_low"] <= truth <= r["return_high"]
        width.append(r["return_high"] - r["return_low"])
    assert hits >= 34
    assert np.median(width) < 0.5 * truth          # informative, not [0, inf)


def test_extrapolation_guard():
    x = scipy.stats.gumbel_r.rvs(1.0, 0.2, size=200, random_state=np.random.default_rng(5))
    rows = reliability.tail_fit(x, "gumbel", return_periods=[100, 2000, 10_000])
    assert [r["extrapolated"] for r in rows] == [False, False, False]
    assert np.isfinite(rows[1]["return_level"])          # 2000 = 10 × n: allowed
    assert math.isnan(rows[2]["return_level"]) and "not given" in rows[2]["note"]
    allowed = reliability.tail_fit(x, "gumbel", return_periods=[10_000],
                                   allow_extrapolation=True)[0]
    assert allowed["extrapolated"] and np.isfinite(allowed["return_level"])
    runs = pd.DataFrame({"defl_A_max_m": x, "track0_sigma_d1_m": 1e-4})
    peaks = reliability.peak_table(runs)
    assert np.isfinite(peaks.return_100.iloc[0]) and math.isnan(peaks.return_10000.iloc[0])
    assert np.isfinite(reliability.peak_table(runs, allow_extrapolation=True).return_10000[0])
    q = reliability.quantity_table(runs, {"defl_A_max_m": 3.0})   # fitted tail ~1e-5 < 1/2000
    assert math.isnan(q.p_fitted.iloc[0])


def test_goodness_of_fit_tells_a_wrong_family():
    rng = np.random.default_rng(8)
    gumbel = scipy.stats.gumbel_r.rvs(1.0, 0.2, size=400, random_state=rng)
    heavy = scipy.stats.genextreme.rvs(-0.4, 1.0, 0.2, size=400, random_state=rng)  # ξ = 0.4
    good = reliability.tail_fit(gumbel, "gumbel", [100], intervals=False, gof_samples=99)[0]
    bad = reliability.tail_fit(heavy, "gumbel", [100], intervals=False, gof_samples=99)[0]
    assert good["gof_ad_pvalue"] > 0.05 and bad["gof_ad_pvalue"] < 0.02
    assert bad["gof_ad"] > good["gof_ad"] and bad["gof_ppcc"] < good["gof_ppcc"]
    assert good["gof_ppcc"] > 0.99


def test_tail_table_per_case():
    runs = two_speed_runs(np.random.default_rng(9))
    tails = reliability.tail_table(runs, ["defl_A_max_m"], by=["speed_kmh"],
                                   return_periods=[100, 1000])
    assert len(tails) == 4 and set(tails.speed_kmh) == {200.0, 300.0}
    assert (tails.return_low < tails.return_level).all()
    assert (tails.return_level < tails.return_high).all()
    with pytest.raises(ValueError, match="not columns"):
        reliability.tail_table(runs, ["defl_Z_max_m"])


def test_limit_and_peak_tables():
    rng = np.random.default_rng(1)
    runs = pd.DataFrame({"speed_kmh": np.repeat([200.0, 300.0], 200),
                         "track0_sigma_d1_m": 4e-4,
                         "limit_x_utilisation": np.r_[rng.normal(0.5, 0.1, 200),
                                                      rng.normal(0.9, 0.1, 200)],
                         "defl_A_max_m": rng.gumbel(3e-4, 2e-5, 400)})
    table = reliability.limit_table(runs)
    assert table.limit.tolist() == ["x"] and table.n.iloc[0] == 400
    by = reliability.limit_table(runs, by="speed_kmh")
    assert by.set_index("speed_kmh").k[300.0] > by.set_index("speed_kmh").k[200.0]
    lhs = reliability.limit_table(runs, design="lhs")
    assert "not valid" in lhs.interval_note.iloc[0]
    peaks = reliability.peak_table(runs)
    assert peaks.quantity.tolist() == ["defl_A_max_m"]
    assert peaks.return_100.iloc[0] > peaks.p95.iloc[0]
    assert len(reliability.peak_table(runs, by="speed_kmh")) == 2


def test_quantity_threshold_table():
    rng = np.random.default_rng(3)
    runs = pd.DataFrame({"defl_A_max_m": rng.gumbel(3e-4, 2e-5, 2000),
                         "track0_sigma_d1_m": 4e-4})
    thr = 3.6e-4
    p_true = scipy.stats.gumbel_r.sf(thr, 3e-4, 2e-5)
    q = reliability.quantity_table(runs, {"defl_A_max_m": thr})
    assert q.p_low.iloc[0] <= p_true <= q.p_high.iloc[0]
    assert q.p_fitted.iloc[0] == pytest.approx(p_true, rel=0.3)
    with pytest.raises(ValueError, match="not a column"):
        reliability.quantity_table(runs, {"defl_Z_max_m": 1.0})


def test_pooling_a_case_without_exceedance_warns_nothing():
    """A case with k = 0 has cov = inf; pooling it beside another must not compute inf * 0."""
    import warnings

    rng = np.random.default_rng(4)
    runs = two_speed_runs(rng, n=100)
    runs.loc[runs.speed_kmh == 200.0, "limit_x_utilisation"] = 0.1      # none above 1
    runs.loc[runs.index[-3:], "limit_x_utilisation"] = 1.5                # three at 300 km/h
    table = reliability.case_table(runs, ["model", "speed_kmh", "dx_m"],
                                   {"limit_x_utilisation": 1.0})
    assert set(table.kind) == {"probability"}
    assert np.isinf(table["cov"].to_numpy(dtype=float)).any()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        pooled = reliability.pool(table, {"speed_kmh": {200: 0.5, 300: 0.5}})
    k300 = int(table.k[table.speed_kmh == 300.0].iloc[0])
    assert pooled.p.iloc[0] == pytest.approx(0.5 * k300 / 100, rel=1e-12)
    p300 = k300 / 100
    assert pooled["cov"].iloc[0] == pytest.approx(
        math.sqrt(0.25 * p300 * (1 - p300) / 100) / pooled.p.iloc[0], rel=1e-12)
