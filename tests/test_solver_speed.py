"""The fast solver path: modal truncation with the residual mode, batches, the compiled step.

Tolerances: the issue's 0.5 % on every peak quantity between the default path (modes up to
200 Hz with the residual mode) and the full modal solution at the same dt; 1e-9 relative
between a batch and one-at-a-time solves of a full recording (the compiled step does the same
arithmetic for every profile; what is left is the order of sums in the matrix products that turn
modal coordinates into outputs); none for a point recording, whose outputs the step computes.
"""

import numpy as np
import pytest

import vbi_mc as vm
from vbi_mc import solve, vector_width
from vbi_mc.assess import extract
from vbi_mc.campaign import convergence
from vbi_mc.excitation import psd, track
from vbi_mc.solve import kernel, modal
from vbi_mc.solve.integrators import rigid
from vbi_mc.solve.kernel import variants
from vbi_mc.solve.passage import Axles, time_grid

POINTS = ["A", "B", "C"]


@pytest.fixture(scope="module")
def ktx_batch():
    bridge = vm.bridges.song_choi_3span()
    passage = vm.Passage(vm.trains.ktx(18), 300.0)
    lo, hi = solve.profile_range(bridge, passage)
    prof = track.generate(psd.SNCF(), (lo - 1, hi + 1), n=16, seed=7)

    def table(**kw):
        res = vm.simulate(bridge, passage, dt=1e-3, profiles=[prof],
                          record=extract.channels_needed(bridge, POINTS), **kw)
        return extract.passage_table(res, POINTS)

    return dict(all=table(modes="all"), fast=table(),
                plain=table(static_correction=False))


def test_default_truncation_keeps_every_peak_within_half_a_percent(ktx_batch):
    ref = ktx_batch["all"]
    change = convergence.relative_change(ktx_batch["fast"], ref)
    # every kind of peak the campaigns record is among the columns
    for part in ("defl_", "torsion_", "stress_", "acc_", "deck_twist", "body_acc",
                 "contact_force_min", "unloading_ratio"):
        assert any(c.startswith(part) for c in change.index), part
    assert change.max() < 5e-3, change.sort_values().tail(5).to_dict()


def test_truncation_without_the_residual_mode_fails_the_tolerance(ktx_batch):
    ref = ktx_batch["all"]
    plain = convergence.relative_change(ktx_batch["plain"], ref)
    fast = convergence.relative_change(ktx_batch["fast"], ref)
    assert plain.max() > 5e-3          # dropping the modes plainly changes the stresses
    worst = plain.idxmax()
    assert worst.startswith(("stress_", "deck_twist", "twist_", "torsion_", "acc_"))
    assert fast[worst] < 5e-3


def _histories(res):
    return np.concatenate([res.deflection("A")[None], res.stress("B", "top")[None],
                           res.acceleration("C", 1)[None], res.torsion("A")[None]]), \
        res.contact_force


def _short_ktx_batch(n, seed):
    """KTX(15) at 300 km/h over the built-in bridge for 0.6 s after a 20 m approach, with n
    SNCF-type profiles: (bridge, passage, profiles, simulate keywords)."""
    bridge = vm.bridges.song_choi_3span()
    passage = vm.Passage(vm.trains.ktx(15), 300.0)
    lo, hi = solve.profile_range(bridge, passage, duration=0.6)
    prof = track.generate(psd.SNCF(), (lo - 1, hi + 1), n=n, seed=seed)
    return bridge, passage, prof, dict(duration=0.6, approach_length=20.0)


@pytest.mark.parametrize("n", [3, 48])
def test_a_batch_equals_one_at_a_time_solves(n):
    # 3 profiles run in one tile of 8 lanes, 48 in wide tiles (32 or 64 lanes) where that variant is
    # compiled (make test-slow; make test leaves it out, and 48 run in six tiles of 8)
    bridge, passage, prof, kw = _short_ktx_batch(n, seed=11)
    hist, force = _histories(vm.simulate(bridge, passage, profiles=[prof], **kw))
    for j in sorted({0, n // 2, n - 1}):
        h1, f1 = _histories(vm.simulate(bridge, passage, profiles=[prof[j]], **kw))
        for got, want in ((hist[..., j], h1), (force[..., j], f1)):
            scale = np.abs(want).max()
            np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9 * scale)


@pytest.mark.parametrize("n", [16, 48])
def test_a_point_recording_is_bit_identical_whatever_the_batch(n):
    # the channels are computed lane by lane inside the step: a profile's histories, extremes
    # and vehicle peaks are the same to the last bit in a batch of 3 (a tile of 8 lanes), of
    # 16 (two tiles of 8) and of 48 (wide tiles where compiled, else six of 8)
    bridge, passage, prof, kw = _short_ktx_batch(n, seed=5)

    def recorded(p):
        store = extract.channels_needed(bridge, POINTS)
        res = vm.simulate(bridge, passage, profiles=[p], record=store, **kw)
        veh = res._vehicle
        return [store.hist, store.high, store.low, veh["min_force_on_bridge"],
                veh["max_unloading_on_bridge"], veh["peak_body_acceleration"]]

    small, big = recorded(prof[:3]), recorded(prof)
    assert small[0].shape[1] > 0 and small[1].shape[0] > 0
    for a, b in zip(small, big, strict=True):
        np.testing.assert_array_equal(a, b[..., :3])


def _recorded(bridge, passage, prof, kw):
    store = extract.channels_needed(bridge, POINTS)
    res = vm.simulate(bridge, passage, profiles=[prof], record=store, **kw)
    return [store.hist, store.high, store.low, res._vehicle["peak_body_acceleration"]]


def test_a_batch_waits_in_8_lanes_for_its_wide_variant(monkeypatch):
    # a wide variant neither compiled nor cached is not compiled on the way (minutes): the
    # solve restarts in 8-lane tiles, with the results of a batch in 8-lane tiles anyway
    bridge, passage, prof, kw = _short_ktx_batch(48, seed=2)
    seen = []
    check = variants.check

    def spy(args, width):
        ok = check(args, width)
        seen.append((width, ok))
        return ok

    monkeypatch.setattr(variants, "check", spy)
    monkeypatch.setattr(variants, "ready", lambda args: False)
    with variants.allow_wide(False):
        narrow = _recorded(bridge, passage, prof, kw)
        assert seen == [(kernel.WIDE, False), (8, True)]
        seen.clear()
        small = _recorded(bridge, passage, prof[:3], kw)      # one tile of 8 lanes
        assert seen == [(8, True)]
    for a, b in zip(small, narrow, strict=True):
        np.testing.assert_array_equal(a, b[..., :3])
    with variants.allow_wide():
        assert variants.check(None, kernel.WIDE)   # allowed: compile on the way, not asked


@pytest.mark.slow
def test_wide_tiles_give_the_8_lane_results_to_the_last_bit(monkeypatch):
    # make test does not compile the wide step (minutes on 2 cores); here it is compiled
    # if missing and its point recording compared with the 8-lane one, bit for bit
    bridge, passage, prof, kw = _short_ktx_batch(48, seed=2)
    with variants.allow_wide():
        wide = _recorded(bridge, passage, prof, kw)
    monkeypatch.setattr(variants, "ready", lambda args: False)
    with variants.allow_wide(False):
        narrow = _recorded(bridge, passage, prof, kw)
    for a, b in zip(wide, narrow, strict=True):
        np.testing.assert_array_equal(a, b)
    bridge, passage, prof, kw = _short_ktx_batch(48, seed=11)
    with variants.allow_wide():
        hist, force = _histories(vm.simulate(bridge, passage, profiles=[prof], **kw))
    for j in (0, 47):
        h1, f1 = _histories(vm.simulate(bridge, passage, profiles=[prof[j]], **kw))
        for got, want in ((hist[..., j], h1), (force[..., j], f1)):
            np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9 * np.abs(want).max())


def test_point_recording_and_full_recording_agree_with_the_residual_mode():
    bridge = vm.bridges.song_choi_3span()
    passage = vm.Passage(vm.trains.hslm("A4"), 250.0)
    full = vm.simulate(bridge, passage, model="moving_force", duration=1.0)
    part = vm.simulate(bridge, passage, model="moving_force", duration=1.0,
                       record_points=["B"])
    assert full._store.residual is not None
    for get in (lambda r: r.stress("B"), lambda r: r.acceleration("B", 0),
                lambda r: r.torsion("B")):
        np.testing.assert_allclose(get(part), get(full), rtol=1e-10,
                                   atol=1e-12 * np.abs(get(full)).max())


def test_the_bridge_at_rest_before_the_first_axle_is_recorded_as_computed():
    # the step skips the channels while no load has reached the bridge (`at_rest`); a train
    # entering at 0.3 s gives 300 such steps (over two chunks), then the first loaded steps
    bridge = vm.bridges.song_choi_3span()
    passage = vm.Passage(vm.trains.hslm("A4"), 250.0, entry_time=0.3)
    axles = Axles(bridge, [passage], "moving_force")
    t = time_grid(bridge, [passage], 1e-3, 1.0, 0.0, 0.0)
    integ = rigid.RigidTrack(bridge, [passage], axles, t, "moving_force", None, 0.0,
                               modal.ModalBasis(bridge))
    assert integ.at_rest > 2 * rigid.CHUNK
    full = vm.simulate(bridge, passage, model="moving_force", duration=1.0)
    part = vm.simulate(bridge, passage, model="moving_force", duration=1.0,
                       record_points=["B"])
    first = integ.at_rest
    for get in (lambda r: r.stress("B"), lambda r: r.acceleration("B", 0),
                lambda r: r.deflection("B")):
        want, got = get(full), get(part)
        assert np.all(got[:first] == 0.0) and np.all(np.abs(want[:first]) < 1e-300)
        np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-12 * np.abs(want).max())
        steps = slice(first + 1, first + 4)          # the first loads, at their own scale
        assert np.all(want[steps] != 0.0)
        np.testing.assert_allclose(got[steps], want[steps], rtol=1e-9)


def test_mode_choice():
    bridge = vm.bridges.song_choi_3span()
    freq = bridge.frequencies()
    assert modal.ModalBasis(bridge).n == np.sum(freq <= modal.DEFAULT_CUTOFF_HZ)
    assert modal.ModalBasis(bridge, "all").n == freq.size
    assert not modal.ModalBasis(bridge, "all").residual
    basis = modal.ModalBasis(bridge, 50.0)
    assert basis.residual and basis.frequencies[-1] <= 50.0 < freq[basis.n]
    # the residual flexibility is what the kept modes miss of the static flexibility
    full = modal.ModalBasis(bridge, "all")
    np.testing.assert_allclose(full.flexibility, 0.0, atol=1e-9 * np.abs(
        bridge.flexibility).max())
    for bad, message in (("some", "modes = 'some'"), (-1.0, "cut-off frequency > 0"),
                         (True, "modes = True")):
        with pytest.raises(ValueError, match=message):
            modal.ModalBasis(bridge, bad)
    with pytest.raises(ValueError, match="n_modes"):
        modal.ModalBasis(bridge, n_modes=0)
    with pytest.raises(ValueError, match="not both"):
        vm.simulate(bridge, vm.Passage(vm.trains.ktx(15), 300.0), modes=100.0, n_modes=5,
                    duration=0.1)


def test_tile_width_and_lane_blocks():
    assert kernel.tile_width(1) == 8 and kernel.tile_width(16) == 8
    assert kernel.tile_width(64) == kernel.WIDE and kernel.tile_width(256) == kernel.WIDE
    assert kernel.WIDTHS == (8, kernel.WIDE) and kernel.WIDE in (32, 64)
    # 64 lanes where 512-bit vectors are asked for, 32 in 256-bit registers
    assert kernel.WIDE == (64 if vector_width.PREFERRED else 32)
    assert [len(kernel.like(w)) for w in (8, 32, 64)] == [1, 4, 8]      # halves of 8 lanes


def test_convergence_study_reports_every_peak_quantity():
    bridge = vm.bridges.song_choi_3span()
    passage = vm.Passage(vm.trains.ktx(15), 300.0)
    lo, hi = solve.profile_range(bridge, passage, duration=0.8, dt=1e-3)
    prof = track.generate(psd.SNCF(), (lo - 1, hi + 1), n=2, seed=5)
    result = convergence.study(bridge, passage, profiles=[prof], dts=(2e-3, 1e-3),
                               modes=(100.0,), duration=0.8, approach_length=20.0)
    assert list(result.settings.modes) == [100.0, "all", 100.0, "all"]
    assert result.change.iloc[-1].max() == 0.0               # the reference
    assert (result.change.iloc[:-1].max(axis=1) > 0).all()
    assert set(convergence.peak_columns(result.values)) == set(result.change.columns)
    text = convergence.format_study(result)
    assert "contact_force_min_N" in text and "1ms/all" in text and "largest" in text
