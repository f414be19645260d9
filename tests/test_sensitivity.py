"""Sobol indices by a pick-freeze design (vbi_mc.assess.reliability.sensitivity): the Ishigami
function's closed-form indices, scipy's estimators on the same evaluations, the frame layout."""

import numpy as np
import pandas as pd
import pytest
import scipy.stats

from vbi_mc.assess.reliability import sensitivity as sa

A_ISHIGAMI, B_ISHIGAMI = 7.0, 0.1
NAMES = ("x1", "x2", "x3")
UNIFORM = {n: scipy.stats.uniform(-np.pi, 2 * np.pi) for n in NAMES}


def ishigami(x, a=A_ISHIGAMI, b=B_ISHIGAMI):
    """Ishigami & Homma (1990): sin x1 + a sin² x2 + b x3⁴ sin x1, x_i ~ U(-π, π)."""
    return np.sin(x[:, 0]) + a * np.sin(x[:, 1]) ** 2 + b * x[:, 2] ** 4 * np.sin(x[:, 0])


def ishigami_exact(a=A_ISHIGAMI, b=B_ISHIGAMI):
    """(S1, ST) from the closed-form partial variances (e.g. Sobol' & Levitan 1999; Saltelli
    et al. 2008, §4.9): V1 = (1 + b π⁴/5)²/2, V2 = a²/8, V3 = 0, V13 = 8 b² π⁸/225."""
    v1 = 0.5 * (1.0 + b * np.pi ** 4 / 5.0) ** 2
    v2 = a * a / 8.0
    v13 = 8.0 * b * b * np.pi ** 8 / 225.0
    var = v1 + v2 + v13
    # the total variance also from the moments: E[Y²] − E[Y]² of the three terms
    assert var == pytest.approx(a * a / 8 + b * np.pi ** 4 / 5 + b * b * np.pi ** 8 / 18 + 0.5)
    return np.array([v1, v2, 0.0]) / var, np.array([v1 + v13, v2, v13]) / var


@pytest.fixture(scope="module")
def ishigami_design():
    frame = sa.pick_freeze_sample(UNIFORM, 4096, seed=11)
    frame["y"] = ishigami(frame[list(NAMES)].to_numpy())
    return frame


def test_ishigami_indices_within_0_02_of_the_exact_ones(ishigami_design):
    table = sa.sobol_indices(ishigami_design, "y", n_boot=300, seed=3)
    s1, st = ishigami_exact()
    assert list(table.variable) == list(NAMES)
    # 0.02: the bound; Saltelli's S1 estimator of x3 (pure interaction) converges
    # slowest, ~0.012 at n = 4096
    np.testing.assert_allclose(table.S1, s1, atol=0.02)
    np.testing.assert_allclose(table.ST, st, atol=0.02)
    # the 95 % bootstrap intervals hold the exact values and are not degenerate
    assert np.all(table.S1_low <= s1) and np.all(s1 <= table.S1_high)
    assert np.all(table.ST_low <= st) and np.all(st <= table.ST_high)
    assert np.all(table.ST_high - table.ST_low > 0.005)
    assert table.attrs["n"] == 4096


def test_the_estimators_are_scipys_on_the_same_evaluations(ishigami_design):
    names, f_a, f_b, f_ab = sa.matrices(ishigami_design, "y")
    ref = scipy.stats.sobol_indices(func={"f_A": f_a[None], "f_B": f_b[None],
                                          "f_AB": f_ab[:, None, :]}, n=f_a.size)
    first, total, _ = sa.estimate(f_a, f_b, f_ab)
    np.testing.assert_allclose(first, np.ravel(ref.first_order), rtol=0, atol=1e-12)
    np.testing.assert_allclose(total, np.ravel(ref.total_order), rtol=0, atol=1e-12)


def test_the_design_is_pick_freeze():
    frame = sa.pick_freeze_sample(UNIFORM, 16, seed=2)
    assert len(frame) == 16 * (3 + 2)
    assert list(frame.columns) == ["matrix", "row", *NAMES]
    a = frame[frame.matrix == "A"].set_index("row")
    b = frame[frame.matrix == "B"].set_index("row")
    for name in NAMES:
        ab = frame[frame.matrix == f"AB:{name}"].set_index("row")
        # AB_i is A with its column i from B, every other column from A
        for other in NAMES:
            src = b if other == name else a
            np.testing.assert_array_equal(ab[other], src[other])
    assert np.all(np.abs(frame[list(NAMES)]) < np.pi)
    # the same seed, the same design; a larger n extends the same Sobol prefix
    pd.testing.assert_frame_equal(frame, sa.pick_freeze_sample(UNIFORM, 16, seed=2))
    longer = sa.pick_freeze_sample(UNIFORM, 32, seed=2)
    np.testing.assert_array_equal(longer[longer.matrix == "A"].iloc[:16][list(NAMES)],
                                  a[list(NAMES)])


def test_random_base_intervals_cover_an_additive_models_exact_indices():
    # Y = 2 x1 + x2 + 1000 with x1, x2 ~ N(0, 1): S1 = ST = (0.8, 0.2) exactly; the large mean
    # is centred away. Over 60 independent designs the 95 % percentile intervals must hold the
    # exact values about 95 % of the time: at least 50 of 60 (binomial P(< 50) ≈ 0.3 % at 0.95)
    dists = {"x1": scipy.stats.norm(), "x2": scipy.stats.norm()}
    exact = np.array([0.8, 0.2])
    covered = np.zeros(4)
    for seed in range(60):
        frame = sa.pick_freeze_sample(dists, 500, seed=seed, method="random")
        frame["y"] = 2 * frame.x1 + frame.x2 + 1e3
        t = sa.sobol_indices(frame, "y", n_boot=200, seed=seed)
        covered += np.r_[(t.S1_low <= exact) & (exact <= t.S1_high),
                         (t.ST_low <= exact) & (exact <= t.ST_high)]
    assert np.all(covered >= 50), covered


def test_indices_by_averages_repeats_and_states_the_noise_share():
    dists = {"x1": scipy.stats.norm(), "x2": scipy.stats.norm()}
    base = sa.pick_freeze_sample(dists, 512, seed=9)
    rng = np.random.default_rng(0)
    reps = pd.concat([base] * 4, ignore_index=True)
    sigma = 0.5
    reps["y"] = 2 * reps.x1 + reps.x2 + sigma * rng.standard_normal(len(reps))
    reps["case"] = "one"
    table = sa.indices_by(reps, "y", by=["case"], n_boot=100)
    assert set(table.repeats) == {4}
    # η = (σ²/4) / (Var g + σ²/4) = 0.0625 / 5.0625
    assert table.noise_share.iloc[0] == pytest.approx(0.0625 / 5.0625, rel=0.2)
    with pytest.raises(ValueError, match="more than one value"):
        sa.sobol_indices(reps, "y")


def test_an_incomplete_row_is_dropped_from_every_matrix():
    frame = sa.pick_freeze_sample(UNIFORM, 64, seed=1)
    frame["y"] = ishigami(frame[list(NAMES)].to_numpy())
    frame.loc[(frame.matrix == "AB:x2") & (frame.row == 5), "y"] = np.nan
    names, f_a, f_b, f_ab = sa.matrices(frame, "y")
    assert f_a.size == f_b.size == f_ab.shape[1] == 63
    with pytest.raises(ValueError, match="matrix 'B' is missing"):
        sa.matrices(frame[frame.matrix != "B"], "y")
