"""The result of a simulation: histories of the bridge (and vehicles) with named accessors.

Bridge quantities are linear in the stored generalised coordinates (modal coordinates, or nodal
DOFs for the static model), so any quantity at any x is computed on request from one output row.
Arrays have shape (n_t,) for a single passage and (n_t, B) for a batch of B track profiles.

Units: deflection m (downward positive), torsional rotation rad, moment N·m (sagging positive),
stress Pa (tension positive), acceleration m/s² (downward positive), force N, time s.
"""

from __future__ import annotations

import numpy as np


class Response:
    """Histories of one simulation.

    Attributes
    ----------
    t : ndarray (n_t,)
        Time in s; zero when the leading axle of the first train reaches the bridge.
    bridge : Bridge
    passages : list of Passage
    model : str
    batch : int
        Number of track-profile realisations B.
    """

    def __init__(self, t, bridge, passages, model, basis, disp, acc, axles, vehicle=None):
        self.t = t
        self.bridge = bridge
        self.passages = passages
        self.model = model
        self._basis = basis
        self._disp = disp
        self._acc = acc
        self._axles = axles
        self._vehicle = vehicle

    @property
    def batch(self):
        return self._disp.shape[2]

    def _squeeze(self, a):
        return a[..., 0] if a.shape[-1] == 1 else a

    def _series(self, row, store):
        coeffs = row @ self._basis
        return self._squeeze(np.einsum("tmb,m->tb", store, coeffs))

    # ----------------------------------------------------------------------------- bridge
    def deflection(self, where, track=None):
        """Vertical deflection in m at a point label or x: at the centroid, or under ``track``."""
        return self._series(self.bridge.output_row(where, "deflection", track), self._disp)

    def torsion(self, where):
        """Torsional rotation in rad (positive when a load on a positive-e track makes it so)."""
        return self._series(self.bridge.output_row(where, "torsion"), self._disp)

    def moment(self, where):
        """Sagging bending moment in N·m."""
        return self._series(self.bridge.output_row(where, "moment"), self._disp)

    def stress(self, where, fibre="bottom"):
        """Longitudinal bending stress in Pa (tension +) at ``"top"``, ``"bottom"`` or a height.

        ``fibre`` may be a height in m above the centroid (a tendon or bar level): σ = −M·y/I.
        """
        return self._series(self.bridge.output_row(where, "stress", fibre=fibre), self._disp)

    def acceleration(self, where, track=None):
        """Vertical deck acceleration in m/s² at the centroid, or under ``track``."""
        row = self.bridge.output_row(where, "deflection", track)
        if self._acc is None:  # the static model has no inertia
            return self._squeeze(np.zeros((self.t.size, self.batch)))
        return self._series(row, self._acc)

    def displacements(self):
        """Nodal DOF histories (n_t, n_dof[, B]) in the order (v, θ, φ) per node."""
        return self._squeeze(np.einsum("tmb,dm->tdb", self._disp, self._basis))

    # ----------------------------------------------------------------------------- vehicles
    def _need_vehicle(self):
        if self._vehicle is None:
            raise ValueError("this response has no vehicle: use model '2d' or '3d' with a train "
                             "that has a vehicle model")
        return self._vehicle

    @property
    def axles(self):
        """Table of the coupled axles: passage, position in the train (m), static load (N)."""
        import pandas as pd

        ax = self._axles
        idx = np.flatnonzero(ax.coupled)
        return pd.DataFrame({"passage": ax.passage[idx], "position_m": ax.s[idx],
                             "static_load_N": ax.load[idx], "track": ax.track[idx]})

    @property
    def contact_force(self):
        """Wheel-rail force of every coupled axle, N: (n_t, n_axles[, B])."""
        return self._squeeze(self._need_vehicle()["contact_force"])

    @property
    def unloading_ratio(self):
        """Wheel unloading ΔQ/Q = (Q_static − Q)/Q_static of every coupled axle."""
        f = self._need_vehicle()["contact_force"]
        q = self._axles.load[self._axles.coupled][None, :, None]
        return self._squeeze((q - f) / q)

    @property
    def contact_lost(self):
        """True if any axle's wheel-rail force dropped to zero or below (contact assumed kept)."""
        return bool(np.any(self._need_vehicle()["contact_force"] <= 0.0))

    @property
    def body_acceleration(self):
        """Vertical acceleration of each car body's centre of gravity, m/s² (n_t, n_bodies[, B])."""
        v = self._need_vehicle()
        return self._squeeze(np.einsum("tdb,kd->tkb", v["z_acc"], v["body_rows"]))

    @property
    def vehicle_dofs(self):
        """Vehicle DOF histories from static equilibrium, m or rad: (n_t, n_dof[, B])."""
        return self._squeeze(self._need_vehicle()["z"])

    @property
    def vehicle_accelerations(self):
        """Vehicle DOF accelerations, m/s² or rad/s²: (n_t, n_dof[, B])."""
        return self._squeeze(self._need_vehicle()["z_acc"])

    @property
    def vehicle_labels(self):
        return list(self._need_vehicle()["labels"])

    # ----------------------------------------------------------------------------- tables
    def channels(self):
        """The standard output channels at every labelled point: name → history.

        Names carry their unit: ``deflection_A_m``, ``deflection_A_track0_m``,
        ``torsion_A_rad``, ``moment_A_Nm``, ``stress_top_A_Pa``, ``stress_bottom_A_Pa``,
        ``acceleration_A_m_s2``, ``acceleration_A_track0_m_s2``.
        """
        out = {}
        for label in self.bridge.points:
            out[f"deflection_{label}_m"] = self.deflection(label)
            for i in range(len(self.bridge.tracks)):
                out[f"deflection_{label}_track{i}_m"] = self.deflection(label, track=i)
            out[f"torsion_{label}_rad"] = self.torsion(label)
            out[f"moment_{label}_Nm"] = self.moment(label)
            out[f"stress_top_{label}_Pa"] = self.stress(label, "top")
            out[f"stress_bottom_{label}_Pa"] = self.stress(label, "bottom")
            out[f"acceleration_{label}_m_s2"] = self.acceleration(label)
            for i in range(len(self.bridge.tracks)):
                out[f"acceleration_{label}_track{i}_m_s2"] = self.acceleration(label, track=i)
        return out

    def to_frame(self):
        """`channels` against ``t_s`` as a DataFrame (long, with a ``sample`` column, for B > 1)."""
        import pandas as pd

        ch = self.channels()
        if self.batch == 1:
            return pd.DataFrame({"t_s": self.t, **ch})
        n_t, b = self.t.size, self.batch
        data = {"sample": np.repeat(np.arange(b), n_t), "t_s": np.tile(self.t, b)}
        data.update({k: np.asarray(v).T.reshape(-1) for k, v in ch.items()})
        return pd.DataFrame(data)

    def __repr__(self):
        return (f"Response(model={self.model!r}, steps={self.t.size}, t={self.t[0]:.3f}.."
                f"{self.t[-1]:.3f} s, batch={self.batch})")


class VehicleResponse:
    """Histories of a train on rigid track (see `vbi_mc.solver.simulate_rigid_track`).

    Attributes
    ----------
    t : ndarray (n_t,)
    dofs : ndarray (n_t, n_dof)
        Vehicle DOFs from static equilibrium, m or rad.
    dof_acc : ndarray (n_t, n_dof)
    contact_force : ndarray (n_t, n_axles)
        Wheel-rail force, N.
    static_dofs : ndarray (n_dof,)
        The static equilibrium under gravity, m or rad.
    """

    def __init__(self, t, dofs, dof_acc, contact_force, body_rows, labels, static_dofs):
        self.t = t
        self.dofs = dofs
        self.dof_acc = dof_acc
        self.contact_force = contact_force
        self.static_dofs = static_dofs
        self._body_rows = body_rows
        self.labels = list(labels)

    @property
    def body_acceleration(self):
        """Vertical acceleration of each car body's centre of gravity, m/s² (n_t, n_bodies)."""
        return self.dof_acc @ self._body_rows.T
