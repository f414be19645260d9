"""The rigid-track integrator: the paper's coupled equations, stepped by a compiled kernel.

Models
------
``"static"``
    Quasi-static moving loads: K q(t) = F(t), no bridge inertia or damping (the paper's
    "moving constant force analysis").
``"moving_force"``
    M q̈ + C q̇ + K q = F(t) with constant axle forces: by default solved mode by mode, exactly
    for a load linear within a step (`vbi_mc.solve.integrators.exact_modal`); with
    ``method="newmark"`` stepped here like the coupled models.
``"2d"``
    Vehicle-bridge interaction with the contact points on the girder axis (no torsion coupling).
``"3d"``
    Vehicle-bridge interaction with eccentric contact: the rail under an axle moves with v + e·φ
    and the axle force twists the girder by force·e (paper Eqs. 12-19).

A load P on a track with eccentricity e is applied through the element rows of v + e·φ: the force
through the Hermite functions, the torque P·e through the linear torsion functions. In the force
models the torque is included (as in the paper's moving-force comparison); in ``"2d"`` it is not.

Coupled equations (vehicle DOFs z from static equilibrium on rigid, smooth track, bridge in modal
coordinates η with q = Φη, unsprung masses following the rail, wheel-rail force of paper
Eq. 21)::

    F_a = P_a + k_a (S_a z − w_a) + c_a (S_a ż − ẇ_a) − μ_a ẅ_a
    w_a = N_a η + r_a,   ẇ_a = N_a η̇ + v N′_a η + v r′_a,
    ẅ_a = N_a η̈ + 2v N′_a η̇ + v² N″_a η + v² r″_a
    bridge:   η̈ + 2ξω η̇ + ω² η = Σ_a N_aᵀ F_a
    vehicle:  M_v z̈ + C_v ż + K_v z = Σ_a S_aᵀ (k_a w_a + c_a ẇ_a)

N_a is the row of the rail displacement at the axle (so N_aᵀ carries both force and torque), v
the signed axle velocity along x and P_a the static axle load. Newmark's average acceleration
(γ = 1/2, β = 1/4) is applied to the whole coupled system with the matrices of the new time.

The step (`vbi_mc.solve.kernel`) solves the vehicles alone with their banded K̂_v (factorised once),
then the wheel-rail forces of the axles on the bridge from a system of rank equal to their number
(the Woodbury identity: in modal coordinates the bridge's part is diagonal), then the bridge and
the vehicles' correction. The irregularity is interpolated from the profiles inside the step.
The matrices that depend only on where the axles are come per chunk of `CHUNK` steps from
`vbi_mc.solve.coupling` (compiled, as are the irregularity's interpolation weights); no dense system
of the whole coupled size is ever factorised, and the cost per step is linear in the number of
modes, of vehicle DOFs and of profiles.

The bridge modes integrated are chosen by `vbi_mc.solve.modal.ModalBasis` (by default those up
to 200 Hz); the modes left out enter every output through a residual mode, which the recorders
of `vbi_mc.solve.recording` add.
"""

from __future__ import annotations

import copy
from collections import namedtuple

import numba
import numpy as np
import scipy.linalg
import scipy.sparse

from vbi_mc.solve import case_cache, coupling, kernel
from vbi_mc.solve.integrators.base import Integrator, register
from vbi_mc.solve.integrators.exact_modal import ExactModal
from vbi_mc.solve.integrators.quasi_static import QuasiStatic
from vbi_mc.solve.kernel import variants
from vbi_mc.solve.modal import ModalBasis, axle_rows
from vbi_mc.solve.passage import newmark_constants, per_track, smoothstep
from vbi_mc.solve.recording import FullRecorder, PointRecorder


class _Irregularity:
    """The irregularity each coupled axle sees, with a smooth run-in on the approach.

    The vehicles start at rest in static equilibrium on smooth track; the irregularity of each
    track rises from zero over the first half of the approach (in space, from where the leading
    axle starts), so that no axle meets a step and the vehicles reach the bridge in a nearly
    stationary state.

    The profiles are read where they are (no copy per axle or per step): for each chunk of steps
    this gives every coupled axle its grid row, cubic Hermite weights and the run-in window's
    value and slopes at its position; the kernel interpolates r, r′ (and r″ on the bridge) and
    forms q = k·r_w + c·v·r_w′ and μ·v²·r_w″ of the windowed profile r_w = w·r.
    """

    def __init__(self, profiles, bridge, axles, t, approach):
        profiles, self.batch = per_track(profiles, len(bridge.tracks))
        coupled = np.flatnonzero(axles.coupled)
        self.ramp = 0.5 * approach
        x_first = axles.positions(t[[0]])[0]
        x_last = axles.positions(t[[-1]])[0]
        self.slot = np.full(coupled.size, -1, dtype=np.intp)
        self.arrays, self.grids, self.starts = [], [], []
        for i, prof in enumerate(profiles):
            cols = np.flatnonzero(axles.track[coupled] == i)
            if prof is None or cols.size == 0:
                continue
            ids = coupled[cols]
            prof.check_covers(min(x_first[ids].min(), x_last[ids].min()),
                              max(x_first[ids].max(), x_last[ids].max()))
            self.slot[cols] = len(self.arrays)
            self.arrays.append(np.ascontiguousarray(prof.samples, dtype=float))
            self.grids.append((prof.x0, prof.dx, prof.n_points, cols.astype(np.intp)))
            lead = ids[axles.s[ids] == 0] if self.ramp > 0 else ids[:0]
            self.starts.append(np.array([(x_first[a], np.sign(axles.vx[a])) for a in lead],
                                        dtype=float).reshape(-1, 2))
        if not self.arrays:
            self.arrays.append(np.zeros((4, 2, self.batch)))
        k, c, mu, v = (a[coupled] for a in (axles.k, axles.c, axles.mu, axles.vx))
        self.k, self.cv, self.mu_v2 = k, c * v, mu * v * v

    def padded(self, columns):
        """The profile arrays with ``columns`` batch columns (smooth ones added if needed)."""
        extra = columns - self.batch
        if not extra:
            return tuple(self.arrays)
        return tuple(np.concatenate([a, np.zeros(a.shape[:2] + (extra,))], axis=2)
                     for a in self.arrays)

    def chunk(self, x):
        """Grid rows (nc, n), Hermite weights (nc, n, 4), q-window α, β (nc, n, 2) and r″ window
        μv²·(w″, 2w′, w) (nc, n, 3) of the coupled axles at positions x (nc, n)."""
        nc, n = x.shape
        idx = np.zeros((nc, n), dtype=np.intp)
        hw = np.zeros((nc, n, 4))
        win = np.zeros((nc, n, 2))
        gam = np.zeros((nc, n, 3))
        for (x0, dx, n_points, cols), starts in zip(self.grids, self.starts, strict=True):
            _irregularity_weights(np.ascontiguousarray(x), cols, x0, dx, n_points, starts,
                                  self.ramp, self.k, self.cv, self.mu_v2, idx, hw, win, gam)
        return idx, hw, win, gam


@numba.njit(cache=True, nogil=True)
def _irregularity_weights(x, cols, x0, dx, n_points, starts, ramp, k, cv, mv2, idx, hw, win,
                          gam):
    """`_Irregularity.chunk` for the axles ``cols`` of one track, whose profile grid starts at
    x0 with spacing dx; ``starts`` (trains, 2): where each train's leading axle starts and its
    direction. Per step and axle: 5 flops of Hermite weights, a few dozen of window."""
    for i in range(x.shape[0]):
        for c in range(cols.size):
            a = cols[c]
            xs = x[i, a]
            u = (xs - x0) / dx
            j = min(max(int(np.floor(u)), 0), n_points - 2)
            f = u - j
            f2, f3 = f * f, f * f * f
            idx[i, a] = j
            hw[i, a, 0] = 2 * f3 - 3 * f2 + 1
            hw[i, a, 1] = (f3 - 2 * f2 + f) * dx
            hw[i, a, 2] = 3 * f2 - 2 * f3
            hw[i, a, 3] = (f3 - f2) * dx
            w0, w1, w2, w3 = 1.0, 0.0, 0.0, 0.0
            for t in range(starts.shape[0]):   # one run-in per train, where it starts
                sign = starts[t, 1]
                g0, g1, g2, g3 = smoothstep(sign * (xs - starts[t, 0]) / ramp, sign / ramp)
                w0, w1, w2, w3 = (w0 * g0, w1 * g0 + w0 * g1, w2 * g0 + 2 * w1 * g1 + w0 * g2,
                                  w3 * g0 + 3 * w2 * g1 + 3 * w1 * g2 + w0 * g3)
            win[i, a, 0] = k[a] * w0 + cv[a] * w1
            win[i, a, 1] = cv[a] * w0
            gam[i, a, 0] = mv2[a] * w2
            gam[i, a, 1] = 2 * mv2[a] * w1
            gam[i, a, 2] = mv2[a] * w0


class _Vehicles:
    """The coupled trains' DOFs, stacked, with their banded and sparse matrices.

    K̂ = K + a1·C + a0·M is factorised once (banded Cholesky; the DOFs run bogie by bogie, so
    its half-bandwidth is that of the multibody chain, 3 for the KTX); M and C act in CSR form;
    each coupled axle's row of S (the frame above it) has at most two entries. The columns
    K̂⁻¹S_aᵀ and G = S K̂⁻¹ Sᵀ give the response of the vehicles to the bridge under an axle.
    """

    def __init__(self, passages, axles, nm):
        coupled = np.flatnonzero(axles.coupled)
        mats = []
        for i, p in enumerate(passages):
            if p.train.vehicle is not None and axles.coupled[axles.passage == i].any():
                mats.append(p.train.vehicle.matrices)
        self.n = sum(m.n_dof for m in mats)
        n, na = self.n, coupled.size
        self.load = axles.load[coupled]
        self.k, self.c, self.mu = axles.k[coupled], axles.c[coupled], axles.mu[coupled]
        self.kh = self.k + nm["a1"] * self.c
        self.labels = [lab for m in mats for lab in m.labels]
        if not mats:
            self.mass = np.zeros((0, 0))
            self.contact = np.zeros((na, 0))
            self.body_rows = np.zeros((0, 0))
            self.low, self.inv_diag = np.zeros((1, 0)), np.zeros(0)
            self.zt = np.zeros((na, 0))
            self.g_all = np.zeros((na, na))
            damping = self.mass
        else:
            self.mass = scipy.linalg.block_diag(*[m.mass for m in mats])
            damping = scipy.linalg.block_diag(*[m.damping for m in mats])
            stiffness = scipy.linalg.block_diag(*[m.stiffness for m in mats])
            self.contact = scipy.linalg.block_diag(*[m.contact for m in mats])  # (n_cax, nv)
            self.body_rows = scipy.linalg.block_diag(*[m.body_rows for m in mats])
            k_eff = stiffness + nm["a1"] * damping + nm["a0"] * self.mass
            rows, cols = np.nonzero(k_eff)
            w = int(np.abs(rows - cols).max())
            band = np.zeros((w + 1, n))
            for d in range(w + 1):
                band[d, :n - d] = np.diagonal(k_eff, -d)
            self.low = scipy.linalg.cholesky_banded(band, lower=True)
            self.inv_diag = 1.0 / self.low[0]
            self.zt = scipy.linalg.cho_solve(scipy.linalg.cho_factor(k_eff), self.contact.T).T
            self.g_all = self.contact @ self.zt.T
        self.damping = damping
        self.s_idx, self.s_val = _two_entries(self.contact)

    def data(self, slot, n_slots, out_rows):
        """The kernel's view (`kernel.run_chunk` ``veh``): axles by track (``slot``: index of
        each coupled axle's profile among ``n_slots``, -1 for smooth track) and the vehicle
        output rows (dense, over [z; z̈]) in CSR form."""
        m = scipy.sparse.csr_array(self.mass)
        c = scipy.sparse.csr_array(self.damping)

        def csr(a):
            return (a.indptr.astype(np.intp), a.indices.astype(np.intp),
                    np.ascontiguousarray(a.data, dtype=float))

        groups = [np.flatnonzero(slot == k) for k in range(n_slots)]
        by_track = np.concatenate(groups + [np.flatnonzero(slot < 0)]).astype(np.intp)
        start = np.cumsum([0] + [g.size for g in groups]).astype(np.intp)
        return VehicleData(by_track, start, *csr(m), *csr(c), np.ascontiguousarray(self.low),
                           self.inv_diag, self.s_idx, self.s_val, np.ascontiguousarray(self.zt),
                           _spans(self.zt), self.load, self.kh, self.c,
                           csr(scipy.sparse.csr_array(out_rows)))


def _spans(rows):
    """(first, end) of the non-zero entries of every row (end = first when none): the columns
    K̂⁻¹S_aᵀ reach only the DOFs of the vehicles coupled to axle a."""
    span = np.zeros((rows.shape[0], 2), dtype=np.intp)
    for a, row in enumerate(rows):
        nz = np.flatnonzero(row)
        if nz.size:
            span[a] = nz[0], nz[-1] + 1
    return span


def _two_entries(contact):
    """Column indices and values (n, 2) of rows with at most two non-zeros (padded with 0)."""
    n = contact.shape[0]
    idx = np.zeros((n, 2), dtype=np.intp)
    val = np.zeros((n, 2))
    for a in range(n):
        nz = np.flatnonzero(contact[a])
        if nz.size > 2:
            raise ValueError("a contact row of the vehicle has more than two entries")
        idx[a, :nz.size] = nz
        val[a, :nz.size] = contact[a, nz]
    return idx, val


VehicleData = namedtuple("VehicleData", "by_track track_start m_indptr m_indices m_data "
                         "c_indptr c_indices c_data low inv_diag s_idx s_val zt zt_span load kh "
                         "c out_rows")
ChunkData = namedtuple("ChunkData", "n_act act on idx hw win gam m_inv_t as_t ap_t es_t ep_t "
                       "hy_t yt f_const d_const ffd at_rest")
Work = namedtuple("Work", "chunk cm dinv q mr2 zhat f force delta eta")
State = namedtuple("State", "sb pb sv pv")
Output = namedtuple("Output", "eta acc force vehicle")

CHUNK = 128   # steps per chunk: fixed, so that no per-step matrix depends on the batch size


class _Chunk:
    """Where the axles are during a chunk of steps, and the per-step matrices of the coupling.

    Active coupled axles are padded to the largest count in the chunk with all-zero rows; the
    kernel only reads the first ``n_act`` of them at each step.
    """

    def __init__(self, integ, k0, k1, on, elem, rows):
        nc = k1 - k0
        self.k0, self.k1, self.nc = k0, k1, nc
        self.ff = self._force_projection(integ, on, elem, rows)
        coupled = integ.coupled
        onc = on[:, coupled]
        r = int(onc.sum(axis=1).max()) if coupled.size else 0
        order = np.argsort(~onc, axis=1, kind="stable")[:, :r]
        mask = np.take_along_axis(onc, order, axis=1)
        self.r, self.act, self.mask = r, order, mask
        glob = coupled[order]
        steps = np.arange(nc)[:, None]
        self.elem_act = elem[steps, glob]
        self.rows0_act = rows[0][steps, glob] * mask[..., None]
        rows_a = rows[:, steps, glob] * mask[None, :, :, None]
        ffd = np.ascontiguousarray(self.ff * integ.dinv)
        mats = _coupling_matrices(integ, rows_a, self.elem_act, order, mask, ffd)
        self.n0 = mats.pop("n0")               # N in modal coordinates (nc, r, nb)
        act = np.ascontiguousarray(order, dtype=np.intp)
        self.data = ChunkData(mask.sum(axis=1).astype(np.intp), act,
                              np.ascontiguousarray(onc), None, None, None, None, **mats,
                              ffd=ffd, at_rest=int(np.clip(integ.at_rest - k0, 0, nc)))

    def with_irregularity(self, irr):
        """This chunk (its arrays shared, not copied) with the irregularity weights ``irr``
        (grid rows, Hermite weights, q-window and r″ window) of one solve's profiles."""
        out = copy.copy(self)
        out.data = self.data._replace(idx=irr[0], hw=irr[1], win=irr[2], gam=irr[3])
        return out

    def _force_projection(self, integ, on, elem, rows):
        """Modal forces (nc, nb) of the axles that are moving forces (not coupled)."""
        forces = integ.forces
        nc = self.nc
        self.nodal_forces = None      # nodal loads (nc, n_dof) of the force axles, when any
        if not (forces.size and on[:, forces].any()):
            return np.zeros((nc, integ.nb))
        ax, bridge = integ.axles, integ.bridge
        w = rows[0][:, forces] * (ax.load[forces] * on[:, forces])[..., None]
        n_dof = bridge.n_dof
        flat = (np.arange(nc)[:, None, None] * n_dof
                + bridge.element_dofs[elem[:, forces]]).ravel()
        nodal = np.bincount(flat, weights=w.ravel(), minlength=nc * n_dof).reshape(nc, n_dof)
        self.nodal_forces = nodal
        return nodal @ integ.phi


def _coupling_matrices(integ, rows_a, elem_act, order, mask, ffd):
    """The per-step matrices of the Woodbury solve (`vbi_mc.solve.coupling`, which derives them) and
    the rows N of the active axles in modal coordinates (``n0``)."""
    nm, veh = integ.nm, integ.veh
    v = integ.axles.vx[integ.coupled]
    names = ("n0", "m_inv_t", "as_t", "ap_t", "es_t", "ep_t", "hy_t", "yt", "f_const",
             "d_const")
    mats = coupling.coupling_matrices(
        np.ascontiguousarray(rows_a), np.ascontiguousarray(elem_act, dtype=np.intp),
        integ.phi_el, np.ascontiguousarray(order, dtype=np.intp), np.ascontiguousarray(mask),
        veh.k, veh.c, veh.mu, v, veh.g_all, nm["a0"], nm["a1"], integ.dinv, integ.c_modal,
        ffd)
    return dict(zip(names, mats, strict=True))


@register
class RigidTrack(Integrator):
    """The paper's model: the wheelsets follow the rail (see the module docstring)."""

    name = "rigid"

    @classmethod
    def start(cls, request):
        if request.contact is not None:
            raise ValueError("contact applies to a ballasted track (track='ballasted')")
        if request.model == "moving_force" and request.method != "newmark":
            return ExactModal.start(request)
        basis = ModalBasis(request.bridge, request.modes, request.n_modes,
                           request.static_correction)
        t = request.time_grid()
        axles = request.axles()
        if request.model == "static":
            return QuasiStatic(request.bridge, request.passages, axles, t, request.model,
                               request.dt)
        return cls(request.bridge, request.passages, axles, t, request.model,
                   request.profiles, request.approach, basis)

    def recorder(self, store):
        return FullRecorder() if store is None else PointRecorder(store)

    def __init__(self, bridge, passages, axles, t, model, profiles, approach, basis):
        self.bridge, self.passages, self.axles, self.t, self.model = (
            bridge, passages, axles, t, model)
        self.dt = t[1] - t[0]
        self.nm = newmark_constants(self.dt)
        nm = self.nm
        self.basis = basis
        self.phi = basis.shapes
        self.nb = basis.n
        self.c_modal = basis.c_modal
        self.dinv = 1.0 / (basis.omega**2 + nm["a1"] * self.c_modal + nm["a0"])
        self.phi_el = self.phi[bridge.element_dofs]          # (n_el, 6, nb)
        self.veh = _Vehicles(passages, axles, nm)
        self.coupled = np.flatnonzero(axles.coupled)
        self.forces = np.flatnonzero(~axles.coupled)
        self.irr = None
        if profiles is not None:
            self.irr = _Irregularity(profiles, bridge, axles, t, approach)
        self.batch = 1 if self.irr is None else self.irr.batch
        self.consts = (nm["a0"], 2 * nm["a1"], 2 * nm["a0"] + nm["a1"] * nm["a2"], nm["a2"])
        # until the first axle reaches it the bridge is exactly at rest: every channel is 0,
        # as recorded at step 0, and the step need not compute them (a long approach)
        loaded = axles.on_bridge(axles.positions(t)).any(axis=1)
        self.at_rest = int(np.argmax(loaded)) if loaded.any() else t.size

    def chunks(self):
        """The chunks in order, with where the axles are, their rows and irregularity weights.

        What does not depend on the profiles is computed once per case and process
        (`vbi_mc.solve.case_cache`): a later solve of the same case reads it."""
        ax, nt, coupled = self.axles, self.t.size, self.coupled
        ent = case_cache.entry(self.case_key() if case_cache.enabled() else None)
        for i, k0 in enumerate(range(0, nt, CHUNK)):
            k1 = min(nt, k0 + CHUNK)
            x = ax.positions(self.t[k0:k1])

            def make(k0=k0, k1=k1, x=x):
                on = ax.on_bridge(x)
                elem, rows = axle_rows(self.bridge, ax, x, on)
                return _Chunk(self, k0, k1, on, elem, rows)

            layout = case_cache.chunk(ent, i, make)
            if self.irr is not None:
                irr = self.irr.chunk(x[:, coupled])
            else:
                n = (k1 - k0, coupled.size)
                irr = (np.zeros(n, dtype=np.intp), np.zeros(n + (4,)), np.zeros(n + (2,)),
                       np.zeros(n + (3,)))
            yield layout.with_irregularity(irr)

    def case_key(self):
        """The digest of everything the chunks are computed from but the profiles: time grid,
        axles, bridge geometry, modes, vehicles' coupling and Newmark constants."""
        b, veh = self.bridge, self.veh
        return case_cache.digest(
            "rigid", CHUNK, self.model, self.t, vars(self.axles), b.nodes, b.element_lengths,
            b.element_dofs, b.n_dof, b.n_elements, self.phi, self.dinv, self.c_modal,
            veh.k, veh.c, veh.mu, veh.g_all, self.nm["a0"], self.nm["a1"], self.at_rest)

    def run(self, recorder, width=None):
        """Integrate chunk by chunk; the recorder takes each chunk's outputs (B columns).

        Tiles of ``width`` lanes (default `kernel.tile_width`); wide tiles whose compiled
        variant is not ready, and may not be compiled now, give way to 8-lane ones
        (`vbi_mc.solve.kernel.variants`: the results are the same)."""
        nb, nv, na, batch = self.nb, self.veh.n, self.coupled.size, self.batch
        width = kernel.tile_width(batch) if width is None else width
        tiles = -(-batch // width)
        padded = tiles * width
        like = kernel.like(width)
        full = recorder.keeps_everything
        slot = np.full(na, -1, dtype=np.intp) if self.irr is None else self.irr.slot
        profiles = (np.zeros((4, 2, padded)),) if self.irr is None else self.irr.padded(padded)
        veh = self.veh.data(slot, len(profiles), recorder.vehicle_rows(self))
        self.slot, self.width, self.padded = slot, width, padded
        st = State(*(np.zeros((tiles, n, width)) for n in (nb, nb, nv, nv)))
        scratch = dict(q=na, mr2=na, zhat=nv, f=na, force=na, delta=na, eta=nb)
        scratch = {k: np.zeros((n, width)) for k, n in scratch.items()}
        n_out = veh.out_rows[0].size - 1 if full else 3
        steps = CHUNK if full else 1      # a point recording takes the modes' values in the step
        out = Output(np.zeros((steps, nb, padded)), np.zeros((steps, nb, padded)),
                     np.zeros((CHUNK, na, padded)), np.zeros((CHUNK, n_out, padded)))
        recorder.begin(self)
        for ch in self.chunks():
            ws = Work(ch.data, self.c_modal, self.dinv, **scratch)
            if ch.k0 == 0:
                self._initial(ch, veh, st, out, profiles, full)
            channels = recorder.chunk_begin(ch, out)
            args = (ws, veh, st, Output(*(kernel.by_tile(a, width) for a in out)),
                    1 if ch.k0 == 0 else 0, tuple(_read_only(kernel.by_tile(a, width))
                                                  for a in profiles),
                    self.consts, full, channels, like)
            if ch.k0 == 0 and not variants.check(args, width):
                return self.run(recorder, kernel.WIDTHS[0])     # begins the recorder anew
            with kernel.compiled():
                kernel.run_chunk(*args)
            nc = ch.nc
            recorder.chunk_end(ch, Output(*(a[:nc, :, :batch] for a in out)))
        return recorder.finish()

    def _initial(self, ch, veh, st, out, profiles, full):
        """State at rest; accelerations at the first step from the equations of motion."""
        data, vb = ch.data, self.veh
        q0, mu_r2 = _rail_at_first_step(data, self.slot, profiles)
        f0 = vb.load[:, None] - q0 - mu_r2
        n = int(data.n_act[0])
        act = data.act[0, :n]
        n0 = ch.n0[0, :n]
        mass_b = np.eye(self.nb) + n0.T @ (vb.mu[act, None] * n0)
        eta_acc = _columnwise(mass_b, ch.ff[0][:, None] + n0.T @ f0[act])
        force = f0[act] - vb.mu[act, None] * (n0 @ eta_acc)
        z_acc = np.zeros((vb.n, q0.shape[1]))
        if vb.n:
            z_acc = _columnwise(vb.mass, vb.contact.T @ q0)
        st.pb[:] = kernel.tile_major(eta_acc, st.pb.shape[2])
        st.pv[:] = kernel.tile_major(z_acc, st.pv.shape[2])
        out.eta[0] = 0.0
        out.acc[0] = eta_acc
        if full:
            out.force[0] = f0
            out.force[0, act] = force
        else:
            out.force[0, :n] = force
        rows = scipy.sparse.csr_array((veh.out_rows[2], veh.out_rows[1], veh.out_rows[0]),
                                      shape=(veh.out_rows[0].size - 1, 2 * vb.n))
        y = rows @ np.concatenate([np.zeros_like(z_acc), z_acc])
        if full:
            out.vehicle[0] = y
        else:
            load = vb.load[act, None]
            out.vehicle[0, 0] = force.min(axis=0) if n else np.inf
            out.vehicle[0, 1] = ((load - force) / load).max(axis=0) if n else -np.inf
            out.vehicle[0, 2] = np.abs(y).max(axis=0) if y.shape[0] else 0.0


def _read_only(a):
    """A read-only view: the step only reads the profiles, and one array type whether they are
    the caller's or a worker's memory-mapped copy saves a compiled variant."""
    view = a.view()
    view.flags.writeable = False
    return view


def _columnwise(a, b):
    """a⁻¹·b solved column by column (one LU factorisation), so that no column's result
    depends on how many columns there are."""
    lu = scipy.linalg.lu_factor(a)
    return np.stack([scipy.linalg.lu_solve(lu, b[:, j]) for j in range(b.shape[1])], axis=1)


def _rail_at_first_step(data, slot, profiles):
    """q = k·r_w + c·v·r_w′ and μ·v²·r_w″ (coupled axles, B) at chunk step 0, as in the kernel."""
    na, batch = slot.size, profiles[0].shape[2]
    q, mu_r2 = np.zeros((na, batch)), np.zeros((na, batch))
    for a in np.flatnonzero(slot >= 0):
        s, j, w = profiles[slot[a]], data.idx[0, a], data.hw[0, a]
        r = [(w[0] * s[d, j] + w[1] * s[d + 1, j]) + (w[2] * s[d, j + 1] + w[3] * s[d + 1, j + 1])
             for d in range(3)]
        alpha, beta = data.win[0, a]
        g = data.gam[0, a]
        q[a] = alpha * r[0] + beta * r[1]
        mu_r2[a] = (g[0] * r[0] + g[1] * r[1]) + g[2] * r[2]
    return q, mu_r2


