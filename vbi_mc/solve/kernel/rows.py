"""The output rows of the compiled step: what it records at each step, and the recording outside it.

Inside the step (`vbi_mc.solve.kernel.step.run_chunk`), per tile: `record` (a full recording:
the bridge state and the vehicle output rows), `channels` (a point recording: the kept modes'
part of each output row plus the residual mode, into the store's histories and extremes) and
`record_peaks` (the vehicles' peaks). Outside it: `point_rows` records a run's first step (the
state at rest) the way `channels` records the others, `residual_mode` adds the residual mode to
a full recording's outputs, `residual_coefficients` gives its static part per unit axle force,
and `extremes` takes running extremes of recorded histories.
"""

from __future__ import annotations

import numpy as np

from vbi_mc.solve.kernel.lanes import (
    EIGHT,
    absolute,
    axpy,
    fill,
    get,
    get3,
    jit,
    lin2,
    maximum,
    minimum,
    put,
    put3,
    scale,
    sub,
    unloading,
)
from vbi_mc.solve.kernel.tile_products import gemm


@jit
def record(out, i, tile, eta, pb, z, pv, a0, rows, like):
    """The step's bridge state and vehicle output rows (CSR over [z; z̈]) into ``out``."""
    out_eta, out_acc, _, out_vehicle = out
    for m in range(eta.shape[0]):
        u = get(eta, m, like, 0)
        put3(out_eta, i, m, tile, 0, u)
        put3(out_acc, i, m, tile, 0, lin2(a0, u, 1.0, get(pb, m, like, 0)))
    indptr, indices, data = rows
    for r in range(indptr.size - 1):
        put3(out_vehicle, i, r, tile, 0, _csr_row(indptr, indices, data, r, z, pv, a0, like))


@jit
def channels(rows_t, residual, targets, buffers, s, p, i, tile, n, eta, pb, force, consts, like):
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
    zero = fill(0.0, like)
    for m in range(nb):
        put(acc, m, 0, lin2(a0, get(eta, m, like, 0), 1.0, get(pb, m, like, 0)))
    for r in range(n_disp + n_acc):
        put(y, r, 0, zero)
    gemm(y, disp_t, 0, nb, n_disp, eta, like)
    gemm(y, acc_t, 0, nb, n_acc, acc, like, n_disp)
    n_rho = coef_t.shape[2]
    if n_rho:
        for q in range(n_rho):
            put(ys, q, 0, fill(ys0[i, q], like))
        gemm(ys, coef_t, i, n, n_rho, force, like)
        inv = 1.0 / (a0 + 0.5 * k1 * c + k)
        for q in range(n_rho):
            # a displacement row gets the oscillator's u, an acceleration row a0·u − p
            wu, wp = (1.0, 0.0) if q < n_disp else (a0, 1.0)
            sq, pq = get(s, q, like, 0), get(p, q, like, 0)
            u = scale(inv, axpy(axpy(pq, c, sq), k, get(ys, q, like, 0)))
            put(y, q, 0, axpy(get(y, q, like, 0), 1.0, lin2(wu, u, wp, pq)))
            put(p, q, 0, sub(lin2(k2, u, k3, sq), pq))
            put(s, q, 0, lin2(k1, u, 1.0, sq))
    for r in range(n_disp + n_acc):
        h, e = hist_at[r], peak_at[r]
        if h >= 0:
            put3(hist, k0 + i, h, tile, 0, get(y, r, like, 0))
        if e >= 0:
            for o in range(0, 8 * len(like), 8):
                v = get(y, r, EIGHT, o)
                put3(high, 0, e, tile, o, maximum(get3(high, 0, e, tile, EIGHT, o), v))
                put3(low, 0, e, tile, o, minimum(get3(low, 0, e, tile, EIGHT, o), v))


@jit
def _csr_row(indptr, indices, data, r, z, pv, a0, like):
    """Row r of a CSR matrix over the stacked [z; z̈] times the tile (z̈ = a0·z − p_v)."""
    nv = z.shape[0]
    t = fill(0.0, like)
    for k in range(indptr[r], indptr[r + 1]):
        j = indices[k]
        if j < nv:
            u = get(z, j, like, 0)
        else:
            u = lin2(a0, get(z, j - nv, like, 0), 1.0, get(pv, j - nv, like, 0))
        t = axpy(t, data[k], u)
    return t


@jit
def record_peaks(out_vehicle, i, tile, n, act, load, force, rows, z, pv, a0, like):
    """Smallest wheel-rail force and largest unloading (P − F)/P of the axles on the bridge
    (±inf when none is), and the largest |vehicle output row| (the car-body accelerations),
    into rows 0, 1, 2 of ``out_vehicle``."""
    low, high = fill(np.inf, like), fill(-np.inf, like)
    for j in range(n):
        f = get(force, j, like, 0)
        low = minimum(low, f)
        high = maximum(high, unloading(load[act[i, j]], f))
    indptr, indices, data = rows
    peak = fill(0.0, like)
    for r in range(indptr.size - 1):
        peak = maximum(peak, absolute(_csr_row(indptr, indices, data, r, z, pv, a0, like)))
    put3(out_vehicle, i, 0, tile, 0, low)
    put3(out_vehicle, i, 1, tile, 0, high)
    put3(out_vehicle, i, 2, tile, 0, peak)



@jit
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


@jit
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


@jit
def put_column(y, hist_rows, hist_at, peak_rows, peak_at, hist, high, low, b):
    """Column b of a recording from its channel values y (n, rows), in one pass: row
    hist_rows[k] into hist[:, hist_at[k], b], holding its last value after step n − 1 (the
    record is longer when other columns' simulations are), row peak_rows[k] into the running
    high[peak_at[k], b] and low[peak_at[k], b]."""
    n = y.shape[0]
    for i in range(n):
        yi = y[i]
        for k in range(hist_rows.size):
            hist[i, hist_at[k], b] = yi[hist_rows[k]]
        for k in range(peak_rows.size):
            v = yi[peak_rows[k]]
            m = peak_at[k]
            high[m, b] = max(high[m, b], v)
            low[m, b] = min(low[m, b], v)
    for i in range(n, hist.shape[0]):
        for k in range(hist_rows.size):
            hist[i, hist_at[k], b] = y[n - 1, hist_rows[k]]


@jit
def point_rows(y, first, coef, ys0, force, s, p, k, c, consts, start, on_acc, k0, hist, hist_at,
               high, low, peak_at, tmp):
    """Channel values of some steps finished in one pass: the residual mode added (as
    `residual_mode`, when ``coef`` has rows) and each row put where it belongs. The point
    recording uses it for a run's first step, the state at rest; `channels` does the others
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


@jit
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
