"""Vertical track irregularities (paper Section 3.2).

`TrackProfile` holds a batch of rail profiles r(x) of one track, sampled on a uniform grid with
their first three derivatives, and evaluates r, r′, r″ at any x by cubic Hermite interpolation
(r from r and r′, r′ from r′ and r″, r″ from r″ and r‴), so the three are consistent to the
interpolation error, O(h⁴) for h = 0.05 m.
"""

from __future__ import annotations

import numpy as np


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

    @property
    def batch(self):
        return self.samples.shape[2]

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
        """A sub-batch (slice or index array), sharing the grid."""
        if isinstance(index, (int, np.integer)):
            index = [int(index)]
        return TrackProfile(self.x0, self.dx, self.samples[:, :, index])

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
