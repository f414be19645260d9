"""The compiled time step of the coupled vehicle-bridge equations (numba).

`run_chunk` advances a batch of track profiles through a chunk of Newmark steps (average
acceleration, γ = 1/2, β = 1/4) of the equations in `vbi_mc.solver`'s module docstring. The
per-step matrices that depend on where the axles are (but not on the profiles) come prepared
from `vbi_mc.coupling` through `vbi_mc.solver`; this module does the per-profile arithmetic, at
each step:

1. the irregularity under every coupled axle, interpolated (cubic Hermite) from the track
   profiles and multiplied by the run-in window: q = k·r + c·v·r′, and μ·v²·r″ on the bridge;
2. the vehicles alone, K̂_v ẑ = M_v p_v + C_v s_v + Sᵀq, by a banded Cholesky solve (K̂_v, M_v
   and C_v are banded; each axle's row of S has at most two entries);
3. the wheel-rail forces of the axles on the bridge, F = M⁻¹f + Ã_s s_b + Ã_p p_b (the Woodbury
   form of the coupled solve, of rank = axles on the bridge), and what the bridge adds to their
   suspension input, δ = E_s s_b + E_p p_b + (HY)F;
4. the bridge's modal coordinates η = D⁻¹(p_b + c_m s_b) + Σ_j D⁻¹N_jᵀF_j and the vehicles'
   z = ẑ + Σ_j K̂_v⁻¹S_jᵀ δ_j.

The state is carried as the Newmark history vectors s = a1·u + u̇ and p = a0·u + a2·u̇ + ü of
every DOF, all the step needs; after it, s ← 2a1·u − s and p ← (2a0 + a1a2)·u − a2·s − p.

The batch is processed in tiles of W profiles (8 or 64, `tile_width`; tile-major state of shape
(tiles, rows, W)). A tile row is a block of W lanes held in registers (a tuple of W/8 tuples
of 8 floats), which LLVM's SLP vectoriser packs into vector instructions — `compiled` turns it on,
numba leaves it off by default. The lanes do the same arithmetic in the same order, without
fast-math (no reassociation), the multiply-adds of `_axpy` fused explicitly (`_fma`), so a
profile's result does not depend on the tile, its width, the batch or its size.
"""

from __future__ import annotations

import contextlib

import numba
import numpy as np
from numba.core import types
from numba.extending import intrinsic, overload

_OPTIONS = dict(cache=True, nogil=True)
_jit = numba.njit(**_OPTIONS)
# the lane helpers are inlined by numba itself: left to LLVM, their calls are not all inlined
# and the lanes of a block are not packed into vector instructions (3x slower products)
_lane = numba.njit(inline="always", **_OPTIONS)


@contextlib.contextmanager
def compiled():
    """Compile (on first use) with LLVM's SLP vectoriser, which numba disables by default.

    It only packs independent scalar operations into vector ones, so results are unchanged; the
    setting is restored on exit, leaving other numba code as it was.
    """
    old = numba.config.SLP_VECTORIZE
    numba.config.SLP_VECTORIZE = 1
    try:
        yield
    finally:
        numba.config.SLP_VECTORIZE = old


# ----------------------------------------------------------------------------- lanes
#
# A row of a tile is a block of lanes held in registers: a tuple of H halves of 8 floats
# (H = 1 for 8 lanes, 8 for 64). The helpers below are generic over H (numba overloads,
# resolved when compiling); ``like`` is a block of the tile's width that only carries the type,
# and ``o`` is the column of a block's first lane. A flat tuple of halves (not a nested one) is
# what LLVM keeps in registers best.

WIDTHS = (8, 64)   # the tile widths compiled


def like(width):
    """A block of ``width`` (8 or 64) lanes of zeros: the kernel's type argument ``like``."""
    if width not in WIDTHS:
        raise ValueError(f"tile width {width} is not one of {WIDTHS}")
    return ((0.0,) * 8,) * (width // 8)


def tile_width(batch):
    """The tile width for a batch: 64 lanes run about 1.8 times faster per profile than 8 (the
    scalar work of a step is shared by more lanes), so 64 unless padding to it wastes more."""
    pad = {w: -(-batch // w) * w for w in WIDTHS}
    return 64 if pad[64] < 1.8 * pad[8] else 8


def tile_major(a, width):
    """(rows, B) → tile-major (B / W, rows, W), the layout of the kernel's state."""
    return a.reshape(a.shape[0], a.shape[1] // width, width).transpose(1, 0, 2)


def by_tile(a, width):
    """A view (..., B / W, W) of a C-contiguous (..., B) array, as the kernel indexes it."""
    return a.reshape(a.shape[:-1] + (a.shape[-1] // width, width))


@_lane
def _get8(a, i, o):
    return (a[i, o], a[i, o + 1], a[i, o + 2], a[i, o + 3], a[i, o + 4], a[i, o + 5],
            a[i, o + 6], a[i, o + 7])


@_lane
def _put8(a, i, o, u):
    a[i, o] = u[0]
    a[i, o + 1] = u[1]
    a[i, o + 2] = u[2]
    a[i, o + 3] = u[3]
    a[i, o + 4] = u[4]
    a[i, o + 5] = u[5]
    a[i, o + 6] = u[6]
    a[i, o + 7] = u[7]


@_lane
def _get8_3(a, d, i, t, o):
    return (a[d, i, t, o], a[d, i, t, o + 1], a[d, i, t, o + 2], a[d, i, t, o + 3],
            a[d, i, t, o + 4], a[d, i, t, o + 5], a[d, i, t, o + 6], a[d, i, t, o + 7])


@_lane
def _put8_3(a, d, i, t, o, u):
    a[d, i, t, o] = u[0]
    a[d, i, t, o + 1] = u[1]
    a[d, i, t, o + 2] = u[2]
    a[d, i, t, o + 3] = u[3]
    a[d, i, t, o + 4] = u[4]
    a[d, i, t, o + 5] = u[5]
    a[d, i, t, o + 6] = u[6]
    a[d, i, t, o + 7] = u[7]


@_lane
def _fill8(v):
    return (v, v, v, v, v, v, v, v)


@intrinsic
def _fma(typingctx, a, b, c):
    """a·b + c rounded once (LLVM's fma): the same in every lane, unlike fast-math contraction,
    which LLVM may apply to some lanes' code and not others'."""
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        fn = builder.module.declare_intrinsic("llvm.fma", [a.type for a in args])
        return builder.call(fn, args)

    return sig, codegen


@_lane
def _axpy8(t, v, u):
    return (_fma(v, u[0], t[0]), _fma(v, u[1], t[1]), _fma(v, u[2], t[2]), _fma(v, u[3], t[3]),
            _fma(v, u[4], t[4]), _fma(v, u[5], t[5]), _fma(v, u[6], t[6]), _fma(v, u[7], t[7]))


@_lane
def _scale8(v, u):
    return (v * u[0], v * u[1], v * u[2], v * u[3], v * u[4], v * u[5], v * u[6], v * u[7])


@_lane
def _lin28(a, u, b, w):
    return (a * u[0] - b * w[0], a * u[1] - b * w[1], a * u[2] - b * w[2], a * u[3] - b * w[3],
            a * u[4] - b * w[4], a * u[5] - b * w[5], a * u[6] - b * w[6], a * u[7] - b * w[7])


@_lane
def _sub8(t, u):
    return (t[0] - u[0], t[1] - u[1], t[2] - u[2], t[3] - u[3], t[4] - u[4], t[5] - u[5],
            t[6] - u[6], t[7] - u[7])


@_lane
def _min8(t, u):
    return (min(t[0], u[0]), min(t[1], u[1]), min(t[2], u[2]), min(t[3], u[3]),
            min(t[4], u[4]), min(t[5], u[5]), min(t[6], u[6]), min(t[7], u[7]))


@_lane
def _max8(t, u):
    return (max(t[0], u[0]), max(t[1], u[1]), max(t[2], u[2]), max(t[3], u[3]),
            max(t[4], u[4]), max(t[5], u[5]), max(t[6], u[6]), max(t[7], u[7]))


@_lane
def _unload8(p, f):
    return ((p - f[0]) / p, (p - f[1]) / p, (p - f[2]) / p, (p - f[3]) / p, (p - f[4]) / p,
            (p - f[5]) / p, (p - f[6]) / p, (p - f[7]) / p)


@_lane
def _abs8(u):
    return (abs(u[0]), abs(u[1]), abs(u[2]), abs(u[3]), abs(u[4]), abs(u[5]), abs(u[6]),
            abs(u[7]))


@_lane
def _hermite8(w, s0, s1, t0, t1):
    w0, w1, w2, w3 = w[0], w[1], w[2], w[3]
    return ((w0 * s0[0] + w1 * s1[0]) + (w2 * t0[0] + w3 * t1[0]),
            (w0 * s0[1] + w1 * s1[1]) + (w2 * t0[1] + w3 * t1[1]),
            (w0 * s0[2] + w1 * s1[2]) + (w2 * t0[2] + w3 * t1[2]),
            (w0 * s0[3] + w1 * s1[3]) + (w2 * t0[3] + w3 * t1[3]),
            (w0 * s0[4] + w1 * s1[4]) + (w2 * t0[4] + w3 * t1[4]),
            (w0 * s0[5] + w1 * s1[5]) + (w2 * t0[5] + w3 * t1[5]),
            (w0 * s0[6] + w1 * s1[6]) + (w2 * t0[6] + w3 * t1[6]),
            (w0 * s0[7] + w1 * s1[7]) + (w2 * t0[7] + w3 * t1[7]))


def _get(a, i, like, o):
    """Lanes a[i, o:o + width] as a block like ``like``."""


def _put(a, i, o, u):
    """a[i, o:o + width] = block u."""


def _get3(a, d, i, t, like, o):
    """Lanes a[d, i, t, o:o + width] (``a`` of shape (., ., tiles, W))."""


def _put3(a, d, i, t, o, u):
    """a[d, i, t, o:o + width] = block u."""


def _fill(v, like):
    """A block of v."""


def _axpy(t, v, u):
    """t + v·u, lane by lane."""


def _scale(v, u):
    """v·u, lane by lane."""


def _lin2(a, u, b, w):
    """a·u − b·w, lane by lane."""


def _sub(t, u):
    """t − u, lane by lane."""


def _minimum(t, u):
    """min(t, u), lane by lane."""


def _maximum(t, u):
    """max(t, u), lane by lane."""


def _unloading(p, f):
    """(p − f)/p, lane by lane, for a scalar p."""


def _absolute(u):
    """|u|, lane by lane."""


def _hermite(w, s0, s1, t0, t1):
    """(w0·s0 + w1·s1) + (w2·t0 + w3·t1): cubic Hermite from values s and slopes t at two rows."""


@overload(_get, jit_options=_OPTIONS, inline="always")
def _ov_get(a, i, like, o):
    n = like.count
    if n == 1:
        def impl(a, i, like, o):
            return (_get8(a, i, o),)
        return impl
    if n == 8:
        def impl(a, i, like, o):
            return (
                _get8(a, i, o), _get8(a, i, o + 8), _get8(a, i, o + 16), _get8(a, i, o + 24),
                _get8(a, i, o + 32), _get8(a, i, o + 40), _get8(a, i, o + 48), _get8(a, i, o + 56))
        return impl


@overload(_put, jit_options=_OPTIONS, inline="always")
def _ov_put(a, i, o, u):
    n = u.count
    if n == 1:
        def impl(a, i, o, u):
            _put8(a, i, o, u[0])
        return impl
    if n == 8:
        def impl(a, i, o, u):
            _put8(a, i, o, u[0])
            _put8(a, i, o + 8, u[1])
            _put8(a, i, o + 16, u[2])
            _put8(a, i, o + 24, u[3])
            _put8(a, i, o + 32, u[4])
            _put8(a, i, o + 40, u[5])
            _put8(a, i, o + 48, u[6])
            _put8(a, i, o + 56, u[7])
        return impl


@overload(_get3, jit_options=_OPTIONS, inline="always")
def _ov_get3(a, d, i, t, like, o):
    n = like.count
    if n == 1:
        def impl(a, d, i, t, like, o):
            return (_get8_3(a, d, i, t, o),)
        return impl
    if n == 8:
        def impl(a, d, i, t, like, o):
            return (
                _get8_3(a, d, i, t, o), _get8_3(a, d, i, t, o + 8), _get8_3(a, d, i, t, o + 16),
                _get8_3(a, d, i, t, o + 24), _get8_3(a, d, i, t, o + 32),
                _get8_3(a, d, i, t, o + 40), _get8_3(a, d, i, t, o + 48),
                _get8_3(a, d, i, t, o + 56))
        return impl


@overload(_put3, jit_options=_OPTIONS, inline="always")
def _ov_put3(a, d, i, t, o, u):
    n = u.count
    if n == 1:
        def impl(a, d, i, t, o, u):
            _put8_3(a, d, i, t, o, u[0])
        return impl
    if n == 8:
        def impl(a, d, i, t, o, u):
            _put8_3(a, d, i, t, o, u[0])
            _put8_3(a, d, i, t, o + 8, u[1])
            _put8_3(a, d, i, t, o + 16, u[2])
            _put8_3(a, d, i, t, o + 24, u[3])
            _put8_3(a, d, i, t, o + 32, u[4])
            _put8_3(a, d, i, t, o + 40, u[5])
            _put8_3(a, d, i, t, o + 48, u[6])
            _put8_3(a, d, i, t, o + 56, u[7])
        return impl


@overload(_fill, jit_options=_OPTIONS, inline="always")
def _ov_fill(v, like):
    n = like.count
    if n == 1:
        def impl(v, like):
            return (_fill8(v),)
        return impl
    if n == 8:
        def impl(v, like):
            return (
                _fill8(v), _fill8(v), _fill8(v), _fill8(v), _fill8(v), _fill8(v), _fill8(v),
                _fill8(v))
        return impl


@overload(_axpy, jit_options=_OPTIONS, inline="always")
def _ov_axpy(t, v, u):
    n = t.count
    if n == 1:
        def impl(t, v, u):
            return (_axpy8(t[0], v, u[0]),)
        return impl
    if n == 8:
        def impl(t, v, u):
            return (
                _axpy8(t[0], v, u[0]), _axpy8(t[1], v, u[1]), _axpy8(t[2], v, u[2]),
                _axpy8(t[3], v, u[3]), _axpy8(t[4], v, u[4]), _axpy8(t[5], v, u[5]),
                _axpy8(t[6], v, u[6]), _axpy8(t[7], v, u[7]))
        return impl


@overload(_scale, jit_options=_OPTIONS, inline="always")
def _ov_scale(v, u):
    n = u.count
    if n == 1:
        def impl(v, u):
            return (_scale8(v, u[0]),)
        return impl
    if n == 8:
        def impl(v, u):
            return (
                _scale8(v, u[0]), _scale8(v, u[1]), _scale8(v, u[2]), _scale8(v, u[3]),
                _scale8(v, u[4]), _scale8(v, u[5]), _scale8(v, u[6]), _scale8(v, u[7]))
        return impl


@overload(_lin2, jit_options=_OPTIONS, inline="always")
def _ov_lin2(a, u, b, w):
    n = u.count
    if n == 1:
        def impl(a, u, b, w):
            return (_lin28(a, u[0], b, w[0]),)
        return impl
    if n == 8:
        def impl(a, u, b, w):
            return (
                _lin28(a, u[0], b, w[0]), _lin28(a, u[1], b, w[1]), _lin28(a, u[2], b, w[2]),
                _lin28(a, u[3], b, w[3]), _lin28(a, u[4], b, w[4]), _lin28(a, u[5], b, w[5]),
                _lin28(a, u[6], b, w[6]), _lin28(a, u[7], b, w[7]))
        return impl


@overload(_sub, jit_options=_OPTIONS, inline="always")
def _ov_sub(t, u):
    n = t.count
    if n == 1:
        def impl(t, u):
            return (_sub8(t[0], u[0]),)
        return impl
    if n == 8:
        def impl(t, u):
            return (
                _sub8(t[0], u[0]), _sub8(t[1], u[1]), _sub8(t[2], u[2]), _sub8(t[3], u[3]),
                _sub8(t[4], u[4]), _sub8(t[5], u[5]), _sub8(t[6], u[6]), _sub8(t[7], u[7]))
        return impl


@overload(_minimum, jit_options=_OPTIONS, inline="always")
def _ov_minimum(t, u):
    n = t.count
    if n == 1:
        def impl(t, u):
            return (_min8(t[0], u[0]),)
        return impl
    if n == 8:
        def impl(t, u):
            return (
                _min8(t[0], u[0]), _min8(t[1], u[1]), _min8(t[2], u[2]), _min8(t[3], u[3]),
                _min8(t[4], u[4]), _min8(t[5], u[5]), _min8(t[6], u[6]), _min8(t[7], u[7]))
        return impl


@overload(_maximum, jit_options=_OPTIONS, inline="always")
def _ov_maximum(t, u):
    n = t.count
    if n == 1:
        def impl(t, u):
            return (_max8(t[0], u[0]),)
        return impl
    if n == 8:
        def impl(t, u):
            return (
                _max8(t[0], u[0]), _max8(t[1], u[1]), _max8(t[2], u[2]), _max8(t[3], u[3]),
                _max8(t[4], u[4]), _max8(t[5], u[5]), _max8(t[6], u[6]), _max8(t[7], u[7]))
        return impl


@overload(_unloading, jit_options=_OPTIONS, inline="always")
def _ov_unloading(p, f):
    n = f.count
    if n == 1:
        def impl(p, f):
            return (_unload8(p, f[0]),)
        return impl
    if n == 8:
        def impl(p, f):
            return (
                _unload8(p, f[0]), _unload8(p, f[1]), _unload8(p, f[2]), _unload8(p, f[3]),
                _unload8(p, f[4]), _unload8(p, f[5]), _unload8(p, f[6]), _unload8(p, f[7]))
        return impl


@overload(_absolute, jit_options=_OPTIONS, inline="always")
def _ov_absolute(u):
    n = u.count
    if n == 1:
        def impl(u):
            return (_abs8(u[0]),)
        return impl
    if n == 8:
        def impl(u):
            return (
                _abs8(u[0]), _abs8(u[1]), _abs8(u[2]), _abs8(u[3]), _abs8(u[4]), _abs8(u[5]),
                _abs8(u[6]), _abs8(u[7]))
        return impl


@overload(_hermite, jit_options=_OPTIONS, inline="always")
def _ov_hermite(w, s0, s1, t0, t1):
    n = s0.count
    if n == 1:
        def impl(w, s0, s1, t0, t1):
            return (_hermite8(w, s0[0], s1[0], t0[0], t1[0]),)
        return impl
    if n == 8:
        def impl(w, s0, s1, t0, t1):
            return (
                _hermite8(w, s0[0], s1[0], t0[0], t1[0]), _hermite8(w, s0[1], s1[1], t0[1], t1[1]),
                _hermite8(w, s0[2], s1[2], t0[2], t1[2]), _hermite8(w, s0[3], s1[3], t0[3], t1[3]),
                _hermite8(w, s0[4], s1[4], t0[4], t1[4]), _hermite8(w, s0[5], s1[5], t0[5], t1[5]),
                _hermite8(w, s0[6], s1[6], t0[6], t1[6]), _hermite8(w, s0[7], s1[7], t0[7], t1[7]))
        return impl


# ----------------------------------------------------------------------------- products


@_jit
def _gemm(out, mats, i, m, n, x, like, o=0):
    """out[o + j] += Σ_{k<m} mats[i, k, j]·x[k] (j < n): step i's matrix (stored transposed)
    times a tile. Each output row is summed in registers over k (in increasing k), then stored
    once. Indexing ``mats`` in place, not through a view, keeps reference counting out of the
    step."""
    for j in range(n):
        t = _get(out, o + j, like, 0)
        for k in range(m):
            t = _axpy(t, mats[i, k, j], _get(x, k, like, 0))
        _put(out, o + j, 0, t)


@_jit
def _gemm_rows(out, rows, span, act, i, n, x, like):
    """out[m] += Σ_{k<n} rows[a, m]·x[k], a = act[i, k]: gathered rows of a dense matrix times a
    tile, each row over its non-zero span ``span[a]`` = (first, end), summed in increasing k."""
    lo, hi = out.shape[0], 0
    for k in range(n):
        a = act[i, k]
        lo, hi = min(lo, span[a, 0]), max(hi, span[a, 1])
    for m in range(lo, hi):
        t = _get(out, m, like, 0)
        for k in range(n):
            a = act[i, k]
            if span[a, 0] <= m < span[a, 1]:
                t = _axpy(t, rows[a, m], _get(x, k, like, 0))
        _put(out, m, 0, t)


@_jit
def _csr(out, indptr, indices, data, x, accumulate, like):
    """out (=|+=) A·x for A in CSR form and a tile x."""
    for i in range(out.shape[0]):
        t = _get(out, i, like, 0) if accumulate else _fill(0.0, like)
        for k in range(indptr[i], indptr[i + 1]):
            t = _axpy(t, data[k], _get(x, indices[k], like, 0))
        _put(out, i, 0, t)


@_jit
def _band_solve(x, low, inv_diag, like):
    """Solve L·Lᵀ·x = b in place for a tile; ``low[k, j] = L[j + k, j]``, inv_diag = 1/L[j, j]."""
    n = x.shape[0]
    w = low.shape[0] - 1
    for i in range(n):
        t = _get(x, i, like, 0)
        for k in range(1, min(w, i) + 1):
            v = low[k, i - k]
            if v != 0.0:
                t = _axpy(t, -v, _get(x, i - k, like, 0))
        _put(x, i, 0, _scale(inv_diag[i], t))
    for i in range(n - 1, -1, -1):
        t = _get(x, i, like, 0)
        for k in range(1, min(w, n - 1 - i) + 1):
            v = low[k, i]
            if v != 0.0:
                t = _axpy(t, -v, _get(x, i + k, like, 0))
        _put(x, i, 0, _scale(inv_diag[i], t))


# ----------------------------------------------------------------------------- the step
#
# Arrays are taken out of the argument tuples once per chunk (`run_chunk`) and passed down
# explicitly: each extraction from a tuple costs a reference-count increment and decrement,
# which inside the per-axle loops would cost more than the arithmetic.


@_jit
def _irregularity(q, mr2, idx, hw, win, gam, on, order, start, i, tile, profiles, full, like):
    """q = k·r_w + c·v·r_w′ of every coupled axle and μ·v²·r_w″ of those on the bridge (of all
    when ``full``), for one tile of profiles; r_w = w·r is the windowed profile.

    ``order`` lists the coupled axles track by track (``start`` delimits the tracks with
    profiles; the axles on smooth track come last); ``idx``, ``hw`` give each axle's grid row
    and Hermite weights, ``win`` the coefficients (k·w + c·v·w′, c·v·w) of r and r′ in q, ``gam``
    those μv²·(w″, 2w′, w) of r, r′, r″ in μv²r_w″.
    """
    zero = _fill(0.0, like)
    for e in range(start[start.size - 1], order.size):
        a = order[e]
        _put(q, a, 0, zero)
        _put(mr2, a, 0, zero)
    slot = 0
    for s in profiles:
        for e in range(start[slot], start[slot + 1]):
            a = order[e]
            j = idx[i, a]
            w = (hw[i, a, 0], hw[i, a, 1], hw[i, a, 2], hw[i, a, 3])
            d0, d1 = _get3(s, 0, j, tile, like, 0), _get3(s, 1, j, tile, like, 0)
            d2, e0 = _get3(s, 2, j, tile, like, 0), _get3(s, 0, j + 1, tile, like, 0)
            e1, e2 = _get3(s, 1, j + 1, tile, like, 0), _get3(s, 2, j + 1, tile, like, 0)
            u0 = _hermite(w, d0, d1, e0, e1)
            u1 = _hermite(w, d1, d2, e1, e2)
            _put(q, a, 0, _axpy(_scale(win[i, a, 0], u0), win[i, a, 1], u1))
            if full or on[i, a]:
                u2 = _hermite(w, d2, _get3(s, 3, j, tile, like, 0), e2,
                              _get3(s, 3, j + 1, tile, like, 0))
                _put(mr2, a, 0, _axpy(_axpy(_scale(gam[i, a, 0], u0), gam[i, a, 1], u1),
                                   gam[i, a, 2], u2))
            else:
                _put(mr2, a, 0, zero)
        slot += 1


@_jit
def _rail_force(a, q, mr2, axle, z, sv, like):
    """P + k̂·S_a·z − c·S_a·s_v − q − μv²r″ of axle a: its wheel-rail force given z.

    ``axle`` = (S indices, S values, P, k̂, c) of the coupled axles.
    """
    s_idx, s_val, load, kh, c = axle
    j0, j1 = s_idx[a, 0], s_idx[a, 1]
    v0, v1 = s_val[a, 0], s_val[a, 1]
    sz = _axpy(_scale(v0, _get(z, j0, like, 0)), v1, _get(z, j1, like, 0))
    ss = _axpy(_scale(v0, _get(sv, j0, like, 0)), v1, _get(sv, j1, like, 0))
    f = _axpy(_axpy(_fill(load[a], like), kh[a], sz), -c[a], ss)
    return _sub(_sub(f, _get(q, a, like, 0)), _get(mr2, a, like, 0))


@_jit
def _vehicle_alone(zhat, q, m_csr, c_csr, s_idx, s_val, low, inv_diag, sv, pv, like):
    """ẑ = K̂_v⁻¹(M_v p_v + C_v s_v + Sᵀq)."""
    _csr(zhat, m_csr[0], m_csr[1], m_csr[2], pv, False, like)
    _csr(zhat, c_csr[0], c_csr[1], c_csr[2], sv, True, like)
    for a in range(q.shape[0]):
        u = _get(q, a, like, 0)
        for e in range(2):
            v = s_val[a, e]
            if v != 0.0:
                j = s_idx[a, e]
                _put(zhat, j, 0, _axpy(_get(zhat, j, like, 0), v, u))
    _band_solve(zhat, low, inv_diag, like)


@_jit
def _coupling(force, delta, f, mats, i, n, sb, pb, like):
    """Wheel-rail forces F and suspension inputs δ (rows < n) of the axles on the bridge.

    ``mats`` = (f_const, d_const, M⁻ᵀ, Ã_sᵀ, Ã_pᵀ, E_sᵀ, E_pᵀ, (HY)ᵀ) of the chunk.
    """
    f_const, d_const, m_inv_t, as_t, ap_t, es_t, ep_t, hy_t = mats
    nm = sb.shape[0]
    for j in range(n):
        _put(force, j, 0, _fill(f_const[i, j], like))
        _put(delta, j, 0, _fill(d_const[i, j], like))
    _gemm(force, m_inv_t, i, n, n, f, like)
    _gemm(force, as_t, i, nm, n, sb, like)
    _gemm(force, ap_t, i, nm, n, pb, like)
    _gemm(delta, es_t, i, nm, n, sb, like)
    _gemm(delta, ep_t, i, nm, n, pb, like)
    _gemm(delta, hy_t, i, n, n, force, like)


@_jit
def _bridge(eta, ffd, cm, dinv, yt, force, i, n, sb, pb, like):
    """η = D⁻¹(p_b + c_m s_b) + D⁻¹F_forces + Σ_j (D⁻¹N_jᵀ)F_j."""
    for m in range(eta.shape[0]):
        t = _axpy(_get(pb, m, like, 0), cm[m], _get(sb, m, like, 0))
        _put(eta, m, 0, _axpy(_fill(ffd[i, m], like), dinv[m], t))
    _gemm(eta, yt, i, n, eta.shape[0], force, like)


@_jit
def _newmark(s, p, u, k1, k2, k3, like):
    """Next history vectors of a tile: p ← k2·u − k3·s − p, s ← k1·u − s."""
    for m in range(u.shape[0]):
        um, sm = _get(u, m, like, 0), _get(s, m, like, 0)
        _put(p, m, 0, _sub(_lin2(k2, um, k3, sm), _get(p, m, like, 0)))
        _put(s, m, 0, _lin2(k1, um, 1.0, sm))


@_jit
def _record(out, i, tile, eta, pb, z, pv, a0, rows, like):
    """The step's bridge state and vehicle output rows (CSR over [z; z̈]) into ``out``."""
    out_eta, out_acc, _, out_vehicle = out
    for m in range(eta.shape[0]):
        u = _get(eta, m, like, 0)
        _put3(out_eta, i, m, tile, 0, u)
        _put3(out_acc, i, m, tile, 0, _lin2(a0, u, 1.0, _get(pb, m, like, 0)))
    indptr, indices, data = rows
    for r in range(indptr.size - 1):
        _put3(out_vehicle, i, r, tile, 0, _csr_row(indptr, indices, data, r, z, pv, a0, like))


@_jit
def _channels(rows_t, residual, targets, buffers, s, p, i, tile, n, eta, pb, force, consts, like):
    """The step's values of the channels kept (`recording.PointRecorder`), for one tile: the
    kept modes' part of each output row, plus, when modes were left out, the residual mode
    (`residual_mode`) driven by its static part ys = ys0 + Σ_j coef_j·F_j (the axles on the
    bridge); then each row into its history and/or running extremes.

    ``rows_t`` = (displacement rows, acceleration rows) in modal coordinates, transposed
    (1, modes, rows); ``residual`` = (coefᵀ (steps, axles, rows), ys0 (steps, rows), k, c);
    ``targets`` = (histories (steps, columns, tiles, W), history column of each row (-1: none),
    highs and lows (1, rows, tiles, W), extremes row of each row, the chunk's first step);
    ``buffers`` = scratch (rows, W), (rows, W), (modes, W); ``s``, ``p`` the residual mode's
    history vectors of the tile (rows, W), updated.
    """
    disp_t, acc_t = rows_t
    coef_t, ys0, k, c = residual
    hist, hist_at, high, low, peak_at, k0 = targets
    y, ys, acc = buffers
    a0, k1, k2, k3 = consts
    nb, n_disp, n_acc = eta.shape[0], disp_t.shape[2], acc_t.shape[2]
    zero = _fill(0.0, like)
    for m in range(nb):
        _put(acc, m, 0, _lin2(a0, _get(eta, m, like, 0), 1.0, _get(pb, m, like, 0)))
    for r in range(n_disp + n_acc):
        _put(y, r, 0, zero)
    _gemm(y, disp_t, 0, nb, n_disp, eta, like)
    _gemm(y, acc_t, 0, nb, n_acc, acc, like, n_disp)
    n_rho = coef_t.shape[2]
    if n_rho:
        for q in range(n_rho):
            _put(ys, q, 0, _fill(ys0[i, q], like))
        _gemm(ys, coef_t, i, n, n_rho, force, like)
        inv = 1.0 / (a0 + 0.5 * k1 * c + k)
        for q in range(n_rho):
            # a displacement row gets the oscillator's u, an acceleration row a0·u − p
            wu, wp = (1.0, 0.0) if q < n_disp else (a0, 1.0)
            sq, pq = _get(s, q, like, 0), _get(p, q, like, 0)
            u = _scale(inv, _axpy(_axpy(pq, c, sq), k, _get(ys, q, like, 0)))
            _put(y, q, 0, _axpy(_get(y, q, like, 0), 1.0, _lin2(wu, u, wp, pq)))
            _put(p, q, 0, _sub(_lin2(k2, u, k3, sq), pq))
            _put(s, q, 0, _lin2(k1, u, 1.0, sq))
    for r in range(n_disp + n_acc):
        h, e = hist_at[r], peak_at[r]
        if h >= 0:
            _put3(hist, k0 + i, h, tile, 0, _get(y, r, like, 0))
        if e >= 0:
            v = _get(y, r, like, 0)
            _put3(high, 0, e, tile, 0, _maximum(_get3(high, 0, e, tile, like, 0), v))
            _put3(low, 0, e, tile, 0, _minimum(_get3(low, 0, e, tile, like, 0), v))


@_jit
def _csr_row(indptr, indices, data, r, z, pv, a0, like):
    """Row r of a CSR matrix over the stacked [z; z̈] times the tile (z̈ = a0·z − p_v)."""
    nv = z.shape[0]
    t = _fill(0.0, like)
    for k in range(indptr[r], indptr[r + 1]):
        j = indices[k]
        if j < nv:
            u = _get(z, j, like, 0)
        else:
            u = _lin2(a0, _get(z, j - nv, like, 0), 1.0, _get(pv, j - nv, like, 0))
        t = _axpy(t, data[k], u)
    return t


@_jit
def _record_peaks(out_vehicle, i, tile, n, act, load, force, rows, z, pv, a0, like):
    """Smallest wheel-rail force and largest unloading (P − F)/P of the axles on the bridge
    (±inf when none is), and the largest |vehicle output row| (the car-body accelerations),
    into rows 0, 1, 2 of ``out_vehicle``."""
    low, high = _fill(np.inf, like), _fill(-np.inf, like)
    for j in range(n):
        f = _get(force, j, like, 0)
        low = _minimum(low, f)
        high = _maximum(high, _unloading(load[act[i, j]], f))
    indptr, indices, data = rows
    peak = _fill(0.0, like)
    for r in range(indptr.size - 1):
        peak = _maximum(peak, _absolute(_csr_row(indptr, indices, data, r, z, pv, a0, like)))
    _put3(out_vehicle, i, 0, tile, 0, low)
    _put3(out_vehicle, i, 1, tile, 0, high)
    _put3(out_vehicle, i, 2, tile, 0, peak)


@_jit
def _record_forces(out_force, i, tile, n, act, on, force, full, q, mr2, axle, z, sv, like):
    """Wheel-rail forces of the axles on the bridge (and, when ``full``, of the others)."""
    if full:
        for a in range(on.shape[1]):
            if not on[i, a]:
                _put3(out_force, i, a, tile, 0, _rail_force(a, q, mr2, axle, z, sv, like))
        for j in range(n):
            _put3(out_force, i, act[i, j], tile, 0, _get(force, j, like, 0))
    else:
        for j in range(n):
            _put3(out_force, i, j, tile, 0, _get(force, j, like, 0))


@_jit
def run_chunk(ws, veh, st, out, first, profiles, consts, full_forces, rec, like):
    """Advance the state ``st`` through chunk steps first..n-1, writing ``out`` at each.

    Parameters
    ----------
    ws : Work
        Per-chunk matrices (``ws.chunk``), modal constants and one tile's scratch arrays.
    veh : VehicleData
        The vehicles' banded and sparse matrices and per-axle constants.
    st : State
        History vectors s, p of the bridge (tiles, modes, W) and the vehicles (tiles, DOFs, W),
        updated.
    out : Output
        Receives η and η̈ (steps, modes, tiles, W), the wheel-rail forces (steps, axles, tiles,
        W) and the vehicle output rows (steps, rows, tiles, W): (..., B) arrays seen by tile.
    first : int
        First chunk step to compute (1 in the first chunk, whose step 0 is the initial state).
    profiles : tuple of ndarray (4, n, tiles, W)
        Rail profile samples r, r′, r″, r‴ of the tracks (``veh.by_track`` orders the axles).
    consts : tuple of float
        a0, 2·a1, 2·a0 + a1·a2, a2 of the Newmark method.
    full_forces : bool
        Full recording: the forces of all coupled axles (off the bridge too) and the vehicle
        output rows (``veh.out_rows``); otherwise the forces of the axles on the bridge and, in
        ``out.vehicle``, the step's smallest force, largest unloading and largest |output row|
        (`_record_peaks`).
    rec : recording.Channels
        Without ``full_forces``: the channels kept (`_channels`); their values at each step go
        into the histories and running extremes of the `PointStore` (tile by tile) instead of
        η and η̈ into ``out``. In the chunk's first ``ws.chunk.at_rest`` steps no load has
        reached the bridge yet: the channels are 0, as the store already holds them (its
        histories start at 0, its extremes hold step 0), and are not computed.
    like : tuple
        A block of W lanes (`like`), giving the tile width to the compiler.

    Each step runs over all tiles before the next (the per-step matrices are read once, and
    the profiles and outputs are read and written in runs of whole rows of the batch).
    """
    a0, k1, k2, k3 = consts
    ch = ws.chunk
    n_act, act, on = ch.n_act, ch.act, ch.on
    mats = (ch.f_const, ch.d_const, ch.m_inv_t, ch.as_t, ch.ap_t, ch.es_t, ch.ep_t, ch.hy_t)
    q, mr2, zhat = ws.q, ws.mr2, ws.zhat
    z = zhat
    f, force, delta, eta = ws.f, ws.force, ws.delta, ws.eta
    axle = (veh.s_idx, veh.s_val, veh.load, veh.kh, veh.c)
    m_csr = (veh.m_indptr, veh.m_indices, veh.m_data)
    c_csr = (veh.c_indptr, veh.c_indices, veh.c_data)
    rows_t = (rec.disp_t, rec.acc_t)
    residual = (rec.coef_t, rec.ys0, rec.k, rec.c)
    targets = (rec.hist, rec.hist_at, rec.high, rec.low, rec.peak_at, rec.k0)
    buffers = (rec.y, rec.ys, rec.acc)
    for i in range(first, n_act.shape[0]):
        n = n_act[i]
        for t in range(st.sb.shape[0]):
            sb, pb, sv, pv = st.sb[t], st.pb[t], st.sv[t], st.pv[t]
            _irregularity(q, mr2, ch.idx, ch.hw, ch.win, ch.gam, on, veh.by_track,
                          veh.track_start, i, t, profiles, full_forces, like)
            _vehicle_alone(zhat, q, m_csr, c_csr, veh.s_idx, veh.s_val, veh.low, veh.inv_diag,
                           sv, pv, like)
            for j in range(n):
                _put(f, j, 0, _rail_force(act[i, j], q, mr2, axle, zhat, sv, like))
            _coupling(force, delta, f, mats, i, n, sb, pb, like)
            _bridge(eta, ch.ffd, ws.cm, ws.dinv, ch.yt, force, i, n, sb, pb, like)
            _gemm_rows(zhat, veh.zt, veh.zt_span, act, i, n, delta, like)     # ẑ becomes z
            if full_forces:
                _record(out, i, t, eta, pb, z, pv, a0, veh.out_rows, like)
            else:
                if i >= ch.at_rest:
                    _channels(rows_t, residual, targets, buffers, rec.s[t], rec.p[t], i, t, n,
                              eta, pb, force, consts, like)
                _record_peaks(out.vehicle, i, t, n, act, veh.load, force, veh.out_rows, z, pv,
                              a0, like)
            _record_forces(out.force, i, t, n, act, on, force, full_forces, q, mr2, axle, z,
                           sv, like)
            _newmark(sb, pb, eta, k1, k2, k3, like)
            _newmark(sv, pv, z, k1, k2, k3, like)


@_jit
def residual_mode(ys, disp, acc, n_disp, s, p, k, c, consts, start):
    """Newmark solution of ÿ + c·ẏ + k·y = k·y_s (the residual mode) for every row and column,
    added to the outputs: y to ``disp`` for the first ``n_disp`` rows, ÿ to ``acc`` for the rest.

    ``ys`` (steps, rows, B) is the static residual; ``s``, ``p`` (rows, B) are the history
    vectors, updated. ``start``: the first step is the start of the run (at rest, ÿ = k·y_s).
    """
    a0, k1, k2, k3 = consts
    inv = 1.0 / (a0 + 0.5 * k1 * c + k)
    steps, n, nb = ys.shape
    first = 0
    if start:
        for r in range(n):
            for b in range(nb):
                s[r, b] = 0.0
                p[r, b] = k * ys[0, r, b]
                if r >= n_disp:
                    acc[0, r - n_disp, b] += p[r, b]
        first = 1
    for i in range(first, steps):
        for r in range(n):
            for b in range(nb):
                u = ((p[r, b] + c * s[r, b]) + k * ys[i, r, b]) * inv
                if r < n_disp:
                    disp[i, r, b] += u
                else:
                    acc[i, r - n_disp, b] += a0 * u - p[r, b]
                sm = s[r, b]
                p[r, b] = (k2 * u - k3 * sm) - p[r, b]
                s[r, b] = k1 * u - sm


@_jit
def extremes(y, rows, high, low):
    """Running max and min over the steps of ``y[:, rows[k]]`` into high[k], low[k] (B,), in
    one pass over y (steps, n, B)."""
    steps, _, nb = y.shape
    for k in range(rows.size):
        r = rows[k]
        hk, lk = high[k], low[k]
        for i in range(steps):
            yi = y[i, r]
            for b in range(nb):
                hk[b] = max(hk[b], yi[b])
                lk[b] = min(lk[b], yi[b])


@_jit
def point_rows(y, first, coef, ys0, force, s, p, k, c, consts, start, on_acc, k0, hist, hist_at,
               high, low, peak_at, tmp):
    """Channel values of some steps finished in one pass: the residual mode added (as
    `residual_mode`, when ``coef`` has rows) and each row put where it belongs. The point
    recording uses it for a run's first step, the state at rest; `_channels` does the others
    in the step.

    ``y`` (steps, n, B): the chunk's channel values from the kept modes, displacement-type or,
    with ``on_acc``, acceleration rows, rows ``first``.. of the residual's. The residual's static
    part of row q is ys0[i, q] + Σ_j coef[i, q, j]·force[i, j] (the axles on the bridge at step
    i); ``s``, ``p`` (rows, B) carry its oscillator (see `residual_mode`), ``start`` as there.
    Row r goes to ``hist[k0 + i, hist_at[r]]`` and/or into the running ``high``/``low`` at
    ``peak_at[r]`` (-1: not kept that way). ``tmp`` is a (B,) scratch vector.
    """
    a0, k1, k2, k3 = consts
    inv = 1.0 / (a0 + 0.5 * k1 * c + k)
    steps, n, nb = y.shape
    residual = coef.shape[1] > 0
    for i in range(steps):
        for r in range(n):
            yr = y[i, r]
            if residual:
                q = first + r
                v0 = ys0[i, q]
                for b in range(nb):
                    tmp[b] = v0
                for j in range(coef.shape[2]):
                    w, fj = coef[i, q, j], force[i, j]
                    if w != 0.0:
                        for b in range(nb):
                            tmp[b] += w * fj[b]
                sq, pq = s[q], p[q]
                if start and i == 0:
                    for b in range(nb):
                        sq[b] = 0.0
                        pq[b] = k * tmp[b]
                    if on_acc:
                        for b in range(nb):
                            yr[b] += pq[b]
                elif on_acc:
                    for b in range(nb):
                        u = ((pq[b] + c * sq[b]) + k * tmp[b]) * inv
                        yr[b] += a0 * u - pq[b]
                        sm = sq[b]
                        pq[b] = (k2 * u - k3 * sm) - pq[b]
                        sq[b] = k1 * u - sm
                else:
                    for b in range(nb):
                        u = ((pq[b] + c * sq[b]) + k * tmp[b]) * inv
                        yr[b] += u
                        sm = sq[b]
                        pq[b] = (k2 * u - k3 * sm) - pq[b]
                        sq[b] = k1 * u - sm
            h = hist_at[r]
            if h >= 0:
                out = hist[k0 + i, h]
                for b in range(nb):
                    out[b] = yr[b]
            e = peak_at[r]
            if e >= 0:
                hi, lo = high[e], low[e]
                for b in range(nb):
                    hi[b] = max(hi[b], yr[b])
                    lo[b] = min(lo[b], yr[b])


@_jit
def residual_coefficients(rows0, elem, rho_el, out):
    """out[t, a, q] = Σ_k rows0[t, a, k]·rho_el[elem[t, a], k, q]: the static residual of row q
    per unit force of axle a at step t (`recording._Residual.static`), without gathering
    rho_el per axle and step."""
    steps, axles, dofs = rows0.shape
    for t in range(steps):
        for a in range(axles):
            e = elem[t, a]
            for q in range(out.shape[2]):
                v = 0.0
                for k in range(dofs):
                    v += rows0[t, a, k] * rho_el[e, k, q]
                out[t, a, q] = v
