"""Reliability statistics against synthetic models with known answers."""

import math

import numpy as np
import pandas as pd
import pytest
import scipy.stats

from vbi_mc import reliability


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


def test_limit_and_peak_tables():
    rng = np.random.default_rng(1)
    runs = pd.DataFrame({"speed_kmh": np.repeat([200.0, 300.0], 200),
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


def test_quantity_threshold_table():
    rng = np.random.default_rng(3)
    runs = pd.DataFrame({"defl_A_max_m": rng.gumbel(3e-4, 2e-5, 2000)})
    thr = 3.6e-4
    p_true = scipy.stats.gumbel_r.sf(thr, 3e-4, 2e-5)
    q = reliability.quantity_table(runs, {"defl_A_max_m": thr})
    assert q.p_low.iloc[0] <= p_true <= q.p_high.iloc[0]
    assert q.p_fitted.iloc[0] == pytest.approx(p_true, rel=0.3)
    with pytest.raises(ValueError, match="not a column"):
        reliability.quantity_table(runs, {"defl_Z_max_m": 1.0})
