"""Products of a matrix and a tile of profiles (numba), built on the lane helpers of
`vbi_mc.solve.kernel.lanes`: ``gemm`` (a step's dense matrix, stored transposed), ``gemm_rows``
(gathered rows of a dense matrix over their non-zero spans), ``csr`` (a sparse matrix) and
``band_solve`` (a banded Cholesky factor). Each output row is summed in registers in a fixed
order, so a lane's result does not depend on the tile width.
"""

from __future__ import annotations

from vbi_mc.solve.kernel.lanes import axpy, fill, get, jit, put, scale


@jit
def gemm(out, mats, i, m, n, x, like, o=0):
    """out[o + j] += Σ_{k<m} mats[i, k, j]·x[k] (j < n): step i's matrix (stored transposed)
    times a tile. Each output row is summed in registers over k (in increasing k), then stored
    once. Indexing ``mats`` in place, not through a view, keeps reference counting out of the
    step."""
    for j in range(n):
        t = get(out, o + j, like, 0)
        for k in range(m):
            t = axpy(t, mats[i, k, j], get(x, k, like, 0))
        put(out, o + j, 0, t)


@jit
def gemm_rows(out, rows, span, act, i, n, x, like):
    """out[m] += Σ_{k<n} rows[a, m]·x[k], a = act[i, k]: gathered rows of a dense matrix times a
    tile, each row over its non-zero span ``span[a]`` = (first, end), summed in increasing k."""
    lo, hi = out.shape[0], 0
    for k in range(n):
        a = act[i, k]
        lo, hi = min(lo, span[a, 0]), max(hi, span[a, 1])
    for m in range(lo, hi):
        t = get(out, m, like, 0)
        for k in range(n):
            a = act[i, k]
            if span[a, 0] <= m < span[a, 1]:
                t = axpy(t, rows[a, m], get(x, k, like, 0))
        put(out, m, 0, t)


@jit
def csr(out, indptr, indices, data, x, accumulate, like):
    """out (=|+=) A·x for A in CSR form and a tile x."""
    for i in range(out.shape[0]):
        t = get(out, i, like, 0) if accumulate else fill(0.0, like)
        for k in range(indptr[i], indptr[i + 1]):
            t = axpy(t, data[k], get(x, indices[k], like, 0))
        put(out, i, 0, t)


@jit
def band_solve(x, low, inv_diag, like):
    """Solve L·Lᵀ·x = b in place for a tile; ``low[k, j] = L[j + k, j]``, inv_diag = 1/L[j, j]."""
    n = x.shape[0]
    w = low.shape[0] - 1
    for i in range(n):
        t = get(x, i, like, 0)
        for k in range(1, min(w, i) + 1):
            v = low[k, i - k]
            if v != 0.0:
                t = axpy(t, -v, get(x, i - k, like, 0))
        put(x, i, 0, scale(inv_diag[i], t))
    for i in range(n - 1, -1, -1):
        t = get(x, i, like, 0)
        for k in range(1, min(w, n - 1 - i) + 1):
            v = low[k, i]
            if v != 0.0:
                t = axpy(t, -v, get(x, i + k, like, 0))
        put(x, i, 0, scale(inv_diag[i], t))
