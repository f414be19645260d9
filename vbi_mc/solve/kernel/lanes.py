"""Tiles of profiles in registers: the lane helpers and products of the compiled step (numba).

The batch of track profiles is processed in tiles of W profiles (8, or `WIDE`: 32 lanes with
256-bit vectors, 64 with 512-bit ones; `tile_width`; tile-major state of shape (tiles, rows, W)).
A tile row is a block of W lanes held in registers (a tuple of W/8 tuples of 8 floats), which
LLVM's SLP vectoriser packs into vector instructions — `compiled` turns it on, numba leaves it
off by default. The lanes do the same arithmetic in the same order, without fast-math (no
reassociation), the multiply-adds of `axpy` fused explicitly (`_fma`), so a profile's result
does not depend on the tile, its width, the batch or its size.

The helpers are generic over the block width (numba overloads, resolved when compiling):
``get``/``put`` a row of a tile, ``get3``/``put3`` of a 3-D array seen by tile, ``fill``,
``axpy`` (t + v·u, fused), ``scale``, ``lin2`` (a·u + b·w), ``sub``, ``minimum``, ``maximum``,
``unloading`` ((P − F)/P), ``absolute`` and ``hermite`` (cubic Hermite interpolation); the
products of a matrix and a tile are built on them in `vbi_mc.solve.kernel.tile_products`.
"""

from __future__ import annotations

import contextlib

import numba
from numba.core import types
from numba.extending import intrinsic, overload

from vbi_mc import vector_width

OPTIONS = dict(cache=True, nogil=True)
jit = numba.njit(**OPTIONS)
# the lane helpers are inlined by numba itself: left to LLVM, their calls are not all inlined
# and the lanes of a block are not packed into vector instructions (3x slower products)
_lane = numba.njit(inline="always", **OPTIONS)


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
# (H = 1 for 8 lanes, 4 for 32, 8 for 64). The helpers below are generic over H (numba overloads,
# resolved when compiling); ``like`` is a block of the tile's width that only carries the type,
# and ``o`` is the column of a block's first lane. A flat tuple of halves (not a nested one) is
# what LLVM keeps in registers best.

# The wide tile fills about half the vector registers with one tile row: 64 lanes in 512-bit
# registers (32 of them on AVX-512, `vbi_mc.vector_width`), 32 lanes in 256-bit ones (16 on AVX2),
# where a 64-lane row alone takes all of them. On this project's AVX2 machine
# the 32-lane step ran 0-15 % faster than the 64-lane one in five interleaved runs (mean 7 %,
# the same results to the last bit); its variants compile in 76-96 s each, two side by side on
# 2 cores, against 217-300 s for 64 lanes.
WIDE = 64 if vector_width.PREFERRED else 32
WIDTHS = (8, WIDE)   # the tile widths compiled
# Where a step holds several tile rows at once (the six profile samples of one Hermite
# interpolation, a state and its history vector, a running high and low), it works through the
# tile 8 lanes at a time: a 32-lane row fills 8 of AVX2's 16 vector registers, so two live rows
# already spill to the stack. Each lane's arithmetic is the same either way.
EIGHT = ((0.0,) * 8,)   # the ``like`` of a block of 8 lanes
LANE_WIDTHS = (8, 32, 64)   # the widths the lane helpers are written for


def like(width):
    """A block of ``width`` (8, 32 or 64) lanes of zeros: the kernel's type argument ``like``."""
    if width not in LANE_WIDTHS:
        raise ValueError(f"tile width {width} is not one of {LANE_WIDTHS}")
    return ((0.0,) * 8,) * (width // 8)


def tile_width(batch):
    """The tile width for a batch: `WIDE` lanes run about 1.8 times faster per profile than 8
    (the scalar work of a step is shared by more lanes), so `WIDE` unless padding to it wastes
    more."""
    pad = {w: -(-batch // w) * w for w in WIDTHS}
    return WIDE if pad[WIDE] < 1.8 * pad[8] else 8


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


def get(a, i, like, o):
    """Lanes a[i, o:o + width] as a block like ``like``."""


def put(a, i, o, u):
    """a[i, o:o + width] = block u."""


def get3(a, d, i, t, like, o):
    """Lanes a[d, i, t, o:o + width] (``a`` of shape (., ., tiles, W))."""


def put3(a, d, i, t, o, u):
    """a[d, i, t, o:o + width] = block u."""


def fill(v, like):
    """A block of v."""


def axpy(t, v, u):
    """t + v·u, lane by lane."""


def scale(v, u):
    """v·u, lane by lane."""


def lin2(a, u, b, w):
    """a·u − b·w, lane by lane."""


def sub(t, u):
    """t − u, lane by lane."""


def minimum(t, u):
    """min(t, u), lane by lane."""


def maximum(t, u):
    """max(t, u), lane by lane."""


def unloading(p, f):
    """(p − f)/p, lane by lane, for a scalar p."""


def absolute(u):
    """|u|, lane by lane."""


def hermite(w, s0, s1, t0, t1):
    """(w0·s0 + w1·s1) + (w2·t0 + w3·t1): cubic Hermite from values s and slopes t at two rows."""


@overload(get, jit_options=OPTIONS, inline="always")
def _ov_get(a, i, like, o):
    n = like.count
    if n == 1:
        def impl(a, i, like, o):
            return (_get8(a, i, o),)
        return impl
    if n == 4:
        def impl(a, i, like, o):
            return (_get8(a, i, o), _get8(a, i, o + 8), _get8(a, i, o + 16), _get8(a, i, o + 24))
        return impl
    if n == 8:
        def impl(a, i, like, o):
            return (
                _get8(a, i, o), _get8(a, i, o + 8), _get8(a, i, o + 16), _get8(a, i, o + 24),
                _get8(a, i, o + 32), _get8(a, i, o + 40), _get8(a, i, o + 48), _get8(a, i, o + 56))
        return impl


@overload(put, jit_options=OPTIONS, inline="always")
def _ov_put(a, i, o, u):
    n = u.count
    if n == 1:
        def impl(a, i, o, u):
            _put8(a, i, o, u[0])
        return impl
    if n == 4:
        def impl(a, i, o, u):
            _put8(a, i, o, u[0])
            _put8(a, i, o + 8, u[1])
            _put8(a, i, o + 16, u[2])
            _put8(a, i, o + 24, u[3])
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


@overload(get3, jit_options=OPTIONS, inline="always")
def _ov_get3(a, d, i, t, like, o):
    n = like.count
    if n == 1:
        def impl(a, d, i, t, like, o):
            return (_get8_3(a, d, i, t, o),)
        return impl
    if n == 4:
        def impl(a, d, i, t, like, o):
            return (_get8_3(a, d, i, t, o), _get8_3(a, d, i, t, o + 8),
                _get8_3(a, d, i, t, o + 16), _get8_3(a, d, i, t, o + 24))
        return impl
    if n == 8:
        def impl(a, d, i, t, like, o):
            return (
                _get8_3(a, d, i, t, o), _get8_3(a, d, i, t, o + 8), _get8_3(a, d, i, t, o + 16),
                _get8_3(a, d, i, t, o + 24), _get8_3(a, d, i, t, o + 32),
                _get8_3(a, d, i, t, o + 40), _get8_3(a, d, i, t, o + 48),
                _get8_3(a, d, i, t, o + 56))
        return impl


@overload(put3, jit_options=OPTIONS, inline="always")
def _ov_put3(a, d, i, t, o, u):
    n = u.count
    if n == 1:
        def impl(a, d, i, t, o, u):
            _put8_3(a, d, i, t, o, u[0])
        return impl
    if n == 4:
        def impl(a, d, i, t, o, u):
            _put8_3(a, d, i, t, o, u[0])
            _put8_3(a, d, i, t, o + 8, u[1])
            _put8_3(a, d, i, t, o + 16, u[2])
            _put8_3(a, d, i, t, o + 24, u[3])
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


@overload(fill, jit_options=OPTIONS, inline="always")
def _ov_fill(v, like):
    n = like.count
    if n == 1:
        def impl(v, like):
            return (_fill8(v),)
        return impl
    if n == 4:
        def impl(v, like):
            return (_fill8(v), _fill8(v), _fill8(v), _fill8(v))
        return impl
    if n == 8:
        def impl(v, like):
            return (
                _fill8(v), _fill8(v), _fill8(v), _fill8(v), _fill8(v), _fill8(v), _fill8(v),
                _fill8(v))
        return impl


@overload(axpy, jit_options=OPTIONS, inline="always")
def _ov_axpy(t, v, u):
    n = t.count
    if n == 1:
        def impl(t, v, u):
            return (_axpy8(t[0], v, u[0]),)
        return impl
    if n == 4:
        def impl(t, v, u):
            return (_axpy8(t[0], v, u[0]), _axpy8(t[1], v, u[1]), _axpy8(t[2], v, u[2]),
                _axpy8(t[3], v, u[3]))
        return impl
    if n == 8:
        def impl(t, v, u):
            return (
                _axpy8(t[0], v, u[0]), _axpy8(t[1], v, u[1]), _axpy8(t[2], v, u[2]),
                _axpy8(t[3], v, u[3]), _axpy8(t[4], v, u[4]), _axpy8(t[5], v, u[5]),
                _axpy8(t[6], v, u[6]), _axpy8(t[7], v, u[7]))
        return impl


@overload(scale, jit_options=OPTIONS, inline="always")
def _ov_scale(v, u):
    n = u.count
    if n == 1:
        def impl(v, u):
            return (_scale8(v, u[0]),)
        return impl
    if n == 4:
        def impl(v, u):
            return (_scale8(v, u[0]), _scale8(v, u[1]), _scale8(v, u[2]), _scale8(v, u[3]))
        return impl
    if n == 8:
        def impl(v, u):
            return (
                _scale8(v, u[0]), _scale8(v, u[1]), _scale8(v, u[2]), _scale8(v, u[3]),
                _scale8(v, u[4]), _scale8(v, u[5]), _scale8(v, u[6]), _scale8(v, u[7]))
        return impl


@overload(lin2, jit_options=OPTIONS, inline="always")
def _ov_lin2(a, u, b, w):
    n = u.count
    if n == 1:
        def impl(a, u, b, w):
            return (_lin28(a, u[0], b, w[0]),)
        return impl
    if n == 4:
        def impl(a, u, b, w):
            return (_lin28(a, u[0], b, w[0]), _lin28(a, u[1], b, w[1]), _lin28(a, u[2], b, w[2]),
                _lin28(a, u[3], b, w[3]))
        return impl
    if n == 8:
        def impl(a, u, b, w):
            return (
                _lin28(a, u[0], b, w[0]), _lin28(a, u[1], b, w[1]), _lin28(a, u[2], b, w[2]),
                _lin28(a, u[3], b, w[3]), _lin28(a, u[4], b, w[4]), _lin28(a, u[5], b, w[5]),
                _lin28(a, u[6], b, w[6]), _lin28(a, u[7], b, w[7]))
        return impl


@overload(sub, jit_options=OPTIONS, inline="always")
def _ov_sub(t, u):
    n = t.count
    if n == 1:
        def impl(t, u):
            return (_sub8(t[0], u[0]),)
        return impl
    if n == 4:
        def impl(t, u):
            return (_sub8(t[0], u[0]), _sub8(t[1], u[1]), _sub8(t[2], u[2]), _sub8(t[3], u[3]))
        return impl
    if n == 8:
        def impl(t, u):
            return (
                _sub8(t[0], u[0]), _sub8(t[1], u[1]), _sub8(t[2], u[2]), _sub8(t[3], u[3]),
                _sub8(t[4], u[4]), _sub8(t[5], u[5]), _sub8(t[6], u[6]), _sub8(t[7], u[7]))
        return impl


@overload(minimum, jit_options=OPTIONS, inline="always")
def _ov_minimum(t, u):
    n = t.count
    if n == 1:
        def impl(t, u):
            return (_min8(t[0], u[0]),)
        return impl
    if n == 4:
        def impl(t, u):
            return (_min8(t[0], u[0]), _min8(t[1], u[1]), _min8(t[2], u[2]), _min8(t[3], u[3]))
        return impl
    if n == 8:
        def impl(t, u):
            return (
                _min8(t[0], u[0]), _min8(t[1], u[1]), _min8(t[2], u[2]), _min8(t[3], u[3]),
                _min8(t[4], u[4]), _min8(t[5], u[5]), _min8(t[6], u[6]), _min8(t[7], u[7]))
        return impl


@overload(maximum, jit_options=OPTIONS, inline="always")
def _ov_maximum(t, u):
    n = t.count
    if n == 1:
        def impl(t, u):
            return (_max8(t[0], u[0]),)
        return impl
    if n == 4:
        def impl(t, u):
            return (_max8(t[0], u[0]), _max8(t[1], u[1]), _max8(t[2], u[2]), _max8(t[3], u[3]))
        return impl
    if n == 8:
        def impl(t, u):
            return (
                _max8(t[0], u[0]), _max8(t[1], u[1]), _max8(t[2], u[2]), _max8(t[3], u[3]),
                _max8(t[4], u[4]), _max8(t[5], u[5]), _max8(t[6], u[6]), _max8(t[7], u[7]))
        return impl


@overload(unloading, jit_options=OPTIONS, inline="always")
def _ov_unloading(p, f):
    n = f.count
    if n == 1:
        def impl(p, f):
            return (_unload8(p, f[0]),)
        return impl
    if n == 4:
        def impl(p, f):
            return (_unload8(p, f[0]), _unload8(p, f[1]), _unload8(p, f[2]), _unload8(p, f[3]))
        return impl
    if n == 8:
        def impl(p, f):
            return (
                _unload8(p, f[0]), _unload8(p, f[1]), _unload8(p, f[2]), _unload8(p, f[3]),
                _unload8(p, f[4]), _unload8(p, f[5]), _unload8(p, f[6]), _unload8(p, f[7]))
        return impl


@overload(absolute, jit_options=OPTIONS, inline="always")
def _ov_absolute(u):
    n = u.count
    if n == 1:
        def impl(u):
            return (_abs8(u[0]),)
        return impl
    if n == 4:
        def impl(u):
            return (_abs8(u[0]), _abs8(u[1]), _abs8(u[2]), _abs8(u[3]))
        return impl
    if n == 8:
        def impl(u):
            return (
                _abs8(u[0]), _abs8(u[1]), _abs8(u[2]), _abs8(u[3]), _abs8(u[4]), _abs8(u[5]),
                _abs8(u[6]), _abs8(u[7]))
        return impl


@overload(hermite, jit_options=OPTIONS, inline="always")
def _ov_hermite(w, s0, s1, t0, t1):
    n = s0.count
    if n == 1:
        def impl(w, s0, s1, t0, t1):
            return (_hermite8(w, s0[0], s1[0], t0[0], t1[0]),)
        return impl
    if n == 4:
        def impl(w, s0, s1, t0, t1):
            return (_hermite8(w, s0[0], s1[0], t0[0], t1[0]),
                _hermite8(w, s0[1], s1[1], t0[1], t1[1]),
                _hermite8(w, s0[2], s1[2], t0[2], t1[2]), _hermite8(w, s0[3], s1[3], t0[3], t1[3]))
        return impl
    if n == 8:
        def impl(w, s0, s1, t0, t1):
            return (
                _hermite8(w, s0[0], s1[0], t0[0], t1[0]), _hermite8(w, s0[1], s1[1], t0[1], t1[1]),
                _hermite8(w, s0[2], s1[2], t0[2], t1[2]), _hermite8(w, s0[3], s1[3], t0[3], t1[3]),
                _hermite8(w, s0[4], s1[4], t0[4], t1[4]), _hermite8(w, s0[5], s1[5], t0[5], t1[5]),
                _hermite8(w, s0[6], s1[6], t0[6], t1[6]), _hermite8(w, s0[7], s1[7], t0[7], t1[7]))
        return impl
