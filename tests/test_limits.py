"""Code limits: kernels, limit data and their evaluation."""

import math

import closed_forms
import numpy as np
import pytest

import vbi_mc as vm
from vbi_mc.assess import limits


def test_lowpass_removes_50_hz_and_keeps_5_hz():
    dt = 1e-3
    t = np.arange(0, 4.0, dt)
    slow = np.sin(2 * math.pi * 5 * t)
    fast = 0.8 * np.sin(2 * math.pi * 50 * t)
    out = limits.lowpass(slow + fast, dt, 30.0)
    core = slice(500, -500)   # away from the ends of the record
    assert np.max(np.abs(out[core] - slow[core])) < 0.02
    assert np.std(limits.lowpass(fast, dt, 30.0)[core]) < 0.02 * np.std(fast)


@pytest.mark.parametrize("block", [limits._BLOCK, 3, 64])
def test_the_compiled_filter_is_scipys_sosfiltfilt_to_the_last_bit(block, monkeypatch):
    """Every column filtered alone by scipy.signal.sosfiltfilt, also where the columns have
    lengths of their own (the rest of a column holds its last value), for blocks of columns
    that do and do not divide the batch."""
    import scipy.signal

    monkeypatch.setattr(limits, "_BLOCK", block)
    rng = np.random.default_rng(7)
    x = rng.standard_normal((1500, 37)).cumsum(axis=0)
    lengths = rng.integers(200, 1501, size=37)
    lengths[:3] = (1500, 55, 28)            # the whole record, near and at the padding's limit
    for order, cutoff in ((8, 48.0), (4, 30.0)):
        sos = scipy.signal.butter(order, cutoff / 500.0, output="sos")
        out = limits.lowpass(x, 1e-3, cutoff, order)
        np.testing.assert_array_equal(out, scipy.signal.sosfiltfilt(sos, x, axis=0))
        cut = limits.lowpass(x, 1e-3, cutoff, order, lengths=lengths)
        for b, n in enumerate(lengths):
            np.testing.assert_array_equal(cut[:n, b], scipy.signal.sosfiltfilt(sos, x[:n, b]))
            assert np.all(cut[n:, b] == cut[n - 1, b])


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


# ----------------------------------------------------------------------------- along the track


def eccentric_span():
    """20 m simply supported span, EI = 3e10·0.02 = 6e8 N·m², GJ = 1.25e10·0.018 = 2.25e8 N·m²,
    one track at e = 2.5 m, elements of 1 m (stations 0.4..0.6 of the span fall on nodes)."""
    sec = vm.Section(area=1.0, inertia=0.02, torsion_constant=0.018)
    return vm.Bridge.uniform(20.0, sec, 3.0e10, 0.2, 2500.0, elements_per_span=20,
                             tracks=(2.5,), points={"M": 10.0})


def test_l600_along_an_eccentric_track_fails_where_the_centroid_passes():
    """One 100 kN axle crossing quasi-statically. At mid-span:
    centroid v = P·L³/(48EI) = 1e5·8000/(48·6e8) = 0.0277778 m, v/L = 1.38889e-3, i.e.
    0.8333 of L/600 (passes); under the track the torsion adds e·φ = P·e²·L/(4GJ) =
    1e5·6.25·20/(4·2.25e8) = 0.0138889 m: (v + e·φ)/L = 0.0416667/20 = 2.08333e-3, 1.25 of
    L/600 (fails)."""
    bridge = eccentric_span()
    axle = vm.trains.moving_forces(1e5, [0.0])
    res = vm.simulate(bridge, vm.Passage(axle, 100.0), model="static")
    m = limits.measure(res)
    assert m["deflection_ratio"]["span 1"] == pytest.approx(1.38889e-3, rel=1e-4)
    assert m["deflection_ratio_track"]["span 1 track 0"] == pytest.approx(2.08333e-3, rel=1e-4)
    table = limits.check(res)
    l600 = table[table.clause == "A2.4.4.2.3"].iloc[0]
    assert l600.location == "span 1 track 0" and l600.quantity == "deflection_ratio_track"
    assert l600.utilisation == pytest.approx(1.25, rel=1e-4) and not l600["pass"]
    assert m["deflection_ratio"]["span 1"] * 600 < 1.0          # the centroid would pass


def test_total_twist_adds_the_design_twist():
    bridge = eccentric_span()
    axle = vm.trains.moving_forces(1e5, [0.0])
    res = vm.simulate(bridge, vm.Passage(axle, 100.0), model="static")
    plain = limits.measure(res, ("deck_twist", "total_twist"))
    assert plain["total_twist"] == plain["deck_twist"]              # default design twist 0
    m = limits.measure(res, ("deck_twist", "total_twist"), design_twist=4e-3)
    for loc, deck in m["deck_twist"].items():
        assert m["total_twist"][loc] == pytest.approx(deck + 4e-3, rel=1e-12)
    rows = limits.check({"total_twist": {"w": np.array([6e-3, 8e-3])}})
    total = rows[rows.quantity == "total_twist"].iloc[0]
    np.testing.assert_allclose(total.utilisation, [0.8, 8 / 7.5])
    np.testing.assert_array_equal(total["pass"], [True, False])
    assert total.clause == "A2.4.4.2.2(3)" and total.limit == 7.5e-3
    with pytest.raises(ValueError, match="design_twist"):
        limits.measure(res, ("total_twist",), design_twist=-1e-3)


@pytest.mark.parametrize("speed", [-10.0, float("nan")])
def test_speeds_are_checked(speed):
    lim = next(x for x in limits.DEFAULT_LIMITS if x.quantity == "deck_twist")
    with pytest.raises(ValueError, match="speed_kmh"):
        lim.value_at(speed)
    with pytest.raises(ValueError, match="speed_kmh"):
        limits.check({"deck_twist": {"A": np.array([1e-3, 1e-3])}},
                     speed_kmh=np.array([100.0, speed]))


def test_limit_inputs_are_checked():
    with pytest.raises(ValueError, match="positive"):
        limits.Limit("X", "1", "deck_twist", -1.0, "m", "", "")
    with pytest.raises(ValueError, match="increase"):
        limits.Limit("X", "1", "deck_twist", ((200.0, 3e-3), (120.0, 4.5e-3)), "m", "", "")
    with pytest.raises(ValueError, match="quantities"):
        limits.measure(None, ("sway",))
    with pytest.raises(ValueError, match="stations"):
        limits.track_stations(eccentric_span(), (0.5, 1.2))


def _sine_peak_after_deck_filter(f, f_max, dt=2.5e-4, duration=4.0):
    t = np.arange(0.0, duration, dt)
    out = limits.deck_filter(np.sin(2 * np.pi * f * t), dt, f_max)
    middle = slice(len(t) // 4, 3 * len(t) // 4)   # away from the filter's end transients
    return np.abs(out[middle]).max()


@pytest.mark.parametrize("f_max", [30.0, 53.6, 120.0])
def test_deck_filter_is_flat_to_f_max_and_cuts_twice_f_max(f_max):
    assert _sine_peak_after_deck_filter(f_max, f_max) >= 0.99
    assert _sine_peak_after_deck_filter(0.3 * f_max, f_max) >= 0.999
    assert 20 * math.log10(_sine_peak_after_deck_filter(2 * f_max, f_max)) <= -20.0
    assert limits.deck_filter_gain(f_max, f_max) >= 0.99
    assert limits.deck_filter_gain(2 * f_max, f_max) <= 0.1


def test_hslm_envelope_of_a_simply_supported_span_equals_the_modal_sum_to_f3():
    span, e, rho, zeta = 25.0, 3.5e10, 2500.0, 0.01
    # torsionally stiff (f_torsion = 2 f_1,3), so that f₃ is the third bending mode, 9 f₁
    sec = vm.Section(area=5.0, inertia=2.0, torsion_constant=16.0, polar_inertia=4.0)
    bridge = vm.Bridge.uniform(span, sec, e, 0.2, rho, damping_ratio=zeta, elements_per_span=40,
                               damping_model="modal")
    f_max = limits.acceleration_cutoff(bridge)
    f = bridge.frequencies(3)
    assert f_max == pytest.approx(f[2]) == pytest.approx(9 * f[0], rel=0.01)
    ei, m = e * sec.inertia, rho * sec.area
    # Below every HSLM-A train's first resonance (v = f1 d, 386-578 km/h here), where the third
    # mode's share of the peak is largest.
    for v_kmh in (160.0, 240.0):
        v = v_kmh / 3.6
        product, modal = [], []
        for name in vm.trains.HSLM:
            train = vm.trains.hslm(name)
            res = vm.simulate(bridge, vm.Passage(train, v_kmh), model="moving_force", dt=5e-4,
                              modes="all")
            dt = res.t[1] - res.t[0]
            product.append(np.abs(limits.deck_filter(res.acceleration("S1"), dt, f_max)).max())
            modal.append(closed_forms.modal_midspan_acceleration(train, v, span, m, ei, zeta,
                                                                 (1, 3), 1e-4))
        assert max(product) == pytest.approx(max(modal), rel=0.01), v_kmh
