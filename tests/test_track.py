"""Track irregularity: PSD families, spectral generation and its statistics."""

import math
import types

import numpy as np
import pytest
import scipy.integrate
import scipy.stats

import vbi_mc as vm
from vbi_mc import seeds as seed_rule
from vbi_mc.excitation import psd, track

BAND = (1.0, 80.0)
OMEGA = (2 * math.pi / BAND[1], 2 * math.pi / BAND[0])


def test_sncf_closed_form_variance_is_the_integral_of_the_density():
    s = psd.SNCF(A=2e-6, B=0.36)
    quad, _ = scipy.integrate.quad(s, *OMEGA, epsrel=1e-12)
    assert s.variance(*OMEGA) == pytest.approx(quad, rel=1e-10)
    # whole band: A·B/2 = 3.6e-7 m² (σ = 0.600 mm)
    assert s.variance(0.0, np.inf) == pytest.approx(3.6e-7, rel=1e-12)
    # standards.md: σ over 1-80 m is 0.491 mm
    assert math.sqrt(s.variance(*OMEGA)) == pytest.approx(0.491e-3, abs=0.5e-6)


def test_fra_density_is_converted_from_cycles_per_metre():
    fra = psd.FRA(track_class=4)
    # the same variance integrated in cycles/m with the standard's own formula
    a, w1, w2 = 2.75e-8, 0.0233, 0.131

    def s_n(n):
        return a * w2**2 * (n * n + w1**2) / (n**4 * (n * n + w2**2))

    ref, _ = scipy.integrate.quad(s_n, 1 / BAND[1], 1 / BAND[0], epsrel=1e-12)
    assert fra.variance(*OMEGA) == pytest.approx(ref, rel=1e-9)
    # better classes are smoother
    sig = [psd.FRA(track_class=c).variance(*OMEGA) for c in range(1, 7)]
    assert all(x > y for x, y in zip(sig, sig[1:], strict=False))


def test_german_density_values():
    low, high = psd.German("low"), psd.German("high")
    w = 0.5
    expected = 4.032e-7 * 0.8246**2 / ((w * w + 0.0206**2) * (w * w + 0.8246**2))
    assert low(w) == pytest.approx(expected, rel=1e-14)
    assert high(w) / low(w) == pytest.approx(1.080e-6 / 4.032e-7, rel=1e-14)


def test_tabulated_psd_interpolates_log_log():
    w = np.geomspace(0.05, 8.0, 30)
    sncf = psd.SNCF()
    tab = psd.Tabulated(w, sncf(w))
    np.testing.assert_allclose(tab(w), sncf(w), rtol=1e-12)
    # a power law is reproduced exactly between the nodes
    law = psd.Tabulated([0.1, 10.0], [1e-4, 1e-10])
    assert law(1.0) == pytest.approx(1e-7, rel=1e-12)
    with pytest.raises(ValueError, match="table covers"):
        tab(20.0)
    assert psd.make("fra", track_class=5).track_class == 5
    with pytest.raises(ValueError, match="unknown"):
        psd.make("japanese")


def ensemble(spectrum_psd, n, seed, x_range=(0.0, 600.0), **kw):
    return track.generate(spectrum_psd, x_range, n=n, seed=seed, **kw)


def test_ensemble_variance_matches_sncf_closed_form():
    # (a): 200 realisations of 600 m; pooled over positions, the sampling error of the variance
    # is well under 1 %, and the midpoint rule of 1024 terms differs from the integral by 5e-5.
    prof = ensemble(psd.SNCF(), 200, seed=11)
    r = prof.samples[0]
    closed = psd.SNCF().variance(*OMEGA)
    assert r.var() == pytest.approx(closed, rel=0.02)


@pytest.mark.parametrize("family", [psd.German("low"), psd.German("high"), psd.FRA(1),
                                    psd.FRA(6)])
def test_ensemble_variance_matches_quadrature(family):
    prof = ensemble(family, 200, seed=5)
    quad, _ = scipy.integrate.quad(family, *OMEGA, epsrel=1e-10, limit=400)
    assert prof.samples[0].var() == pytest.approx(quad, rel=0.02)


def test_welch_estimate_follows_the_target():
    # (b): 20 profiles of 8 km from 8192 terms; Welch segments of 16384 samples (0.0077 rad/m
    # bins, about ten spectral lines each) averaged over 19 segments and 20 profiles give a
    # scatter of about 2-3 % per bin (measured: 2.3 %): every bin inside the generated range (two
    # bins kept from each edge) within ±15 %, six standard deviations, and the mean within ±3 %.
    target = psd.SNCF()
    prof = track.generate(target, (0.0, 8000.0), n=20, seed=3, n_terms=8192)
    ratios = []
    for i in range(prof.batch):
        w, s = track.welch_psd(prof, i, segment=16384)
        ratios.append(s)
    s = np.mean(ratios, axis=0)
    dw = w[1] - w[0]
    inside = (w > OMEGA[0] + 2 * dw) & (w < OMEGA[1] - 2 * dw)
    ratio = s[inside] / target(w[inside])
    assert np.all(np.abs(ratio - 1) < 0.15)
    assert abs(ratio.mean() - 1) < 0.03


def test_derivatives_are_consistent_with_finite_differences():
    # (c) at arbitrary x (off the grid): central differences of the interpolated r and r′
    # against the interpolated r′ and r″. The Hermite interpolant of r has an O((Ωh)³) error in
    # its slope at the shortest wave (Ωh = 0.31 for 1 m at 0.05 m): about 1e-4 of max |r′| for
    # this spectrum (measured 7e-5 and 1e-4); the exact cosine sums agree to the finite-difference
    # error (1e-8).
    prof = ensemble(psd.SNCF(), 2, seed=8, x_range=(0.0, 100.0))
    rng = np.random.default_rng(0)
    x = rng.uniform(5.0, 95.0, 400)
    h = 1e-4
    r0, r1, r2 = prof.evaluate(x)
    rp, _, _ = prof.evaluate(x + h)
    rm, _, _ = prof.evaluate(x - h)
    _, r1p, _ = prof.evaluate(x + h)
    _, r1m, _ = prof.evaluate(x - h)
    assert np.max(np.abs((rp - rm) / (2 * h) - r1)) < 5e-4 * np.abs(r1).max()
    assert np.max(np.abs((r1p - r1m) / (2 * h) - r2)) < 5e-4 * np.abs(r2).max()
    e0p, e0m = prof.exact(x + h), prof.exact(x - h)
    e1 = prof.exact(x, 1)
    assert np.max(np.abs((e0p - e0m) / (2 * h) - e1)) < 1e-7 * np.abs(e1).max()
    np.testing.assert_allclose(r0.T, prof.exact(x), atol=1e-5 * np.abs(r0).max())


def test_seed_reproducibility_independence_and_zero_mean():
    # (d)
    a = ensemble(psd.SNCF(), 3, seed=42)
    b = ensemble(psd.SNCF(), 3, seed=42)
    np.testing.assert_array_equal(a.samples, b.samples)
    c = ensemble(psd.SNCF(), 3, seed=43)
    assert not np.allclose(a.samples[0], c.samples[0])
    # profile i depends only on its own seed, not on the batch it is drawn in
    seeds = np.random.SeedSequence(7).spawn(5)
    whole = track.generate(psd.SNCF(), (0.0, 300.0), seeds=seeds)
    part = track.generate(psd.SNCF(), (0.0, 300.0), seeds=seeds[3:4])
    np.testing.assert_array_equal(whole.samples[:, :, 3], part.samples[:, :, 0])
    # two tracks: independent; ensemble mean zero
    t0, t1 = track.generate_tracks(psd.SNCF(), [(0.0, 300.0), (0.0, 300.0)], n=400, seed=1)
    x = t0.samples[0][::200]                      # 30 positions, 400 realisations
    y = t1.samples[0][::200]
    sigma = math.sqrt(psd.SNCF().variance(*OMEGA))
    rho = np.array([np.corrcoef(x[i], y[i])[0, 1] for i in range(x.shape[0])])
    assert np.all(np.abs(rho) < 0.25)            # 5 standard errors for n = 400
    assert abs(rho.mean()) < 0.05
    assert np.all(np.abs(x.mean(axis=1)) < 5 * sigma / math.sqrt(400))


def test_fft_path_equals_direct_sum():
    # (e)
    kw = dict(n=2, seed=9, x_range=(-30.0, 170.0))
    fft = ensemble(psd.SNCF(), **kw)
    direct = ensemble(psd.SNCF(), method="direct", **kw)
    for d in range(4):
        scale = np.abs(direct.samples[d]).max()
        assert np.max(np.abs(fft.samples[d] - direct.samples[d])) < 1e-10 * scale


def test_quality_index_is_the_band_standard_deviation():
    prof = ensemble(psd.SNCF(), 100, seed=4, x_range=(0.0, 900.0))
    q = track.quality_index(prof)
    lo, hi = (2 * math.pi / 25.0, 2 * math.pi / 3.0)
    expected = math.sqrt(psd.SNCF().variance(lo, hi))
    assert q.shape == (100,)
    assert np.sqrt(np.mean(q**2)) == pytest.approx(expected, rel=0.03)


@pytest.mark.parametrize("end", [900.0, 900.05])          # an even and an odd record
@pytest.mark.parametrize("band", [(3.0, 25.0), (0.01, 25.0)])    # the second keeps Nyquist
@pytest.mark.parametrize("white", [False, True])      # white noise: power up to Nyquist
def test_quality_index_equals_the_filtered_records_standard_deviation(end, band, white):
    prof = track.generate(psd.SNCF(), (0.0, end), n=5, seed=8)
    if white:
        noise = np.random.default_rng(1).standard_normal(prof.samples[0].shape)
        prof = types.SimpleNamespace(samples=noise[None], dx=prof.dx)
    r = prof.samples[0]
    n = r.shape[0]
    spec = np.fft.rfft(r - r.mean(axis=0), axis=0)
    freq = np.fft.rfftfreq(n, prof.dx)
    wavelength = 1.0 / np.where(freq > 0, freq, np.nan)
    spec[~((wavelength > band[0]) & (wavelength <= band[1]))] = 0.0   # NaN: the mean, out
    filtered = np.fft.irfft(spec, n=n, axis=0)
    assert track.quality_index(prof, band) == pytest.approx(filtered.std(axis=0), rel=1e-12)


def test_profile_longer_than_its_period_is_refused():
    with pytest.raises(ValueError, match="would repeat"):
        track.generate(psd.SNCF(), (0.0, 2000.0), n=1, seed=0)


def test_plot_profile(tmp_path):
    prof = ensemble(psd.SNCF(), 1, seed=2, x_range=(0.0, 800.0))
    fig = track.plot_profile(prof, psd.SNCF())
    path = tmp_path / "profile.png"
    fig.savefig(path)
    assert path.stat().st_size > 10_000


def test_batched_profiles_in_simulate_equal_one_at_a_time():
    bridge = vm.bridges.song_choi_3span()
    train = vm.trains.ktx(15)
    p = vm.Passage(train, 300.0)
    lo, hi = vm.solve.profile_range(bridge, p, duration=1.0)
    prof = track.generate(psd.SNCF(), (lo - 1, hi + 1), n=3, seed=12)
    batch = vm.simulate(bridge, p, model="3d", duration=1.0, profiles=[prof])
    assert batch.batch == 3
    for i in range(3):
        one = vm.simulate(bridge, p, model="3d", duration=1.0, profiles=[prof[i]])
        for get in (lambda r: r.deflection("A"), lambda r: r.contact_force,
                    lambda r: r.body_acceleration):
            full = get(batch)
            ref = get(one)
            np.testing.assert_allclose(full[..., i], ref, rtol=1e-9,
                                       atol=1e-9 * np.abs(ref).max())


# ----------------------------------------------------------------------------- Gaussian amplitudes


def test_gaussian_amplitudes_have_the_target_variance():
    # 400 profiles of 600 m on a 0.25 m grid, pooled over positions. With Gaussian amplitudes
    # each profile's mean square is itself random (a weighted sum of χ² terms): measured
    # spread 8 % per profile, so 0.4 % over 400, and the midpoint rule of 1024 terms differs
    # from the closed-form band integral by 5e-5. 2 % is five standard errors.
    prof = track.generate(psd.SNCF(), (0.0, 600.0), n=400, seed=21, dx=0.25,
                          representation="gaussian")
    closed = psd.SNCF().variance(*OMEGA)            # (A·B/2) band formula, not the code's sum
    assert prof.samples[0].var() == pytest.approx(closed, rel=0.02)
    # r′ has the variance ∫ Ω² S dΩ (quadrature of the density, independent of the generator)
    slope, _ = scipy.integrate.quad(lambda w: w * w * psd.SNCF()(w), *OMEGA, epsrel=1e-10)
    assert prof.samples[1].var() == pytest.approx(slope, rel=0.02)


def test_gaussian_amplitudes_give_gaussian_marginals():
    # Kolmogorov-Smirnov at three fixed points against N(0, σ²) with the closed-form band σ,
    # 2000 independent profiles. Power check: with one term, a random phase gives the bounded
    # arcsine law and the same test rejects it, while Gaussian amplitudes stay Gaussian.
    sigma = math.sqrt(psd.SNCF().variance(*OMEGA))
    kw = dict(n=2000, seed=5, dx=0.25, x_range=(0.0, 300.0))
    prof = track.generate(psd.SNCF(), representation="gaussian", **kw)
    for x in (0.0, 101.0, 257.5):
        j = int(round((x - prof.x0) / prof.dx))
        p = scipy.stats.kstest(prof.samples[0][j], "norm", args=(0.0, sigma)).pvalue
        assert p > 0.01
    few = dict(kw, n_terms=1, wavelengths=(20.0, 80.0), x_range=(0.0, 20.0))
    sigma1 = math.sqrt(track.Spectrum(psd.SNCF(), (20.0, 80.0), n_terms=1).variance)
    gauss = track.generate(psd.SNCF(), representation="gaussian", **few)
    phase = track.generate(psd.SNCF(), **few)
    j = 30
    assert scipy.stats.kstest(gauss.samples[0][j], "norm", args=(0.0, sigma1)).pvalue > 0.01
    assert scipy.stats.kstest(phase.samples[0][j], "norm", args=(0.0, sigma1)).pvalue < 1e-6


def test_explicit_normals_equal_the_seeded_gaussian_path():
    seeds = [seed_rule.profile(3, 7, s, 0) for s in range(4)]
    seeded = track.generate(psd.SNCF(), (-20.0, 200.0), seeds=seeds, representation="gaussian")
    n = track.DEFAULT_TERMS
    u = np.stack([np.random.default_rng(sd).standard_normal(2 * n) for sd in seeds])
    explicit = track.generate_from_normals(psd.SNCF(), (-20.0, 200.0), u)
    np.testing.assert_array_equal(explicit.samples, seeded.samples)
    # one profile depends only on its own u; the batch and the sub-batch agree
    one = track.generate_from_normals(psd.SNCF(), (-20.0, 200.0), u[2])
    np.testing.assert_array_equal(one.samples[:, :, 0], explicit.samples[:, :, 2])
    # the profile is the stated sum: a_k = σ_k u_k, b_k = σ_k u_{N+k}, σ_k = √(S ΔΩ), by an
    # independent direct summation of cosines and sines at a few points
    spec = track.Spectrum(psd.SNCF())
    x = np.array([-12.3, 0.0, 55.5, 199.0])
    sig = np.sqrt(psd.SNCF()(spec.omega) * spec.d_omega)
    ref = (sig * u[1, :n] * np.cos(np.outer(x, spec.omega))
           + sig * u[1, n:] * np.sin(np.outer(x, spec.omega))).sum(axis=1)
    np.testing.assert_allclose(explicit.exact(x)[1], ref, rtol=1e-10, atol=1e-15)
    got = explicit.evaluate(x)[0][:, 1]
    np.testing.assert_allclose(got, ref, atol=1e-6 * np.abs(ref).max())
    with pytest.raises(ValueError, match="shape"):
        track.generate_from_normals(psd.SNCF(), (0.0, 10.0), np.zeros((2, 7)))
    with pytest.raises(ValueError, match="representation"):
        track.generate(psd.SNCF(), (0.0, 10.0), representation="uniform")


def test_gaussian_fft_path_equals_direct_sum():
    kw = dict(n=2, seed=9, x_range=(-30.0, 170.0), representation="gaussian")
    fft = track.generate(psd.SNCF(), **kw)
    direct = track.generate(psd.SNCF(), method="direct", **kw)
    for d in range(4):
        scale = np.abs(direct.samples[d]).max()
        assert np.max(np.abs(fft.samples[d] - direct.samples[d])) < 1e-10 * scale
    sub = fft[1]
    np.testing.assert_array_equal(sub.coefficients[0], fft.coefficients[1])
