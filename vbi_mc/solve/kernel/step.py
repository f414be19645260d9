"""The compiled time step of the coupled vehicle-bridge equations (numba).

`run_chunk` advances a batch of track profiles through a chunk of Newmark steps (average
acceleration, γ = 1/2, β = 1/4) of the equations in the module docstring of
`vbi_mc.solve.integrators.rigid`. The per-step matrices that depend on where the axles are (but
not on the profiles) come prepared from `vbi_mc.solve.coupling` through the integrator; this
module does the per-profile arithmetic, at each step:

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

The batch is processed in tiles of W profiles (`vbi_mc.solve.kernel.lanes`, which also says why
a profile's result does not depend on the tile, its width, the batch or its size); what each step
records is in `vbi_mc.solve.kernel.rows`.
"""

from __future__ import annotations

from vbi_mc.solve.kernel.lanes import (
    EIGHT,
    axpy,
    fill,
    get,
    get3,
    hermite,
    jit,
    lin2,
    put,
    put3,
    scale,
    sub,
)
from vbi_mc.solve.kernel.rows import channels, record, record_peaks
from vbi_mc.solve.kernel.tile_products import band_solve, csr, gemm, gemm_rows

# ----------------------------------------------------------------------------- the step
#
# Arrays are taken out of the argument tuples once per chunk (`run_chunk`) and passed down
# explicitly: each extraction from a tuple costs a reference-count increment and decrement,
# which inside the per-axle loops would cost more than the arithmetic.


@jit
def _irregularity(q, mr2, idx, hw, win, gam, on, order, start, i, tile, profiles, full, like):
    """q = k·r_w + c·v·r_w′ of every coupled axle and μ·v²·r_w″ of those on the bridge (of all
    when ``full``), for one tile of profiles; r_w = w·r is the windowed profile.

    ``order`` lists the coupled axles track by track (``start`` delimits the tracks with
    profiles; the axles on smooth track come last); ``idx``, ``hw`` give each axle's grid row
    and Hermite weights, ``win`` the coefficients (k·w + c·v·w′, c·v·w) of r and r′ in q, ``gam``
    those μv²·(w″, 2w′, w) of r, r′, r″ in μv²r_w″.
    """
    zero = fill(0.0, like)
    for e in range(start[start.size - 1], order.size):
        a = order[e]
        put(q, a, 0, zero)
        put(mr2, a, 0, zero)
    zero8 = fill(0.0, EIGHT)
    slot = 0
    for s in profiles:
        for e in range(start[slot], start[slot + 1]):
            a = order[e]
            j = idx[i, a]
            w = (hw[i, a, 0], hw[i, a, 1], hw[i, a, 2], hw[i, a, 3])
            bridge = full or on[i, a]
            for h in range(0, 8 * len(like), 8):
                d0, d1 = get3(s, 0, j, tile, EIGHT, h), get3(s, 1, j, tile, EIGHT, h)
                d2, e0 = get3(s, 2, j, tile, EIGHT, h), get3(s, 0, j + 1, tile, EIGHT, h)
                e1, e2 = get3(s, 1, j + 1, tile, EIGHT, h), get3(s, 2, j + 1, tile, EIGHT, h)
                u0 = hermite(w, d0, d1, e0, e1)
                u1 = hermite(w, d1, d2, e1, e2)
                put(q, a, h, axpy(scale(win[i, a, 0], u0), win[i, a, 1], u1))
                if bridge:
                    u2 = hermite(w, d2, get3(s, 3, j, tile, EIGHT, h), e2,
                                  get3(s, 3, j + 1, tile, EIGHT, h))
                    put(mr2, a, h, axpy(axpy(scale(gam[i, a, 0], u0), gam[i, a, 1], u1),
                                        gam[i, a, 2], u2))
                else:
                    put(mr2, a, h, zero8)
        slot += 1


@jit
def _rail_force(a, q, mr2, axle, z, sv, like):
    """P + k̂·S_a·z − c·S_a·s_v − q − μv²r″ of axle a: its wheel-rail force given z.

    ``axle`` = (S indices, S values, P, k̂, c) of the coupled axles.
    """
    s_idx, s_val, load, kh, c = axle
    j0, j1 = s_idx[a, 0], s_idx[a, 1]
    v0, v1 = s_val[a, 0], s_val[a, 1]
    sz = axpy(scale(v0, get(z, j0, like, 0)), v1, get(z, j1, like, 0))
    ss = axpy(scale(v0, get(sv, j0, like, 0)), v1, get(sv, j1, like, 0))
    f = axpy(axpy(fill(load[a], like), kh[a], sz), -c[a], ss)
    return sub(sub(f, get(q, a, like, 0)), get(mr2, a, like, 0))


@jit
def _vehicle_alone(zhat, q, m_csr, c_csr, s_idx, s_val, low, inv_diag, sv, pv, like):
    """ẑ = K̂_v⁻¹(M_v p_v + C_v s_v + Sᵀq)."""
    csr(zhat, m_csr[0], m_csr[1], m_csr[2], pv, False, like)
    csr(zhat, c_csr[0], c_csr[1], c_csr[2], sv, True, like)
    for a in range(q.shape[0]):
        u = get(q, a, like, 0)
        for e in range(2):
            v = s_val[a, e]
            if v != 0.0:
                j = s_idx[a, e]
                put(zhat, j, 0, axpy(get(zhat, j, like, 0), v, u))
    band_solve(zhat, low, inv_diag, like)


@jit
def _coupling(force, delta, f, mats, i, n, sb, pb, like):
    """Wheel-rail forces F and suspension inputs δ (rows < n) of the axles on the bridge.

    ``mats`` = (f_const, d_const, M⁻ᵀ, Ã_sᵀ, Ã_pᵀ, E_sᵀ, E_pᵀ, (HY)ᵀ) of the chunk.
    """
    f_const, d_const, m_inv_t, as_t, ap_t, es_t, ep_t, hy_t = mats
    nm = sb.shape[0]
    for j in range(n):
        put(force, j, 0, fill(f_const[i, j], like))
        put(delta, j, 0, fill(d_const[i, j], like))
    gemm(force, m_inv_t, i, n, n, f, like)
    gemm(force, as_t, i, nm, n, sb, like)
    gemm(force, ap_t, i, nm, n, pb, like)
    gemm(delta, es_t, i, nm, n, sb, like)
    gemm(delta, ep_t, i, nm, n, pb, like)
    gemm(delta, hy_t, i, n, n, force, like)


@jit
def _bridge(eta, ffd, cm, dinv, yt, force, i, n, sb, pb, like):
    """η = D⁻¹(p_b + c_m s_b) + D⁻¹F_forces + Σ_j (D⁻¹N_jᵀ)F_j."""
    for m in range(eta.shape[0]):
        t = axpy(get(pb, m, like, 0), cm[m], get(sb, m, like, 0))
        put(eta, m, 0, axpy(fill(ffd[i, m], like), dinv[m], t))
    gemm(eta, yt, i, n, eta.shape[0], force, like)


@jit
def _newmark(s, p, u, k1, k2, k3, like):
    """Next history vectors of a tile: p ← k2·u − k3·s − p, s ← k1·u − s."""
    for m in range(u.shape[0]):
        for h in range(0, 8 * len(like), 8):
            um, sm = get(u, m, EIGHT, h), get(s, m, EIGHT, h)
            put(p, m, h, sub(lin2(k2, um, k3, sm), get(p, m, EIGHT, h)))
            put(s, m, h, lin2(k1, um, 1.0, sm))



@jit
def _record_forces(out_force, i, tile, n, act, on, force, full, q, mr2, axle, z, sv, like):
    """Wheel-rail forces of the axles on the bridge (and, when ``full``, of the others)."""
    if full:
        for a in range(on.shape[1]):
            if not on[i, a]:
                put3(out_force, i, a, tile, 0, _rail_force(a, q, mr2, axle, z, sv, like))
        for j in range(n):
            put3(out_force, i, act[i, j], tile, 0, get(force, j, like, 0))
    else:
        for j in range(n):
            put3(out_force, i, j, tile, 0, get(force, j, like, 0))


@jit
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
        (`record_peaks`).
    rec : recording.Channels
        Without ``full_forces``: the channels kept (`channels`); their values at each step go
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
                put(f, j, 0, _rail_force(act[i, j], q, mr2, axle, zhat, sv, like))
            _coupling(force, delta, f, mats, i, n, sb, pb, like)
            _bridge(eta, ch.ffd, ws.cm, ws.dinv, ch.yt, force, i, n, sb, pb, like)
            gemm_rows(zhat, veh.zt, veh.zt_span, act, i, n, delta, like)     # ẑ becomes z
            if full_forces:
                record(out, i, t, eta, pb, z, pv, a0, veh.out_rows, like)
            else:
                if i >= ch.at_rest:
                    channels(rows_t, residual, targets, buffers, rec.s[t], rec.p[t], i, t, n,
                              eta, pb, force, consts, like)
                record_peaks(out.vehicle, i, t, n, act, veh.load, force, veh.out_rows, z, pv,
                              a0, like)
            _record_forces(out.force, i, t, n, act, on, force, full_forces, q, mr2, axle, z,
                           sv, like)
            _newmark(sb, pb, eta, k1, k2, k3, like)
            _newmark(sv, pv, z, k1, k2, k3, like)
