"""Code limits: kernels, limit data and their evaluation."""

import math

import numpy as np
import pytest

import vbi_mc as vm
from vbi_mc import limits


def test_lowpass_removes_50_hz_and_keeps_5_hz():
    dt = 1e-3
    t = np.arange(0, 4.0, dt)
    slow = np.sin(2 * math.pi * 5 * t)
    fast = 0.8 * np.sin(2 * math.pi * 50 * t)
    out = limits.lowpass(slow + fast, dt, 30.0)
    core = slice(500, -500)   # away from the ends of the record
    assert np.max(np.abs(out[core] - slow[core])) < 0.02
    assert np.std(limits.lowpass(fast, dt, 30.0)[core]) < 0.02 * np.std(fast)


def test_twist_of_a_pure_torsional_rotation_is_phi_times_gauge():
    phi = 2.0e-4
    assert limits.cross_level(phi) == pytest.approx(phi * 1.435, rel=1e-15)
    # from an untwisted section (a support) to a rotated one
    assert limits.twist(0.0, phi) == pytest.approx(phi * 1.435, rel=1e-15)
    assert limits.twist(phi, phi) == 0.0
    # the same from the rail deflections v ± (s/2)·φ of a deck deflecting and rotating
    bridge = vm.bridges.song_choi_3span()
    s = 1.435
    e = bridge.tracks[0]
    left = bridge.output_row("A", "deflection") + (e - s / 2) * bridge.output_row("A", "torsion")
    right = bridge.output_row("A", "deflection") + (e + s / 2) * bridge.output_row("A", "torsion")
    np.testing.assert_allclose(right - left, s * bridge.output_row("A", "torsion"), atol=1e-15)


def test_deck_twist_limit_by_speed_band():
    lim = next(x for x in limits.DEFAULT_LIMITS if x.quantity == "deck_twist")
    assert lim.value_at(100) == 4.5e-3
    assert lim.value_at(160) == 3.0e-3
    assert lim.value_at(300) == 1.5e-3
    with pytest.raises(ValueError, match="speed"):
        lim.value_at()


def test_paper_table4_limits():
    uic = [x for x in limits.DEFAULT_LIMITS if x.code == "UIC"]
    assert {x.quantity for x in uic} == {"deflection_ratio", "twist_uic"}
    ratio = next(x for x in uic if x.quantity == "deflection_ratio").value_at()
    assert ratio == pytest.approx(5.882e-4, rel=1e-3)           # paper: 5.882e-4
    shin = next(x for x in limits.DEFAULT_LIMITS if x.code == "Shinkansen").value_at()
    assert shin * 25.0 == pytest.approx(1.389e-2, rel=1e-3)     # paper: L/1800 = 1.389e-2 m


def test_check_arrays_gives_per_passage_utilisation():
    values = {"deflection_ratio": {"span 1": np.array([1e-4, 7e-4])},
              "deck_twist": {"A": np.array([1e-3, 2e-3])}}
    rows = limits.check(values, speed_kmh=np.array([250.0, 150.0]))
    uic = rows[(rows.code == "UIC") & (rows.quantity == "deflection_ratio")].iloc[0]
    np.testing.assert_allclose(uic.utilisation, [1e-4 * 1700, 7e-4 * 1700])
    np.testing.assert_array_equal(uic["pass"], [True, False])
    tw = rows[rows.quantity == "deck_twist"].iloc[0]
    np.testing.assert_allclose(tw.limit, [1.5e-3, 3.0e-3])
    np.testing.assert_array_equal(tw["pass"], [True, True])


def test_check_a_response():
    bridge = vm.bridges.song_choi_3span()
    res = vm.simulate(bridge, vm.Passage(vm.trains.ktx(15), 300.0), model="3d", duration=2.0)
    table = limits.check(res)
    assert set(table.code) == {"UIC", "Shinkansen", "EN 1990"}
    assert table["pass"].all()
    span1 = table[(table.code == "UIC") & (table.location == "span 1")].value.iloc[0]
    assert span1 == pytest.approx(np.abs(res.deflection("A")).max() / 25.0, rel=1e-12)
    assert len(limits.twist_windows(bridge)) == 6 + 3
    assert limits.acceleration_cutoff(bridge) == 30.0
    with pytest.raises(ValueError, match="quantity"):
        limits.Limit("X", "1", "shear", 1.0, "N", "", "")
