"""Vertical track irregularities (paper Section 3.2).

`TrackProfile` holds a batch of rail profiles r(x) of one track, sampled on a uniform grid with
their first three derivatives, and evaluates r, r′, r″ at any x by cubic Hermite interpolation
(r from r and r′, r′ from r′ and r″, r″ from r″ and r‴), so the three are consistent to the
interpolation error, O(h⁴) for h = 0.05 m.
"""

from __future__ import annotations

import numpy as np


class TrackProfile:
    """A batch of rail profiles of one track on a uniform grid.

    Parameters
    ----------
    x0 : float
        Position of the first sample, m (track coordinate = bridge x).
    dx : float
        Grid spacing, m.
    samples : ndarray (4, B, n) or (4, n)
        r, r′, r″, r‴ at the grid points (m, -, 1/m, 1/m²); B profiles of n samples.
    """

    def __init__(self, x0, dx, samples):
        samples = np.asarray(samples, dtype=float)
        if samples.ndim == 2:
            samples = samples[:, None, :]
        if samples.ndim != 3 or samples.shape[0] != 4 or samples.shape[2] < 2:
            raise ValueError("samples must have shape (4, B, n) with n >= 2: r and its first "
                             "three derivatives")
        dx = float(dx)
        if not dx > 0:
            raise ValueError(f"dx must be positive (m), got {dx!r}")
        self.x0 = float(x0)
        self.dx = dx
        self.samples = samples

    @property
    def batch(self):
        return self.samples.shape[1]

    @property
    def n_points(self):
        return self.samples.shape[2]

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
        return TrackProfile(self.x0, self.dx, self.samples[:, index, :])

    def evaluate(self, x):
        """r, r′ and r″ at positions x.

        Parameters
        ----------
        x : array_like, any shape
            Positions in m inside `x_range`.

        Returns
        -------
        ndarray (3, B, *x.shape)
        """
        x = np.asarray(x, dtype=float)
        lo, hi = self.x_range
        if x.size and (x.min() < lo - 1e-9 or x.max() > hi + 1e-9):
            raise ValueError(f"profile evaluated at x = {x.min():.3f}..{x.max():.3f} m but it "
                             f"covers only {lo:.3f}..{hi:.3f} m: generate a longer profile")
        u = (x - self.x0) / self.dx
        i = np.clip(np.floor(u).astype(np.intp), 0, self.n_points - 2)
        t = u - i
        t2, t3 = t * t, t * t * t
        h00 = 2 * t3 - 3 * t2 + 1
        h10 = (t3 - 2 * t2 + t) * self.dx
        h01 = 3 * t2 - 2 * t3
        h11 = (t3 - t2) * self.dx
        s = self.samples
        out = np.empty((3, self.batch) + x.shape)
        for d in range(3):
            f0, f1 = s[d][:, i], s[d][:, i + 1]
            g0, g1 = s[d + 1][:, i], s[d + 1][:, i + 1]
            out[d] = h00 * f0 + h10 * g0 + h01 * f1 + h11 * g1
        return out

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
        arg = x[None, None, :] * omega[None, :, None] + phase[:, :, None]  # (B, K, n)
        c, s = np.cos(arg), np.sin(arg)
        w = omega[None, :, None]
        a = amp[:, :, None]
        samples = np.stack([(a * c).sum(1), (-a * w * s).sum(1), (-a * w**2 * c).sum(1),
                            (a * w**3 * s).sum(1)])
        return cls(lo, dx, samples)

    @classmethod
    def flat(cls, x_range, batch=1):
        """A perfectly smooth track (r = 0) over ``x_range``."""
        lo, hi = (float(v) for v in x_range)
        return cls(lo, max(hi - lo, 1.0), np.zeros((4, batch, 2)))
