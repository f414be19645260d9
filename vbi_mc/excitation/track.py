"""Vertical track irregularities (paper Section 3.2): profiles and their generation.

Profiles are drawn from a one-sided PSD S(Ω) (`vbi_mc.excitation.psd`) by spectral representation
(Shinozuka): with N terms between Ω_l = 2π/λ_max and Ω_u = 2π/λ_min, ΔΩ = (Ω_u − Ω_l)/N,
Ω_k = Ω_l + (k − ½)ΔΩ and independent phases φ_k ~ U[0, 2π),

    r(x) = Σ_k √(2 S(Ω_k) ΔΩ) cos(Ω_k x + φ_k),

whose ensemble variance is Σ S(Ω_k) ΔΩ. The sum repeats with period 2π/ΔΩ; a profile must be
shorter. The FFT path evaluates the same sum, and its derivatives, on a grid of spacing
period/M (M a fast FFT length), which agrees with direct summation to round-off.

Gaussian amplitudes (``representation="gaussian"``) are the other classical form of the
spectral representation (Shinozuka & Deodatis 1991, Eq. 15 with random amplitudes):

    r(x) = Σ_k a_k cos(Ω_k x) + b_k sin(Ω_k x),   a_k = σ_k u_k,  b_k = σ_k u_{N+k},
    σ_k = √(S(Ω_k) ΔΩ),  u ~ N(0, I_{2N}),

with the same ensemble variance Σ S(Ω_k) ΔΩ, but exactly Gaussian at every x (random phases are
Gaussian only as N grows). The profile is then a linear function of a standard-normal vector u ∈
R^{2N}: `generate_from_normals` takes u explicitly, which is how subset simulation
(`vbi_mc.assess.reliability.subset`) drives the irregularity. In complex form r = Re Σ_k C_k e^{iΩ_k
x} with C_k = σ_k (u_k − i u_{N+k}), evaluated by the same FFT.

`TrackProfile` holds a batch of rail profiles of one track, sampled on a uniform grid with their
first three derivatives, and evaluates r, r′, r″ at any x by cubic Hermite interpolation (r from
r and r′, r′ from r′ and r″, r″ from r″ and r‴): the three stay consistent to the interpolation
error, about (Ωh)⁴/384 of each at wavenumber Ω.
"""

from __future__ import annotations

import math

import numba
import numpy as np
import scipy.fft

from vbi_mc import seeds as seed_rule
from vbi_mc.checks import positive
from vbi_mc.excitation.psd import PSD

DEFAULT_WAVELENGTHS = (1.0, 80.0)   # m: from rail-scale waves to beyond the 3-span girder
DEFAULT_TERMS = 1024                # as in the paper
DEFAULT_DX = 0.05                   # m
EN13848_D1 = (3.0, 25.0)            # m, wavelength band of the D1 standard deviation


def hermite_interpolate(x0, dx, values, slopes, x):
    """Cubic Hermite interpolation of gridded values with known slopes.

    Parameters
    ----------
    x0, dx : float
        First grid point and spacing, m.
    values, slopes : ndarray (n, B)
        f and f′ at the grid points.
    x : ndarray, any shape
        Positions inside the grid.

    Returns
    -------
    ndarray (*x.shape, B)
    """
    u = (np.asarray(x, dtype=float) - x0) / dx
    i = np.clip(np.floor(u).astype(np.intp), 0, values.shape[0] - 2)
    t = (u - i)[..., None]
    t2 = t * t
    t3 = t2 * t
    out = (2 * t3 - 3 * t2 + 1) * np.take(values, i, axis=0)
    out += ((t3 - 2 * t2 + t) * dx) * np.take(slopes, i, axis=0)
    out += (3 * t2 - 2 * t3) * np.take(values, i + 1, axis=0)
    out += ((t3 - t2) * dx) * np.take(slopes, i + 1, axis=0)
    return out


class TrackProfile:
    """A batch of rail profiles of one track on a uniform grid.

    Parameters
    ----------
    x0 : float
        Position of the first sample, m (track coordinate = bridge x).
    dx : float
        Grid spacing, m.
    samples : ndarray (4, n, B) or (4, n)
        r, r′, r″, r‴ at the grid points (m, -, 1/m, 1/m²) for B profiles. The batch axis is last
        so that interpolating many profiles at one position reads contiguous memory.
    """

    def __init__(self, x0, dx, samples):
        samples = np.asarray(samples, dtype=float)
        if samples.ndim == 2:
            samples = samples[:, :, None]
        if samples.ndim != 3 or samples.shape[0] != 4 or samples.shape[1] < 2:
            raise ValueError("samples must have shape (4, n, B) with n >= 2: r and its first "
                             "three derivatives")
        dx = float(dx)
        if not dx > 0:
            raise ValueError(f"dx must be positive (m), got {dx!r}")
        self.x0 = float(x0)
        self.dx = dx
        self.samples = samples

    spectrum = None   # the Spectrum and phases (or coefficients) that generated the profile
    phases = None
    coefficients = None

    @property
    def batch(self):
        return self.samples.shape[2]

    def exact(self, x, derivative=0):
        """r (or a derivative) at x by direct summation of the generating cosines: (B, len(x))."""
        if self.spectrum is None:
            raise ValueError("this profile was not generated from a spectrum")
        if self.coefficients is not None:
            return self.spectrum.direct_coefficients(x, self.coefficients, derivative)
        return self.spectrum.direct(x, self.phases, derivative)

    @property
    def n_points(self):
        return self.samples.shape[1]

    @property
    def x(self):
        return self.x0 + self.dx * np.arange(self.n_points)

    @property
    def x_range(self):
        return self.x0, self.x0 + self.dx * (self.n_points - 1)

    def __getitem__(self, index):
        """A sub-batch (slice or index array), sharing the grid; its samples are a C-contiguous
        copy, the layout the solver reads (a strided view would be copied in every solve)."""
        if isinstance(index, (int, np.integer)):
            index = [int(index)]
        sub = TrackProfile(self.x0, self.dx, np.ascontiguousarray(self.samples[:, :, index]))
        if self.spectrum is not None:
            sub.spectrum = self.spectrum
            if self.coefficients is not None:
                sub.coefficients = self.coefficients[index]
            else:
                sub.phases = self.phases[index]
        return sub

    def check_covers(self, lo, hi):
        a, b = self.x_range
        if lo < a - 1e-9 or hi > b + 1e-9:
            raise ValueError(f"profile needed at x = {lo:.3f}..{hi:.3f} m but it covers only "
                             f"{a:.3f}..{b:.3f} m: generate a longer profile")

    def evaluate(self, x):
        """r, r′ and r″ at positions x.

        Parameters
        ----------
        x : array_like, any shape
            Positions in m inside `x_range`.

        Returns
        -------
        ndarray (3, *x.shape, B)
        """
        x = np.asarray(x, dtype=float)
        if x.size:
            self.check_covers(x.min(), x.max())
        s = self.samples
        return np.stack([hermite_interpolate(self.x0, self.dx, s[d], s[d + 1], x)
                         for d in range(3)])

    @classmethod
    def from_harmonics(cls, amplitudes, wavenumbers, phases, x_range, dx=0.05):
        """Profiles r(x) = Σ_k a_k cos(Ω_k x + φ_k), sampled by direct summation.

        Parameters
        ----------
        amplitudes : array_like (K,) or (B, K)
            a_k in m.
        wavenumbers : array_like (K,)
            Ω_k in rad/m.
        phases : array_like (K,) or (B, K)
            φ_k in rad.
        x_range : (float, float)
            Span of the grid in m.
        dx : float
            Grid spacing in m.
        """
        omega = np.atleast_1d(np.asarray(wavenumbers, dtype=float))
        amp = np.atleast_2d(np.asarray(amplitudes, dtype=float))
        phase = np.atleast_2d(np.asarray(phases, dtype=float))
        amp, phase = np.broadcast_arrays(amp, phase)
        lo, hi = (float(v) for v in x_range)
        n = int(np.ceil((hi - lo) / dx)) + 1
        x = lo + dx * np.arange(n)
        samples = np.zeros((4, n, amp.shape[0]))
        for k, w in enumerate(omega):  # one harmonic at a time keeps memory at O(n·B)
            arg = x[:, None] * w + phase[None, :, k]
            c, s = np.cos(arg), np.sin(arg)
            a = amp[None, :, k]
            samples[0] += a * c
            samples[1] -= a * w * s
            samples[2] -= a * w * w * c
            samples[3] += a * w**3 * s
        return cls(lo, dx, samples)

    @classmethod
    def flat(cls, x_range, batch=1):
        """A perfectly smooth track (r = 0) over ``x_range``."""
        lo, hi = (float(v) for v in x_range)
        return cls(lo, max(hi - lo, 1.0), np.zeros((4, 2, batch)))


# ----------------------------------------------------------------------------- generation


class Spectrum:
    """The discretised spectral representation of a PSD.

    Parameters
    ----------
    psd : PSD
    wavelengths : (float, float)
        Shortest and longest wavelength in m (default 1 m to 80 m).
    n_terms : int
        Number of cosine terms N (default 1024, as in the paper).

    Attributes
    ----------
    omega : ndarray (N,)
        Ω_k in rad/m.
    amplitude : ndarray (N,)
        √(2 S(Ω_k) ΔΩ) in m: the cosine amplitudes of the random-phase form.
    sigma : ndarray (N,)
        √(S(Ω_k) ΔΩ) in m: the standard deviation of a_k and b_k in the Gaussian form.
    d_omega : float
    period : float
        2π/ΔΩ in m: the length after which every profile repeats.
    """

    def __init__(self, psd, wavelengths=DEFAULT_WAVELENGTHS, n_terms=DEFAULT_TERMS):
        if not isinstance(psd, PSD):
            raise ValueError(f"psd must be a PSD (see vbi_mc.psd), got {type(psd).__name__}")
        lo_wl, hi_wl = (float(w) for w in wavelengths)
        if not (0 < lo_wl < hi_wl and math.isfinite(hi_wl)):
            raise ValueError(f"wavelengths = {wavelengths!r} must be (shortest, longest) with "
                             "0 < shortest < longest (m)")
        n = int(n_terms)
        if n < 1 or n != n_terms:
            raise ValueError(f"n_terms must be a positive integer, got {n_terms!r}")
        self.psd = psd
        self.wavelengths = (lo_wl, hi_wl)
        self.n_terms = n
        self.omega_lo = 2 * math.pi / hi_wl
        self.omega_hi = 2 * math.pi / lo_wl
        self.d_omega = (self.omega_hi - self.omega_lo) / n
        self.omega = self.omega_lo + (np.arange(n) + 0.5) * self.d_omega
        self.amplitude = np.sqrt(2.0 * psd(self.omega) * self.d_omega)
        self.sigma = np.sqrt(psd(self.omega) * self.d_omega)
        self.period = 2 * math.pi / self.d_omega

    @property
    def variance(self):
        """Ensemble variance of the generated process, Σ S(Ω_k)ΔΩ, m²."""
        return float(np.sum(self.amplitude**2) / 2)

    def phases(self, seeds):
        """Independent uniform phases (B, N), one `numpy.random.Generator` per seed."""
        return np.stack([np.random.default_rng(sd).uniform(0.0, 2 * math.pi, self.n_terms)
                         for sd in seeds])

    @property
    def n_normals(self):
        """Dimension 2N of the standard-normal space of the Gaussian form."""
        return 2 * self.n_terms

    def normals(self, seeds):
        """Independent standard normals (B, 2N), one `numpy.random.Generator` per seed.

        Row i is ``default_rng(seeds[i]).standard_normal(2N)``: u_k for the cosines first,
        then u_{N+k} for the sines.
        """
        return np.stack([np.random.default_rng(sd).standard_normal(self.n_normals)
                         for sd in seeds])

    def coefficients(self, u):
        """Complex coefficients C_k = σ_k (u_k − i u_{N+k}) (B, N) of standard normals u.

        Parameters
        ----------
        u : array_like (B, 2N) or (2N,)
            Standard-normal vectors.
        """
        u = np.atleast_2d(np.asarray(u, dtype=float))
        if u.ndim != 2 or u.shape[1] != self.n_normals:
            raise ValueError(f"u must have shape (B, {self.n_normals}) (2 × n_terms standard "
                             f"normals per profile), got {np.shape(u)}")
        if not np.all(np.isfinite(u)):
            raise ValueError("u must be finite")
        n = self.n_terms
        return self.sigma * (u[:, :n] - 1j * u[:, n:])

    def direct_coefficients(self, x, coefficients, derivative=0):
        """Re Σ_k C_k (iΩ_k)^d e^{iΩ_k x} by direct summation: (B, len(x))."""
        x = np.atleast_1d(np.asarray(x, dtype=float))
        c = np.atleast_2d(coefficients) * (1j * self.omega) ** derivative
        out = np.zeros((c.shape[0], x.size))
        for k in range(self.n_terms):
            out += (c[:, k:k + 1] * np.exp(1j * self.omega[k] * x[None, :])).real
        return out

    def direct(self, x, phases, derivative=0):
        """Σ_k a_k cos(Ω_k x + φ_k) (or its derivative) by direct summation: (B, len(x))."""
        x = np.atleast_1d(np.asarray(x, dtype=float))
        out = np.zeros((phases.shape[0], x.size))
        scale = self.amplitude * self.omega**derivative
        shift = derivative * math.pi / 2  # d/dx cos(θ) = cos(θ + π/2)
        for k in range(self.n_terms):
            out += scale[k] * np.cos(self.omega[k] * x[None, :] + phases[:, k:k + 1] + shift)
        return out

    def fft_grid(self, x_range, dx=DEFAULT_DX):
        """Grid (x0, h, n_points, M) for the FFT path over ``x_range`` with spacing h <= dx."""
        lo, hi = _pair(x_range, "x_range")
        dx = positive("dx", dx)
        length = hi - lo
        if not length > 0:
            raise ValueError(f"x_range = {x_range!r} must be (start, end) with end > start")
        if length >= self.period:
            raise ValueError(f"a profile of {length:.1f} m would repeat: the spectral "
                             f"representation's period is {self.period:.1f} m; raise n_terms or "
                             "the shortest wavelength")
        m = scipy.fft.next_fast_len(max(int(math.ceil(self.period / dx)), self.n_terms + 1))
        h = self.period / m
        if h > math.pi / self.omega_hi:
            raise ValueError(f"dx = {dx!r} m does not resolve the shortest wavelength "
                             f"{self.wavelengths[0]:g} m")
        n_points = int(math.ceil(length / h - 1e-9)) + 1
        return lo, h, n_points, m

    def fft(self, x0, h, n_points, m, phases, derivatives=(0, 1, 2, 3)):
        """The sum and its derivatives on the grid x0 + j·h: (len(derivatives), n_points, B).

        With Ω_k = θ₀ + kΔΩ and ΔΩ·h = 2π/M, Σ c_k e^{iΩ_k(x0 + jh)} = e^{iθ₀jh} Σ c_k
        e^{iΩ_k x0} e^{2πikj/M}: one inverse FFT per derivative.
        """
        def block_coefficients(b0, b1):
            return self.amplitude * np.exp(1j * (phases[b0:b1] + self.omega * x0))
        return self._fft(x0, h, n_points, m, phases.shape[0], block_coefficients, derivatives)

    def fft_coefficients(self, x0, h, n_points, m, coefficients, derivatives=(0, 1, 2, 3)):
        """As `fft`, for the complex coefficients C_k of the Gaussian form (B, N)."""
        def block_coefficients(b0, b1):
            return coefficients[b0:b1] * np.exp(1j * self.omega * x0)
        return self._fft(x0, h, n_points, m, coefficients.shape[0], block_coefficients,
                         derivatives)

    def _fft(self, x0, h, n_points, m, batch, block_coefficients, derivatives):
        arg = self.omega[0] * h * np.arange(n_points)
        w_re, w_im = np.cos(arg) * m, np.sin(arg) * m      # carrier, with the FFT's 1/M undone
        out = np.empty((len(derivatives), n_points, batch))
        # 16 rows of a spectrum of ~20,000 points are 5 MB, within a shared cache: 64 rows ran 20 %
        # slower (profiles of the default campaign), every row transformed alike either way
        block = 16
        # one spectrum buffer for all: the transform may overwrite it, so its tail is zeroed
        # again each time, which costs less than a fresh allocation's page faults
        buffer = np.empty((block, m), dtype=complex)
        for b0 in range(0, batch, block):
            c = block_coefficients(b0, b0 + block)   # (b, N), the e^{iΩ_k x0} shift included
            spec = buffer[:c.shape[0]]
            for i, d in enumerate(derivatives):
                spec[:, :self.n_terms] = c * (1j * self.omega) ** d
                spec[:, self.n_terms:] = 0.0
                z = scipy.fft.ifft(spec, axis=1, workers=1, overwrite_x=True)
                _carrier(z, w_re, w_im, out[i], b0)
        return out


@numba.njit(cache=True, nogil=True)
def _carrier(z, w_re, w_im, out, b0):
    """out[j, b0 + b] = Re(w_j·z[b, j]) for the rows j of out: the carrier applied and the block
    written in the profiles' layout in one pass (numpy took three temporaries and a transposed
    copy, a fifth of a profile's cost)."""
    for j in range(out.shape[0]):
        wr, wi = w_re[j], w_im[j]
        for b in range(z.shape[0]):
            v = z[b, j]
            out[j, b0 + b] = v.real * wr - v.imag * wi


def _pair(values, name):
    """Two finite numbers from a pair, or a ValueError naming the argument."""
    try:
        a, b = (float(v) for v in values)
    except (TypeError, ValueError):
        raise ValueError(f"{name} = {values!r} must be a pair of numbers") from None
    if not (math.isfinite(a) and math.isfinite(b)):
        raise ValueError(f"{name} = {values!r} must be finite")
    return a, b


def _count(value, name):
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"{name} = {value!r} must be a positive integer")
    return int(value)


def _seeds(seed, n):
    if isinstance(seed, np.random.Generator):
        return list(seed.spawn(n))
    return list(seed_rule.sequence(seed).spawn(n))


REPRESENTATIONS = ("random_phase", "gaussian")


def generate(psd, x_range, n=1, seed=None, seeds=None, wavelengths=DEFAULT_WAVELENGTHS,
             n_terms=DEFAULT_TERMS, dx=DEFAULT_DX, method="fft", representation="random_phase"):
    """Draw a batch of rail profiles of one track from a PSD (or a `Spectrum` built already).

    Parameters
    ----------
    psd : PSD
    x_range : (float, float)
        Track coordinates in m the profile must cover (see `vbi_mc.solve.profile_range`).
    n : int
        Number of profiles, when ``seeds`` is not given.
    seed : int, SeedSequence or Generator, optional
        Spawns one independent stream per profile.
    seeds : sequence, optional
        One seed (int or SeedSequence) per profile: profile i depends only on seeds[i], which is
        how a campaign keeps its results independent of batching.
    wavelengths, n_terms : see `Spectrum`.
    dx : float
        Largest grid spacing in m; the FFT path uses period/M <= dx.
    method : {"fft", "direct"}
        The FFT path, or direct summation of the cosines on the same grid (slow; a reference).
    representation : {"random_phase", "gaussian"}
        Random phases with fixed amplitudes (the default; N uniform draws per profile), or
        Gaussian amplitudes a_k, b_k (2N standard normals per profile, ``Spectrum.normals``;
        the same profile as `generate_from_normals` with those normals).

    Returns
    -------
    TrackProfile
        Batch of B profiles with their exact harmonics attached (`TrackProfile.exact`).
    """
    if representation not in REPRESENTATIONS:
        raise ValueError(f"representation = {representation!r} is unknown: allowed "
                         f"{', '.join(REPRESENTATIONS)}")
    spectrum = psd if isinstance(psd, Spectrum) else Spectrum(psd, wavelengths, n_terms)
    if seeds is None:
        seeds = _seeds(seed, _count(n, "n"))
    if representation == "gaussian":
        return _from_coefficients(spectrum, x_range, spectrum.coefficients(
            spectrum.normals(seeds)), dx, method)
    phases = spectrum.phases(seeds)
    x0, h, n_points, m = spectrum.fft_grid(x_range, dx)
    if method == "fft":
        samples = spectrum.fft(x0, h, n_points, m, phases)
    elif method == "direct":
        x = x0 + h * np.arange(n_points)
        samples = np.stack([spectrum.direct(x, phases, d).T for d in range(4)])
    else:
        raise ValueError(f"method = {method!r} is unknown: allowed 'fft', 'direct'")
    prof = TrackProfile(x0, h, samples)
    prof.spectrum, prof.phases = spectrum, phases
    return prof


def generate_from_normals(psd, x_range, u, wavelengths=DEFAULT_WAVELENGTHS,
                          n_terms=DEFAULT_TERMS, dx=DEFAULT_DX, method="fft"):
    """Profiles with Gaussian amplitudes from explicit standard-normal vectors.

    r(x) = Σ_k σ_k (u_k cos Ω_k x + u_{N+k} sin Ω_k x), σ_k = √(S(Ω_k) ΔΩ): a linear map of u,
    so that an algorithm working in standard-normal space (subset simulation) can move the
    irregularity.

    Parameters
    ----------
    psd : PSD or Spectrum
        A PSD (discretised with ``wavelengths`` and ``n_terms``) or an existing `Spectrum`.
    x_range : (float, float)
        Track coordinates in m the profiles must cover.
    u : array_like (B, 2N) or (2N,)
        Standard normals, cosines first (see `Spectrum.normals`).
    wavelengths, n_terms, dx, method : see `generate`.

    Returns
    -------
    TrackProfile
        B profiles; ``coefficients`` (B, N) holds C_k = σ_k (u_k − i u_{N+k}).
    """
    spectrum = psd if isinstance(psd, Spectrum) else Spectrum(psd, wavelengths, n_terms)
    return _from_coefficients(spectrum, x_range, spectrum.coefficients(u), dx, method)


def _from_coefficients(spectrum, x_range, coefficients, dx, method):
    x0, h, n_points, m = spectrum.fft_grid(x_range, dx)
    if method == "fft":
        samples = spectrum.fft_coefficients(x0, h, n_points, m, coefficients)
    elif method == "direct":
        x = x0 + h * np.arange(n_points)
        samples = np.stack([spectrum.direct_coefficients(x, coefficients, d).T
                            for d in range(4)])
    else:
        raise ValueError(f"method = {method!r} is unknown: allowed 'fft', 'direct'")
    prof = TrackProfile(x0, h, samples)
    prof.spectrum, prof.coefficients = spectrum, coefficients
    return prof


def generate_tracks(psd, x_ranges, n=1, seed=None, **kwargs):
    """Independent profile batches for several tracks (one spawned stream per track)."""
    streams = _seeds(seed, len(x_ranges))
    return [generate(psd, xr, n=n, seed=st, **kwargs) for xr, st in zip(x_ranges, streams,
                                                                        strict=True)]


# ----------------------------------------------------------------------------- quality, plots


def quality_index(profile, band=EN13848_D1):
    """Standard deviation (m) of each profile in a wavelength band (default EN 13848 D1, 3-25 m).

    The record is band-passed with an ideal filter in the Fourier domain (the wavelengths
    3 < λ <= 25 m kept, the mean removed with the zero frequency); returns shape (B,). The
    filtered record is not formed: by Parseval its variance is the band's share of the power of
    the record's discrete Fourier transform, which saves the inverse transform (half the cost;
    the record's length is rarely a fast FFT length).
    """
    lo, hi = _pair(band, "band")
    if not 0 < lo < hi:
        raise ValueError(f"band = {band!r} must be (shortest, longest) wavelengths with "
                         "0 < shortest < longest (m)")
    r = profile.samples[0]
    n = r.shape[0]
    spec = np.fft.rfft(r, axis=0)
    freq = np.fft.rfftfreq(n, profile.dx)               # cycles/m
    with np.errstate(divide="ignore"):
        wavelength = np.where(freq > 0, 1.0 / np.where(freq > 0, freq, 1.0), np.inf)
    keep = (wavelength > lo) & (wavelength <= hi)
    # each bin of a one-sided transform stands for two, but for the Nyquist bin of an even n
    weight = np.where(keep, 2.0, 0.0)
    if n % 2 == 0:
        weight[-1] = 0.5 * weight[-1]
    return np.sqrt(weight @ (spec.real**2 + spec.imag**2)) / n


def welch_psd(profile, index=0, segment=None):
    """Welch estimate of one profile's one-sided PSD: (Ω in rad/m, S in m²/(rad/m))."""
    r = profile.samples[0][:, index]
    nper = segment or min(r.size, 4096)
    import scipy.signal  # here, not with the module: a fifth of a campaign worker's start

    f, s = scipy.signal.welch(r, fs=1.0 / profile.dx, nperseg=nper, detrend="constant")
    return 2 * math.pi * f, s / (2 * math.pi)


def plot_profile(profile, psd=None, index=0, ax=None):
    """Plot one profile (mm against m) and its Welch PSD against the target (paper Fig. 6).

    Returns the matplotlib Figure.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    if ax is None:
        fig, ax = plt.subplots(1, 2, figsize=(10, 3.6))
    else:
        fig = ax[0].figure
    ax[0].plot(profile.x, profile.samples[0][:, index] * 1e3, lw=0.6)
    ax[0].set_xlabel("x (m)")
    ax[0].set_ylabel("irregularity r (mm)")
    ax[0].set_title("rail profile")
    w, s = welch_psd(profile, index)
    sel = w > 0
    ax[1].loglog(w[sel], s[sel], lw=0.8, label="Welch estimate")
    if psd is not None:
        spec = getattr(profile, "spectrum", None)
        lo, hi = (spec.omega_lo, spec.omega_hi) if spec is not None else (w[sel][0], w[-1])
        grid = np.geomspace(lo, hi, 200)
        ax[1].loglog(grid, psd(grid), "k--", lw=1.0, label=f"target {psd!r}")
        ax[1].set_xlim(lo / 1.5, hi * 1.5)
    ax[1].set_xlabel("spatial frequency Ω (rad/m)")
    ax[1].set_ylabel("S(Ω) (m²/(rad/m))")
    ax[1].legend(fontsize=8)
    ax[1].set_title("one-sided PSD")
    fig.tight_layout()
    return fig
