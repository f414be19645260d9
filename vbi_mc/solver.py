"""Moving-load and vehicle-bridge interaction analyses (paper Sections 3.3-4); `simulate`.

Models
------
``"static"``
    Quasi-static moving loads: K q(t) = F(t), no bridge inertia or damping (the paper's
    "moving constant force analysis").
``"moving_force"``
    M q̈ + C q̇ + K q = F(t) with constant axle forces.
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

Each step eliminates the vehicle (its effective matrix is constant, factorised once) and solves
the bridge with the Woodbury identity: in modal coordinates the constant part is diagonal and the
axles on the bridge add a correction of rank equal to their number. The cost per step is then
linear in the number of bridge modes and of profiles in the batch, and no dense system of the
whole coupled size is ever factorised.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from . import elements
from .bridge import Bridge
from .response import Response
from .track import TrackProfile
from .units import G
from .vehicles import Train

MODELS = ("static", "moving_force", "2d", "3d")
GAMMA, BETA = 0.5, 0.25

DEFAULT_APPROACH = 100.0  # m of irregular rigid track before the bridge when profiles are given
DEFAULT_RUN_OUT = 0.5     # s simulated after the last axle has left the bridge


@dataclass(frozen=True)
class Passage:
    """One train crossing the bridge.

    Parameters
    ----------
    train : Train
    speed_kmh : float
        Constant speed in km/h (> 0).
    track : int
        Index into ``bridge.tracks``.
    direction : {+1, -1}
        +1 runs from x = 0 towards x = L, -1 from x = L towards 0.
    entry_time : float
        Time in s at which the leading axle reaches the bridge end it enters by. The paper's
        second train enters after the first has travelled dx: ``entry_time = dx / v``.
    """

    train: Train
    speed_kmh: float
    track: int = 0
    direction: int = 1
    entry_time: float = 0.0

    def __post_init__(self):
        if not isinstance(self.train, Train):
            raise ValueError(f"Passage.train must be a Train, got {type(self.train).__name__}")
        v = float(self.speed_kmh)
        if not math.isfinite(v) or v <= 0 or v > 1000:
            raise ValueError(f"speed_kmh = {self.speed_kmh!r} is not allowed: a speed "
                             "0 < v <= 1000 km/h")
        object.__setattr__(self, "speed_kmh", v)
        if self.direction not in (1, -1):
            raise ValueError(f"direction = {self.direction!r} is not allowed: +1 or -1")
        t = float(self.entry_time)
        if not math.isfinite(t):
            raise ValueError(f"entry_time = {self.entry_time!r} must be finite (s)")
        object.__setattr__(self, "entry_time", t)

    @property
    def speed(self):
        """Speed in m/s."""
        return self.speed_kmh / 3.6


def newmark_constants(dt, gamma=GAMMA, beta=BETA):
    """The usual a0..a7 of Newmark's method in effective-stiffness form."""
    return dict(a0=1 / (beta * dt * dt), a1=gamma / (beta * dt), a2=1 / (beta * dt),
                a3=1 / (2 * beta) - 1, a4=gamma / beta - 1, a5=dt / 2 * (gamma / beta - 2),
                a6=dt * (1 - gamma), a7=gamma * dt)


# ----------------------------------------------------------------------------- set-up


class _Axles:
    """All axles of all passages, flattened, with their kinematics."""

    def __init__(self, bridge: Bridge, passages, model):
        rows = []
        for p, passage in enumerate(passages):
            ecc = bridge.track_eccentricity(passage.track)
            if model == "2d":
                ecc = 0.0
            coupled = model in ("2d", "3d") and passage.train.vehicle is not None
            tr = passage.train
            n = tr.n_axles
            if coupled:
                veh = tr.vehicle
                k, c, mu = veh.primary_stiffness, veh.primary_damping, veh.unsprung_masses
            else:
                k = c = mu = np.zeros(n)
            rows.append(dict(
                passage=np.full(n, p), s=tr.axle_positions, load=tr.static_loads,
                ecc=np.full(n, ecc), vx=np.full(n, passage.direction * passage.speed),
                entry=np.full(n, passage.entry_time),
                x_entry=np.full(n, 0.0 if passage.direction == 1 else bridge.length),
                coupled=np.full(n, coupled), k=k, c=c, mu=mu,
                track=np.full(n, passage.track)))
        self.__dict__.update({key: np.concatenate([r[key] for r in rows]) for key in rows[0]})
        self.n = self.s.size
        self.length = bridge.length

    def positions(self, t):
        """Axle positions x (m) at times t: shape (len(t), n)."""
        t = np.asarray(t, dtype=float)[:, None]
        travelled = np.abs(self.vx) * (t - self.entry) - self.s
        return self.x_entry + np.sign(self.vx) * travelled

    def on_bridge(self, x):
        return (x >= 0.0) & (x <= self.length)


def _time_grid(bridge, passages, dt, duration, approach, run_out):
    starts = [p.entry_time - approach / p.speed for p in passages]
    t0 = min(min(starts), 0.0)
    t0 = math.floor(t0 / dt + 1e-9) * dt
    if duration is None:
        t_end = max(p.entry_time + (bridge.length + p.train.length) / p.speed for p in passages)
        t_end += run_out
    else:
        t_end = float(duration)
    n = int(math.ceil((t_end - t0) / dt - 1e-9))
    if n < 1:
        raise ValueError(f"duration = {duration!r} s leaves nothing to simulate after the "
                         f"start at t = {t0:g} s")
    return t0 + dt * np.arange(n + 1)


def profile_range(bridge, passage, dt=1e-3, duration=None, approach_length=None,
                  run_out=DEFAULT_RUN_OUT):
    """Track x-range (m) a passage's axles cover during a simulation with these settings."""
    approach = DEFAULT_APPROACH if approach_length is None else approach_length
    t = _time_grid(bridge, [passage], dt, duration, approach, run_out)
    axles = _Axles(bridge, [passage], "3d")
    x = axles.positions(t[[0, -1]])
    return float(x.min()), float(x.max())


class _Profiles:
    """The irregularity each coupled axle sees, with a half-cosine run-in on the approach.

    The vehicles start at rest in static equilibrium on smooth track; the irregularity of each
    track rises from zero over the first half of the approach (in space, where the leading axle
    starts), so that no axle meets a step and the vehicles reach the bridge in a nearly
    stationary state.
    """

    def __init__(self, profiles, bridge, axles, t0, approach):
        n_tracks = len(bridge.tracks)
        if isinstance(profiles, TrackProfile):
            profiles = [profiles]
        if isinstance(profiles, dict):
            profiles = [profiles.get(i) for i in range(n_tracks)]
        profiles = list(profiles)
        if len(profiles) > n_tracks:
            raise ValueError(f"profiles has {len(profiles)} entries but the bridge has "
                             f"{n_tracks} tracks")
        profiles += [None] * (n_tracks - len(profiles))
        batches = {p.batch for p in profiles if p is not None}
        for i, p in enumerate(profiles):
            if p is not None and not isinstance(p, TrackProfile):
                raise ValueError(f"profiles[{i}] must be a TrackProfile or None")
        if len(batches - {1}) > 1:
            raise ValueError(f"profiles have different batch sizes {sorted(batches)}")
        self.batch = max(batches) if batches else 1
        self.profiles = profiles
        self.axles = axles
        self.ramp = 0.5 * approach
        # where the run-in starts on each track, for each direction
        x_start = axles.positions(np.array([t0]))[0]
        self.starts = []
        for i in range(n_tracks):
            on = (axles.track == i) & axles.coupled & (axles.s == 0)
            self.starts.append([(float(x_start[a]), int(np.sign(axles.vx[a])))
                                for a in np.flatnonzero(on)])
        self.coupled = np.flatnonzero(axles.coupled)

    def _window(self, x, track):
        w = np.ones_like(x)
        w1 = np.zeros_like(x)
        w2 = np.zeros_like(x)
        if self.ramp <= 0:
            return w, w1, w2
        for xs, sign in self.starts[track]:
            u = sign * (x - xs) / self.ramp  # 0 at the leading axle's start, 1 at the ramp's end
            inside = (u > 0) & (u < 1)
            f = np.where(u <= 0, 0.0, np.where(u >= 1, 1.0, 0.5 * (1 - np.cos(np.pi * u))))
            f1 = np.where(inside, 0.5 * np.pi * np.sin(np.pi * u), 0.0) * sign / self.ramp
            f2 = np.where(inside, 0.5 * np.pi**2 * np.cos(np.pi * u), 0.0) / self.ramp**2
            w, w1, w2 = w * f, w1 * f + w * f1, w2 * f + 2 * w1 * f1 + w * f2
        return w, w1, w2

    def at(self, x_chunk):
        """r, r′, r″ (3, nc, n_coupled, B) for the coupled axles at positions (nc, n_axles)."""
        nc = x_chunk.shape[0]
        out = np.zeros((3, nc, self.coupled.size, self.batch))
        for i, prof in enumerate(self.profiles):
            if prof is None:
                continue
            cols = np.flatnonzero(self.axles.track[self.coupled] == i)
            if cols.size == 0:
                continue
            x = x_chunk[:, self.coupled[cols]]
            r = prof.evaluate(x)  # (3, B, nc, m)
            r = np.moveaxis(r, 1, -1)  # (3, nc, m, B)
            w, w1, w2 = (a[..., None] for a in self._window(x, i))
            out[0, :, cols] = np.moveaxis(w * r[0], 1, 0)
            out[1, :, cols] = np.moveaxis(w1 * r[0] + w * r[1], 1, 0)
            out[2, :, cols] = np.moveaxis(w2 * r[0] + 2 * w1 * r[1] + w * r[2], 1, 0)
        return out


# ----------------------------------------------------------------------------- public entry


def simulate(bridge, passages, model="3d", dt=1e-3, duration=None, profiles=None,
             approach_length=None, run_out=DEFAULT_RUN_OUT, n_modes=None):
    """Simulate one or more train passages over a bridge.

    Parameters
    ----------
    bridge : Bridge
    passages : Passage or sequence of Passage
    model : {"static", "moving_force", "2d", "3d"}
        See the module docstring.
    dt : float
        Time step in s.
    duration : float, optional
        End time in s (time zero: the first entry time, normally the leading axle reaching the
        bridge). Default: until the last axle has left, plus ``run_out``.
    profiles : TrackProfile, sequence or dict of TrackProfile, optional
        Rail irregularities per track (index into ``bridge.tracks``), each a batch of B
        profiles; the response then has a batch axis of length B. Vehicle models only.
    approach_length : float, optional
        Rigid track in m that each vehicle runs before reaching the bridge (its irregularity
        ramps in over the first half). Default 100 m with profiles, 0 without.
    run_out : float
        Seconds simulated after the last axle has left (free vibration), when ``duration`` is
        not given.
    n_modes : int, optional
        Number of bridge modes kept; default all (the full finite-element solution).

    Returns
    -------
    Response
    """
    if not isinstance(bridge, Bridge):
        raise ValueError(f"bridge must be a Bridge, got {type(bridge).__name__}")
    if isinstance(passages, Passage):
        passages = [passages]
    passages = list(passages)
    if not passages or not all(isinstance(p, Passage) for p in passages):
        raise ValueError("passages must be a Passage or a non-empty sequence of Passage")
    if model not in MODELS:
        raise ValueError(f"model = {model!r} is unknown: allowed {', '.join(MODELS)}")
    dt = float(dt)
    if not math.isfinite(dt) or dt <= 0:
        raise ValueError(f"dt = {dt!r} is not allowed: a time step > 0 s")
    for i, p in enumerate(passages):
        try:
            bridge.track_eccentricity(p.track)
        except ValueError as exc:
            raise ValueError(f"passages[{i}]: {exc}") from None
    if duration is not None and not (math.isfinite(float(duration)) and float(duration) > 0):
        raise ValueError(f"duration = {duration!r} must be a positive time in s")
    if not (math.isfinite(float(run_out)) and float(run_out) >= 0):
        raise ValueError(f"run_out = {run_out!r} must be a time >= 0 s")
    vehicle_model = model in ("2d", "3d")
    if profiles is not None and not vehicle_model:
        raise ValueError(f"profiles apply to the vehicle models '2d' and '3d', not {model!r}")
    if approach_length is None:
        approach = DEFAULT_APPROACH if (profiles is not None and vehicle_model) else 0.0
    else:
        approach = float(approach_length)
        if not (math.isfinite(approach) and approach >= 0):
            raise ValueError(f"approach_length = {approach_length!r} must be >= 0 m")
        if not vehicle_model:
            approach = 0.0
    t = _time_grid(bridge, passages, dt, duration, approach, float(run_out))
    axles = _Axles(bridge, passages, model)
    if model == "static":
        return _static(bridge, passages, axles, t, model)
    return _Integrator(bridge, passages, axles, t, model, profiles, approach, n_modes).run()


def _load_rows(bridge, axles, x):
    """Element, DOFs and contact rows (3, ..., 6) of all axles at positions x."""
    e, xi = bridge.locate(x, np.sign(axles.vx))
    rows = elements.contact_rows(xi, bridge.element_lengths[e], axles.ecc)
    return e, rows


def _static(bridge, passages, axles, t, model):
    x = axles.positions(t)
    on = axles.on_bridge(x)
    e, rows = _load_rows(bridge, axles, x)
    loads = np.zeros((t.size, bridge.n_dof))
    contrib = rows[0] * (axles.load * on)[..., None]  # (n_t, n_ax, 6)
    dofs = bridge.element_dofs[e]  # (n_t, n_ax, 6)
    steps = np.broadcast_to(np.arange(t.size)[:, None, None], dofs.shape)
    np.add.at(loads, (steps, dofs), contrib)
    q = loads @ bridge.flexibility  # flexibility is symmetric
    return Response(t=t, bridge=bridge, passages=passages, model=model,
                    basis=np.eye(bridge.n_dof), disp=q[:, :, None], acc=None, axles=axles)


# ----------------------------------------------------------------------------- time integration


class _VehicleBlock:
    """The coupled trains' DOFs stacked: constant matrices and their effective inverse."""

    def __init__(self, passages, axles, nm):
        mats = []
        self.offsets = []
        off = 0
        for i, p in enumerate(passages):
            if p.train.vehicle is not None and axles.coupled[axles.passage == i].any():
                m = p.train.vehicle.matrices
                mats.append(m)
                self.offsets.append(off)
                off += m.n_dof
            else:
                self.offsets.append(None)
        self.n = off
        coupled = np.flatnonzero(axles.coupled)
        self.n_axles = coupled.size
        if not mats:
            return
        self.mass = scipy.linalg.block_diag(*[m.mass for m in mats])
        self.damping = scipy.linalg.block_diag(*[m.damping for m in mats])
        self.stiffness = scipy.linalg.block_diag(*[m.stiffness for m in mats])
        self.contact = scipy.linalg.block_diag(*[m.contact for m in mats])  # (n_cax, nv)
        self.body_rows = scipy.linalg.block_diag(*[m.body_rows for m in mats])
        self.labels = [lab for m in mats for lab in m.labels]
        k_eff = self.stiffness + nm["a1"] * self.damping + nm["a0"] * self.mass
        self.k_eff_inv = scipy.linalg.inv(k_eff)
        self.q = self.k_eff_inv @ self.contact.T         # K̂⁻¹ Sᵀ  (nv, n_cax)
        self.g = self.contact @ self.q                   # S K̂⁻¹ Sᵀ (n_cax, n_cax)
        self.md = np.hstack([self.mass, self.damping])   # [M C] acting on [p; s]


class _Integrator:
    def __init__(self, bridge, passages, axles, t, model, profiles, approach, n_modes):
        self.bridge, self.passages, self.axles, self.t, self.model = (
            bridge, passages, axles, t, model)
        dt = t[1] - t[0]
        self.nm = newmark_constants(dt)
        modes = bridge.modes(n_modes)
        self.phi = modes.shapes
        omega = 2 * np.pi * modes.frequencies
        a, b = bridge.rayleigh_coefficients
        self.c_modal = a + b * omega**2                    # 2ξω of each mode
        self.k_modal = omega**2
        nm = self.nm
        self.d = self.k_modal + nm["a1"] * self.c_modal + nm["a0"]
        self.phi_el = self.phi[bridge.element_dofs]          # (n_el, 6, nb)
        self.veh = _VehicleBlock(passages, axles, nm)
        self.coupled = np.flatnonzero(axles.coupled)
        self.forces = np.flatnonzero(~axles.coupled)
        self.prof = None
        if profiles is not None:
            self.prof = _Profiles(profiles, bridge, axles, t[0], approach)
        self.batch = 1 if self.prof is None else self.prof.batch

    # ------------------------------------------------------------------ per-step coupling data
    def _modal_rows(self, elem, rows, idx):
        """Rows of N, N′, N″ (3, len(idx), nb) in modal coordinates."""
        return np.einsum("dak,akm->dam", rows[:, idx], self.phi_el[elem[idx]])

    def run(self):
        t = self.t
        nt = t.size
        nb = self.phi.shape[1]
        nv = self.veh.n
        B = self.batch
        nm = self.nm
        ax = self.axles
        coupled, forces = self.coupled, self.forces
        n_cax = coupled.size
        veh = self.veh

        disp = np.zeros((nt, nb, B))
        acc = np.zeros((nt, nb, B))
        z_hist = np.zeros((nt, nv, B))
        zacc_hist = np.zeros((nt, nv, B))
        force_hist = np.zeros((nt, n_cax, B))

        eta = np.zeros((nb, B))
        eta_v = np.zeros((nb, B))
        eta_a = np.zeros((nb, B))
        z = np.zeros((nv, B))
        z_v = np.zeros((nv, B))
        z_a = np.zeros((nv, B))

        k_c, c_c, mu_c = ax.k[coupled], ax.c[coupled], ax.mu[coupled]
        v_c, p_c = ax.vx[coupled], ax.load[coupled]
        k_hat_c = k_c + nm["a1"] * c_c
        p_f = ax.load[forces]

        chunk = int(max(16, min(512, 4e6 // max(1, n_cax * B * 3))))
        a0, a1, a2, a3, a4, a5, a6, a7 = (nm[k] for k in
                                          ("a0", "a1", "a2", "a3", "a4", "a5", "a6", "a7"))
        for k0 in range(0, nt, chunk):
            k1 = min(nt, k0 + chunk)
            x = ax.positions(t[k0:k1])
            on = ax.on_bridge(x)
            elem, rows = _load_rows(self.bridge, ax, x)
            irr = self.prof.at(x) if self.prof is not None else None
            for i in range(k1 - k0):
                k = k0 + i
                on_i = on[i]
                act_c = np.flatnonzero(on_i[coupled])     # positions within the coupled list
                act_f = forces[on_i[forces]]
                if k == 0:
                    self._initial(elem[i], rows[:, i], act_c, act_f, irr, eta_a, z_a)
                    force_hist[0] = self._contact(elem[i], rows[:, i], act_c, eta, eta_v, eta_a,
                                                  z, z_v, irr[:, 0] if irr is not None else None)
                    disp[0], acc[0] = eta, eta_a
                    z_hist[0], zacc_hist[0] = z, z_a
                    continue
                # Newmark history vectors
                p_b = a0 * eta + a2 * eta_v + a3 * eta_a
                s_b = a1 * eta + a4 * eta_v + a5 * eta_a
                rhs = p_b + self.c_modal[:, None] * s_b
                if act_f.size:
                    nf = self._modal_rows(elem[i], rows[:, i], act_f)[0]
                    rhs += nf.T @ np.broadcast_to(p_f[np.searchsorted(forces, act_f)][:, None],
                                                  (act_f.size, B))
                if n_cax:
                    p_v = a0 * z + a2 * z_v + a3 * z_a
                    s_v = a1 * z + a4 * z_v + a5 * z_a
                    r_v = veh.md @ np.vstack([p_v, s_v])
                    if irr is not None:
                        r0, r1 = irr[0, i], irr[1, i]
                        r_v += veh.contact.T @ (k_c[:, None] * r0 + (c_c * v_c)[:, None] * r1)
                if n_cax and act_c.size:
                    a_idx = coupled[act_c]
                    n3 = self._modal_rows(elem[i], rows[:, i], a_idx)
                    n0, n1, n2 = n3
                    ka, ca, mua, va = k_c[act_c], c_c[act_c], mu_c[act_c], v_c[act_c]
                    kha = k_hat_c[act_c]
                    ns_b = n0 @ s_b
                    r_v -= veh.contact[act_c].T @ (ca[:, None] * ns_b)
                    z0 = veh.k_eff_inv @ r_v
                    g = (p_c[act_c][:, None] + mua[:, None] * (n0 @ p_b) + ca[:, None] * ns_b
                         + (2 * va * mua)[:, None] * (n1 @ s_b)
                         - ca[:, None] * (veh.contact[act_c] @ s_v)
                         + kha[:, None] * (veh.contact[act_c] @ z0))
                    if irr is not None:
                        g -= (ka[:, None] * irr[0, i, act_c] + (ca * va)[:, None] * irr[1, i, act_c]
                              + (mua * va * va)[:, None] * irr[2, i, act_c])
                    rhs += n0.T @ g
                    e_row = ((ka + a1 * ca + a0 * mua)[:, None] * n0
                             + (va * ca + 2 * a1 * va * mua)[:, None] * n1
                             + (va * va * mua)[:, None] * n2)
                    h_row = kha[:, None] * n0 + (va * ca)[:, None] * n1
                    w_row = e_row - kha[:, None] * (veh.g[np.ix_(act_c, act_c)] @ h_row)
                    y = rhs / self.d[:, None]
                    ymat = n0.T / self.d[:, None]
                    small = np.eye(act_c.size) + w_row @ ymat
                    eta_new = y - ymat @ np.linalg.solve(small, w_row @ y)
                    z_new = z0 + veh.q[:, act_c] @ (h_row @ eta_new)
                else:
                    eta_new = rhs / self.d[:, None]
                    if n_cax:
                        z_new = veh.k_eff_inv @ r_v
                # Newmark update
                eta_a_new = a0 * (eta_new - eta) - a2 * eta_v - a3 * eta_a
                eta_v += a6 * eta_a + a7 * eta_a_new
                eta, eta_a = eta_new, eta_a_new
                if n_cax:
                    z_a_new = a0 * (z_new - z) - a2 * z_v - a3 * z_a
                    z_v += a6 * z_a + a7 * z_a_new
                    z, z_a = z_new, z_a_new
                    force_hist[k] = self._contact(elem[i], rows[:, i], act_c, eta, eta_v, eta_a,
                                                  z, z_v, irr[:, i] if irr is not None else None)
                disp[k], acc[k] = eta, eta_a
                z_hist[k], zacc_hist[k] = z, z_a
        vehicle = None
        if n_cax:
            vehicle = dict(z=z_hist, z_acc=zacc_hist, contact_force=force_hist,
                           labels=veh.labels, body_rows=veh.body_rows)
        return Response(t=t, bridge=self.bridge, passages=self.passages, model=self.model,
                        basis=self.phi, disp=disp, acc=acc, axles=ax, vehicle=vehicle)

    def _contact(self, elem, rows, act_c, eta, eta_v, eta_a, z, z_v, irr):
        """Wheel-rail force of every coupled axle (n_cax, B), paper Eq. 21."""
        ax, coupled, veh = self.axles, self.coupled, self.veh
        if coupled.size == 0:
            return np.zeros((0, self.batch))
        k, c, mu, v = ax.k[coupled], ax.c[coupled], ax.mu[coupled], ax.vx[coupled]
        f = (ax.load[coupled][:, None] + k[:, None] * (veh.contact @ z)
             + c[:, None] * (veh.contact @ z_v))
        if irr is not None:
            f -= k[:, None] * irr[0] + (c * v)[:, None] * irr[1] + (mu * v * v)[:, None] * irr[2]
        if act_c.size:
            n0, n1, n2 = self._modal_rows(elem, rows, coupled[act_c])
            ka, ca, mua, va = k[act_c], c[act_c], mu[act_c], v[act_c]
            kc = ka[:, None] * n0 + (ca * va)[:, None] * n1 + (mua * va * va)[:, None] * n2
            cc = ca[:, None] * n0 + (2 * mua * va)[:, None] * n1
            f[act_c] -= kc @ eta + cc @ eta_v + mua[:, None] * (n0 @ eta_a)
        return f

    def _initial(self, elem, rows, act_c, act_f, irr, eta_a, z_a):
        """Accelerations at the first step from the equations of motion (state at rest)."""
        ax, coupled, veh, B = self.axles, self.coupled, self.veh, self.batch
        nb = self.phi.shape[1]
        rhs_b = np.zeros((nb, B))
        if act_f.size:
            nf = self._modal_rows(elem, rows, act_f)[0]
            rhs_b += (nf.T @ ax.load[act_f])[:, None]
        mass_b = np.eye(nb)
        if coupled.size:
            k, c, mu, v = ax.k[coupled], ax.c[coupled], ax.mu[coupled], ax.vx[coupled]
            force = np.repeat(ax.load[coupled][:, None], B, axis=1)
            rhs_v = np.zeros((veh.n, B))
            if irr is not None:
                r0, r1, r2 = irr[0, 0], irr[1, 0], irr[2, 0]
                force -= k[:, None] * r0 + (c * v)[:, None] * r1 + (mu * v * v)[:, None] * r2
                rhs_v += veh.contact.T @ (k[:, None] * r0 + (c * v)[:, None] * r1)
            z_a[:] = scipy.linalg.solve(veh.mass, rhs_v, assume_a="pos")
            if act_c.size:
                n0 = self._modal_rows(elem, rows, coupled[act_c])[0]
                rhs_b += n0.T @ force[act_c]
                mass_b += n0.T @ (mu[act_c][:, None] * n0)
        eta_a[:] = np.linalg.solve(mass_b, rhs_b)


# ----------------------------------------------------------------------------- rigid track


def simulate_rigid_track(train, speed_kmh, profile=None, dt=1e-3, duration=1.0, x_start=0.0):
    """A train running on rigid track (no bridge), integrated in absolute coordinates.

    The vehicle starts at rest in static equilibrium under gravity, z(0) = K⁻¹F_g, and
    M z̈ + C ż + K z = F_g + Sᵀ(k w + c ẇ) is integrated with Newmark's average acceleration,
    w being the rail profile under each axle. This is the reference for the coupled solver's
    behaviour off (or on a very stiff) bridge, and, at ``speed_kmh = 0``, a check that the
    assembled train is in equilibrium.

    Parameters
    ----------
    train : Train
        Must have a vehicle model.
    speed_kmh : float
        >= 0 (0: the train stands still).
    profile : TrackProfile, optional
        One rail profile (batch 1) along x; default smooth.
    dt, duration : float
        Time step and length of the run, s.
    x_start : float
        Position of the leading axle at t = 0, m.

    Returns
    -------
    VehicleResponse
    """
    from .response import VehicleResponse

    if train.vehicle is None:
        raise ValueError("simulate_rigid_track needs a train with a vehicle model")
    v = float(speed_kmh) / 3.6
    if not (math.isfinite(v) and v >= 0):
        raise ValueError(f"speed_kmh = {speed_kmh!r} must be >= 0")
    dt = float(dt)
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt = {dt!r} is not allowed: a time step > 0 s")
    veh = train.vehicle
    mats = veh.matrices
    k, c, mu = veh.primary_stiffness, veh.primary_damping, veh.unsprung_masses
    n = int(math.ceil(float(duration) / dt - 1e-9))
    t = dt * np.arange(n + 1)
    x = x_start + v * t[:, None] - train.axle_positions[None, :]
    if profile is None:
        w = np.zeros((3,) + x.shape)
    else:
        w = profile.evaluate(x)[:, 0]  # (3, n_t, n_ax)
    w0, w1, w2 = w[0], v * w[1], v * v * w[2]  # displacement, velocity, acceleration of rail
    forcing = mats.gravity[None, :] + (k * w0 + c * w1) @ mats.contact
    nm = newmark_constants(dt)
    k_eff = mats.stiffness + nm["a1"] * mats.damping + nm["a0"] * mats.mass
    factor = scipy.linalg.cho_factor(k_eff)
    z = np.zeros((t.size, mats.n_dof))
    zv = np.zeros_like(z)
    za = np.zeros_like(z)
    z[0] = veh.static_deflection()
    za[0] = scipy.linalg.solve(mats.mass, forcing[0] - mats.stiffness @ z[0], assume_a="pos")
    for i in range(1, t.size):
        p = nm["a0"] * z[i - 1] + nm["a2"] * zv[i - 1] + nm["a3"] * za[i - 1]
        s = nm["a1"] * z[i - 1] + nm["a4"] * zv[i - 1] + nm["a5"] * za[i - 1]
        z[i] = scipy.linalg.cho_solve(factor, forcing[i] + mats.mass @ p + mats.damping @ s)
        za[i] = nm["a0"] * (z[i] - z[i - 1]) - nm["a2"] * zv[i - 1] - nm["a3"] * za[i - 1]
        zv[i] = zv[i - 1] + nm["a6"] * za[i - 1] + nm["a7"] * za[i]
    force = (mu * G + k * (z @ mats.contact.T - w0) + c * (zv @ mats.contact.T - w1) - mu * w2)
    return VehicleResponse(t=t, dofs=z - z[0], dof_acc=za, contact_force=force,
                           body_rows=mats.body_rows, labels=mats.labels, static_dofs=z[0])
