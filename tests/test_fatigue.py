"""Fatigue: rainflow counting, S-N curves and Miner damage, against written-out numbers."""

import math

import numpy as np
import pytest

from vbi_mc import fatigue

MPA = 1e6

# ASTM E1049-85 Fig. 6 series and its counts (standards.md §4)
ASTM_SERIES = [-2, 1, -3, 5, -1, 3, -4, 4, -2]
ASTM_CASES = [
    ("half", {3: 0.5, 4: 1.5, 6: 0.5, 8: 1.0, 9: 0.5}),    # §5.4.4
    ("repeat", {3: 1.0, 4: 1.0, 7: 1.0, 9: 1.0}),          # §5.4.5
]


@pytest.mark.parametrize(("residue", "expected"), ASTM_CASES)
def test_astm_fig6(residue, expected):
    assert fatigue.histogram(ASTM_SERIES, residue) == pytest.approx(expected)


def test_range_mean_matrix_holds_every_cycle():
    mat = fatigue.range_mean_matrix(ASTM_SERIES, [0, 5, 10], [-2, 0, 2])
    assert mat.sum() == pytest.approx(0.5 + 1.5 + 0.5 + 1.0 + 0.5)
    assert mat.shape == (2, 2)
    with pytest.raises(ValueError, match="residue"):
        fatigue.cycles(ASTM_SERIES, "drop")


def test_en1993_curve_defining_points():
    c = fatigue.curve("EN1993:71")
    assert c.endurance(71 * MPA) == pytest.approx(2.0e6, rel=1e-12)
    # Δσ_D = 0.737·Δσ_C at 5e6 cycles, Δσ_L = 0.405·Δσ_C at 1e8 (EN 1993-1-9 Fig. 7.1)
    assert c.knee_ranges[0] == pytest.approx(0.737 * 71 * MPA, rel=1e-3)
    assert c.endurance(0.737 * 71 * MPA) == pytest.approx(5.0e6, rel=2e-3)
    assert c.cutoff_range == pytest.approx(0.405 * 71 * MPA, rel=1e-3)
    assert c.endurance(28.0 * MPA) == math.inf
    assert c.damage([28.0 * MPA], [1e9]) == 0.0
    # slope 5 between the knee and the cut-off: 40 MPa → 5e6·(52.3132/40)^5 = 1.91306e7
    assert c.endurance(40 * MPA) == pytest.approx(1.91306e7, rel=1e-5)


def test_en1992_curve_defining_points():
    bars = fatigue.curve("straight and bent bars")     # N* = 1e6, k1 = 5, k2 = 9, 162.5 MPa
    assert bars.endurance(162.5 * MPA) == pytest.approx(1.0e6, rel=1e-12)
    assert bars.endurance(200 * MPA) == pytest.approx(354092.6, rel=1e-6)    # (162.5/200)^5
    assert bars.endurance(100 * MPA) == pytest.approx(7.90097e7, rel=1e-5)   # (162.5/100)^9
    assert bars.cutoff_range == 0.0 and bars.damage([1 * MPA]) > 0.0
    tendon = fatigue.curve("post-tensioning curved tendons in steel ducts")
    assert tendon.endurance(120 * MPA) == pytest.approx(1.0e6, rel=1e-12)
    assert tendon.endurance(60 * MPA) == pytest.approx(1.28e8, rel=1e-12)     # 2^7 · 1e6
    with pytest.raises(ValueError, match="categories are"):
        fatigue.curve("EN1993:72")
    with pytest.raises(ValueError, match="unknown"):
        fatigue.curve("stainless")


def test_two_level_block_miner_damage():
    # detail 71: 1000 cycles at 100 MPa, N = 2e6·(71/100)³ = 715,822 → 1.39700e-3;
    # 1e5 cycles at 40 MPa, N = 1.91306e7 → 5.22723e-3; D = 6.62422e-3
    c = fatigue.curve("EN1993:71")
    d = c.damage([100 * MPA, 40 * MPA], [1000, 1e5])
    assert d == pytest.approx(6.62422e-3, rel=1e-5)
    # with γ_Mf = 1.35 the ranges act as 135 and 54 MPa
    d135 = c.damage([100 * MPA, 40 * MPA], [1000, 1e5], partial_factors=(1.0, 1.35))
    assert d135 > 2 * d


@pytest.mark.parametrize("residue", ["half", "repeat"])
def test_constant_amplitude_sine_gives_n_over_N(residue):
    n, amp = 50, 60 * MPA
    t = np.linspace(0.0, n, 40 * n + 1)
    history = amp * np.cos(2 * math.pi * t) + 5 * MPA
    c = fatigue.curve("EN1993:71")
    expected = n / c.endurance(2 * amp)
    assert fatigue.passage_damage(history, c, residue) == pytest.approx(expected, rel=1e-9)


def test_equivalent_range_and_traffic_life():
    c = fatigue.curve("EN1993:71")
    ranges, counts = np.array([100, 60]) * MPA, np.array([1000, 5000])
    d = c.damage(ranges, counts)
    # referred to the 6000 cycles counted, the equivalent range lies on the slope-3 branch,
    # where the single-slope formula and the curve's inverse must agree
    eq = fatigue.equivalent_range(ranges, counts, slope=3, cycles=6000)
    assert eq > c.knee_ranges[0]
    assert c.equivalent_range(d, cycles=6000) == pytest.approx(eq, rel=1e-12)
    # 1e-8 per passage, 100 trains a day, 365 days: 3.65e-4 a year, 2740 years
    traffic = fatigue.Traffic({"KTX": 100}, design_life_years=100)
    assert traffic.annual_damage({"KTX": 1e-8}) == pytest.approx(3.65e-4)
    assert traffic.life_years({"KTX": 1e-8}) == pytest.approx(2739.726, rel=1e-6)
    assert traffic.life_damage({"KTX": 1e-8}) == pytest.approx(3.65e-2)
    with pytest.raises(ValueError, match="no damage per passage"):
        traffic.annual_damage({"HSLM": 1e-8})


def test_steel_stress_through_modular_ratio():
    np.testing.assert_allclose(fatigue.steel_stress([1e6, -2e6], 6.0), [6e6, -12e6])
    with pytest.raises(ValueError, match="modular_ratio"):
        fatigue.steel_stress([1.0], 0.0)
