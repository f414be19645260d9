"""EN 1991-2 railway load models: Load Model 71 and the Annex D fatigue trains.

* `LM71` (EN 1991-2 6.3.2, Fig. 6.1): four axles of 250 kN at 1.6 m and a distributed load of
  80 kN/m on either side, from 0.8 m beyond the outer axles, unlimited, put on the parts of the
  influence line where it is unfavourable; all multiplied by the classification factor α. The
  loads stand on a track of the bridge, at its eccentricity (plus an optional lateral offset of
  the loads, 6.3.5), so they twist the girder like the axle loads of a simulation.
* `influence_line` and `lm71_extremes`: the largest and smallest static effect of LM71 on any
  output channel of a `Bridge` (deflection at the centroid or under a track, torsion, moment,
  stress at a fibre or height, twist over a window), from influence lines of the bridge's static
  flexibility K⁻¹ — the quasi-static model, independent of the time integrator.
* `annex_d_train` and `traffic_mix` (EN 1991-2 Annex D.3): the twelve fatigue train types and
  the standard, heavy and light traffic mixes, as data in ``vbi_mc/data/en1991_2.toml``.

Units: N, m, Pa; effects in the unit of the channel (m, rad, N·m, Pa).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from functools import cache
from importlib import resources

import numpy as np

from vbi_mc.checks import finite
from vbi_mc.model import elements
from vbi_mc.model.trains import moving_forces

KN = 1.0e3


@cache
def data():
    """The EN 1991-2 data (``vbi_mc/data/en1991_2.toml``) as a dict."""
    return tomllib.loads(resources.files("vbi_mc").joinpath("data/en1991_2.toml").read_text())


# ----------------------------------------------------------------------------- LM71


@dataclass(frozen=True)
class LM71:
    """EN 1991-2 Load Model 71 (6.3.2, Fig. 6.1).

    Parameters
    ----------
    alpha : float
        Classification factor α (recommended set 0.75, 0.83, 0.91, 1.00, 1.10, 1.21, 1.33,
        1.46; any positive value is accepted, ``ALPHA_VALUES`` lists the set).
    lateral_offset : float
        Offset in m of the loads from the track centreline, added to the track's eccentricity
        (EN 1991-2 6.3.5(1)P allows up to r/18 = 0.080 m for r = 1.435 m); default 0.
    axle_load, n_axles, axle_spacing, udl, udl_clearance
        The model's values (N, -, m, N/m, m); defaults from the data file.
    """

    alpha: float = 1.0
    lateral_offset: float = 0.0
    axle_load: float = field(default_factory=lambda: data()["lm71"]["axle_load_kN"] * KN)
    n_axles: int = field(default_factory=lambda: data()["lm71"]["n_axles"])
    axle_spacing: float = field(default_factory=lambda: data()["lm71"]["axle_spacing_m"])
    udl: float = field(default_factory=lambda: data()["lm71"]["udl_kN_per_m"] * KN)
    udl_clearance: float = field(default_factory=lambda: data()["lm71"]["udl_clearance_m"])

    def __post_init__(self):
        finite("LM71.alpha", self.alpha, 0.0, strict=True)
        finite("LM71.lateral_offset", self.lateral_offset)
        finite("LM71.axle_load", self.axle_load, 0.0)
        finite("LM71.axle_spacing", self.axle_spacing, 0.0, strict=True)
        finite("LM71.udl", self.udl, 0.0)
        finite("LM71.udl_clearance", self.udl_clearance, 0.0)
        if int(self.n_axles) != self.n_axles or self.n_axles < 1:
            raise ValueError(f"LM71.n_axles = {self.n_axles!r} must be a positive integer")

    @property
    def axle_offsets(self):
        """Axle positions behind the first axle, m."""
        return self.axle_spacing * np.arange(self.n_axles)

    @property
    def gap(self):
        """(start, end) of the stretch free of distributed load, relative to the first axle, m."""
        return -self.udl_clearance, self.axle_offsets[-1] + self.udl_clearance

    @property
    def source(self):
        return "EN 1991-2:2003 6.3.2, Figure 6.1"

    @property
    def status(self):
        return data()["lm71"]["status"]


ALPHA_VALUES = tuple(data()["lm71"]["alpha_values"])


# ----------------------------------------------------------------------------- influence lines


def effect_row(bridge, quantity, where=None, extra=None):
    """Output row (over all DOFs) of a channel: see `vbi_mc.solve.response.channel`.

    ``quantity`` in {"deflection", "torsion", "moment", "stress", "twist"}; accelerations have
    no static influence line.
    """
    from vbi_mc.solve.response import channel, channel_row

    if quantity == "acceleration":
        raise ValueError("quantity = 'acceleration' has no static influence line: allowed "
                         "'deflection', 'torsion', 'moment', 'stress', 'twist'")
    row, _ = channel_row(bridge, channel(bridge, quantity, where, extra))
    return row


@dataclass(frozen=True)
class InfluenceLine:
    """Effect of a unit downward force moving along a track.

    Attributes
    ----------
    bridge : Bridge
    eccentricity : float
        Transverse position of the force, m (track eccentricity plus any offset).
    weights : ndarray (n_dof,)
        K⁻¹·row: the channel's value is weights · f for a nodal load vector f.
    """

    bridge: object
    eccentricity: float
    weights: np.ndarray

    def __call__(self, x):
        """Effect per N of a force at positions x (m; zero off the deck)."""
        x = np.asarray(x, dtype=float)
        b = self.bridge
        on = (x >= 0.0) & (x <= b.length)
        e, xi = b.locate(np.clip(x, 0.0, b.length))
        rows = elements.contact_rows(xi, b.element_lengths[e], self.eccentricity)[0]
        vals = np.einsum("...k,...k->...", rows, self.weights[b.element_dofs[e]])
        return np.where(on, vals, 0.0)

    def grid(self, max_step=0.05, per_element=8):
        """Sample positions on the deck: every node plus at least ``per_element`` per element."""
        b = self.bridge
        pts = [b.nodes[:1]]
        for x0, ell in zip(b.nodes[:-1], b.element_lengths, strict=True):
            n = max(per_element, int(math.ceil(ell / max_step)))
            pts.append(x0 + ell * np.arange(1, n + 1) / n)
        return np.concatenate(pts)


def influence_line(bridge, quantity, where=None, extra=None, track=0, lateral_offset=0.0, *,
                   fibre=None):
    """The influence line of a channel for a force on ``track`` (see `InfluenceLine`).

    Parameters
    ----------
    bridge : Bridge
    quantity, where, extra
        The channel (as `vbi_mc.solve.response.channel`): e.g. ("stress", "A", -1.6),
        ("deflection", "B", 0) for the rail under track 0, ("moment", 37.5).
    fibre : str or float, optional
        For "stress", the name `Response.stress` and `vbi_mc.Detail` use: ``fibre="bottom"``
        or a height in m above the centroid (the same as ``extra``; give one of them).
    track : int
        Index into ``bridge.tracks`` on which the force moves.
    lateral_offset : float
        Extra transverse offset of the force from the track centreline, m.
    """
    if fibre is not None:
        if quantity != "stress" or extra is not None:
            raise ValueError(f"fibre = {fibre!r}: only for quantity 'stress', and not with "
                             f"extra = {extra!r} (the same thing)")
        extra = fibre
    e = bridge.track_eccentricity(track) + finite("lateral_offset", lateral_offset)
    row = effect_row(bridge, quantity, where, extra)
    return InfluenceLine(bridge, e, bridge.flexibility @ row)


def _clipped_area(x, v, sign):
    """Cumulative ∫ max(±v, 0) dx of the piecewise-linear interpolant of v, exact per segment."""
    w = sign * v
    a, b = w[:-1], w[1:]
    h = np.diff(x)
    both = (a >= 0) & (b >= 0)
    seg = np.where(both, 0.5 * (a + b) * h, 0.0)
    cross = (a > 0) != (b > 0)
    top = np.where(a > 0, a, b)
    with np.errstate(divide="ignore", invalid="ignore"):
        part = 0.5 * top * top / (np.abs(a) + np.abs(b)) * h
    seg = np.where(cross & ~both, np.nan_to_num(part), seg)
    return np.concatenate([[0.0], np.cumsum(seg)])


@dataclass(frozen=True)
class LM71Effect:
    """Extreme static effects of LM71 on one channel.

    Attributes
    ----------
    max, min : float
        Largest and smallest effect (α included), unit of the channel; max >= 0 >= min.
    range : float
        max − min: the LM71 stress range Δσ_71 of the fatigue λ-methods for a stress channel.
    tracks : tuple of int
        The loaded tracks (one LM71 each, placed independently).
    first_axle_at_max, first_axle_at_min : tuple of float
        Position (m) of each track's first axle in the governing placement.
    per_track : tuple of (max, min)
    alpha : float
    """

    max: float
    min: float
    tracks: tuple
    first_axle_at_max: tuple
    first_axle_at_min: tuple
    per_track: tuple
    alpha: float
    channel: tuple

    @property
    def range(self):
        return self.max - self.min

    def to_frame(self):
        import pandas as pd

        return pd.DataFrame([dict(channel=str(self.channel), tracks=self.tracks,
                                  alpha=self.alpha, max=self.max, min=self.min,
                                  range=self.range, first_axle_at_max=self.first_axle_at_max,
                                  first_axle_at_min=self.first_axle_at_min)])


def _refine(score, s0, step, lo, hi):
    """Best s near s0 of a scalar score by two rounds of local sampling."""
    best_s, best = s0, score(np.array([s0]))[0]
    for _ in range(2):
        cand = np.clip(best_s + np.linspace(-step, step, 41), lo, hi)
        vals = score(cand)
        j = int(np.argmax(vals))
        if vals[j] > best:
            best_s, best = cand[j], vals[j]
        step /= 20.0
    return best_s, best


def _one_track(il, lm):
    """(max, s_max, min, s_min) of LM71 on one influence line."""
    b = il.bridge
    x = il.grid()
    v = il(x)
    offsets = lm.axle_offsets
    g0, g1 = lm.gap
    lo, hi = -g1, b.length - g0          # beyond these the gap leaves the deck entirely
    areas = {+1: _clipped_area(x, v, +1), -1: _clipped_area(x, v, -1)}

    def score(s, sign):
        s = np.asarray(s, dtype=float)
        point = lm.axle_load * il(s[:, None] + offsets[None, :]).sum(axis=1)
        cum = areas[sign]
        a = np.clip(s + g0, 0.0, b.length)
        c = np.clip(s + g1, 0.0, b.length)
        in_gap = np.interp(c, x, cum) - np.interp(a, x, cum)
        udl = sign * lm.udl * (cum[-1] - in_gap)
        return sign * (point + udl)           # the quantity to maximise

    cand = np.unique(np.clip((x[:, None] - offsets[None, :]).ravel(), lo, hi))
    out = {}
    for sign in (+1, -1):
        vals = score(cand, sign)
        j = int(np.argmax(vals))
        step = np.max(np.diff(x)) * 2.0
        s_best, best = _refine(lambda s, sg=sign: score(s, sg), cand[j], step, lo, hi)
        out[sign] = (sign * best * lm.alpha, float(s_best))
    return out[+1][0], out[+1][1], out[-1][0], out[-1][1]


def lm71_effect_at(bridge, quantity, where=None, extra=None, track=0, first_axle=0.0,
                   lm71=None, sign=+1):
    """Effect of one LM71 with its first axle at ``first_axle`` (m) on ``track``.

    The distributed load covers the parts of the influence line of sign ``sign`` (+1: where the
    effect is positive, -1: negative) outside the axle group's stretch. α included.
    """
    lm = LM71() if lm71 is None else lm71
    if sign not in (1, -1):
        raise ValueError(f"sign = {sign!r} must be +1 or -1")
    s = finite("first_axle", first_axle)
    il = influence_line(bridge, quantity, where, extra, track, lm.lateral_offset)
    x = il.grid()
    cum = _clipped_area(x, il(x), sign)
    g0, g1 = lm.gap
    a, c = (np.clip(s + g, 0.0, bridge.length) for g in (g0, g1))
    udl = sign * lm.udl * (cum[-1] - (np.interp(c, x, cum) - np.interp(a, x, cum)))
    point = lm.axle_load * float(il(s + lm.axle_offsets).sum())
    return lm.alpha * (point + udl)


def lm71_extremes(bridge, quantity, where=None, extra=None, tracks=(0,), lm71=None):
    """Largest and smallest static effect of LM71 on a channel, one LM71 per loaded track.

    Each track's LM71 is placed independently at its most unfavourable position (the four axles
    anywhere along the track, the distributed load on the parts of the influence line of the
    adverse sign, interrupted over the axle group), so the extremes of several tracks add.

    Parameters
    ----------
    bridge : Bridge
    quantity, where, extra
        The channel (see `influence_line`).
    tracks : int or sequence of int
        Loaded tracks.
    lm71 : LM71, optional
        Default ``LM71()`` (α = 1).

    Returns
    -------
    LM71Effect
    """
    lm = LM71() if lm71 is None else lm71
    if not isinstance(lm, LM71):
        raise ValueError(f"lm71 must be an LM71, got {type(lm).__name__}")
    tracks = (tracks,) if isinstance(tracks, (int, np.integer)) else tuple(tracks)
    if not tracks or len(set(tracks)) != len(tracks):
        raise ValueError(f"tracks = {tracks!r} must list distinct track indices")
    per, s_max, s_min = [], [], []
    for t in tracks:
        il = influence_line(bridge, quantity, where, extra, t, lm.lateral_offset)
        hi, shi, lo, slo = _one_track(il, lm)
        per.append((hi, lo))
        s_max.append(shi)
        s_min.append(slo)
    return LM71Effect(float(sum(p[0] for p in per)), float(sum(p[1] for p in per)), tracks,
                      tuple(s_max), tuple(s_min), tuple(per), lm.alpha,
                      (quantity, where, extra))


# ----------------------------------------------------------------------------- SW/0, SW/2


@dataclass(frozen=True)
class SWModel:
    """EN 1991-2 Load Model SW/0 or SW/2 (6.3.3): two lengths ``a`` loaded at ``q``, ``c``
    apart (values: ``vbi_mc/data/en1991_2.toml`` [sw], status verify).

    ``alpha`` multiplies the loads only for a model that takes it (SW/0; SW/2 does not).
    """

    name: str = "SW/0"
    alpha: float = 1.0

    def __post_init__(self):
        if self.name not in data()["sw"]["models"]:
            raise ValueError(f"SW model {self.name!r} is unknown: allowed "
                             f"{list(data()['sw']['models'])}")
        finite("SWModel.alpha", self.alpha, 0.0, strict=True)

    @property
    def _values(self):
        return data()["sw"]["models"][self.name]

    @property
    def q(self):
        """Distributed load of each length, N/m (α included where the model takes it)."""
        return self._values["q_kN_per_m"] * KN * self.factor

    @property
    def factor(self):
        return self.alpha if self._values["alpha"] else 1.0

    @property
    def a(self):
        return float(self._values["a_m"])

    @property
    def c(self):
        return float(self._values["c_m"])

    @property
    def status(self):
        return data()["sw"]["status"]


def sw_extremes(bridge, quantity, where=None, extra=None, tracks=(0,), model=None):
    """Largest and smallest static effect of an SW model on a channel, one per loaded track
    (placed independently), as `lm71_extremes`; both lengths loaded in full (see the data
    file's ``placement``). Returns (max, min)."""
    model = SWModel() if model is None else model
    tracks = (tracks,) if isinstance(tracks, (int, np.integer)) else tuple(tracks)
    hi = lo = 0.0
    for t in tracks:
        il = influence_line(bridge, quantity, where, extra, t)
        x = il.grid()
        v = il(x)
        cum = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(x))])

        def integral(a, b, x=x, cum=cum):
            a, b = (np.clip(u, 0.0, bridge.length) for u in (a, b))
            return np.interp(b, x, cum) - np.interp(a, x, cum)

        a, c = model.a, model.c
        # the effect is piecewise quadratic in the start: its breaks (a block end on a node)
        # and a 1 cm grid between them
        starts = np.unique(np.concatenate([x - d for d in (0.0, a, a + c, 2 * a + c)]
                                          + [np.arange(-(2 * a + c), bridge.length, 0.01)]))
        effect = model.q * (integral(starts, starts + a)
                            + integral(starts + a + c, starts + 2 * a + c))
        hi += max(float(effect.max()), 0.0)
        lo += min(float(effect.min()), 0.0)
    return hi, lo


# ----------------------------------------------------------------------------- Annex D


@dataclass(frozen=True, eq=False)
class FatigueTrain:
    """An EN 1991-2 Annex D train type.

    Attributes
    ----------
    number : int
    name : str
    speed_kmh : float
    positions : ndarray
        Axle positions behind the leading axle, m.
    loads : ndarray
        Axle loads, N.
    length : float
        Over the vehicle ends, m.
    """

    number: int
    name: str
    speed_kmh: float
    positions: np.ndarray
    loads: np.ndarray
    length: float

    @property
    def mass_t(self):
        """Mass in t with EN's convention 1 t ↔ 10 kN."""
        return float(self.loads.sum() / (10.0 * KN))

    def train(self):
        """The type as a `vbi_mc.Train` of moving forces."""
        return moving_forces(self.loads, self.positions, name=f"EN 1991-2 Annex D type "
                             f"{self.number}")


def _vehicle_axles(spec):
    g = np.asarray(spec["geometry_m"], dtype=float)
    loads = np.asarray(spec["loads_kN"], dtype=float) * KN
    if g.size != loads.size + 1:
        raise ValueError("an Annex D vehicle needs one more distance than axles")
    pos = np.cumsum(g)[:-1]
    return pos, loads, float(g.sum())


@cache
def annex_d_train(number):
    """EN 1991-2 Annex D.3 train type 1..12 as a `FatigueTrain`."""
    types = data()["annex_d"]["types"]
    key = str(number)
    if key not in types:
        raise ValueError(f"Annex D train type {number!r} is unknown: allowed 1..{len(types)}")
    t = types[key]
    vehicles = data()["annex_d"]["vehicles"]
    pos, loads, x0 = [], [], 0.0
    for name, count in t["formation"]:
        vp, vl, ell = _vehicle_axles(vehicles[name])
        for _ in range(int(count)):
            pos.append(x0 + vp)
            loads.append(vl)
            x0 += ell
    pos = np.concatenate(pos)
    return FatigueTrain(int(number), t["name"], float(t["speed_kmh"]), pos - pos[0],
                        np.concatenate(loads), x0)


@dataclass(frozen=True)
class TrafficMix:
    """An EN 1991-2 Annex D.3 traffic mix.

    Attributes
    ----------
    key, name : str
    trains_per_day : dict
        Train type number → trains per day.
    status : str
    """

    key: str
    name: str
    trains_per_day: dict
    status: str

    @property
    def volume_t_per_year(self):
        """Σ trains/day · mass · 365, t/year (1 t ↔ 10 kN)."""
        return 365.0 * sum(n * annex_d_train(t).mass_t for t, n in self.trains_per_day.items())

    def to_frame(self):
        import pandas as pd

        rows = [dict(mix=self.key, type=t, name=annex_d_train(t).name, trains_per_day=n,
                     speed_kmh=annex_d_train(t).speed_kmh, mass_t=annex_d_train(t).mass_t,
                     status=self.status) for t, n in self.trains_per_day.items()]
        return pd.DataFrame(rows)


MIXES = tuple(data()["annex_d"]["mixes"])


def traffic_mix(key="standard"):
    """The Annex D.3 traffic mix ``key`` in {"standard", "heavy", "light"}."""
    mixes = data()["annex_d"]["mixes"]
    if key not in mixes:
        raise ValueError(f"traffic mix {key!r} is unknown: allowed {sorted(mixes)}")
    m = mixes[key]
    return TrafficMix(key, m["name"], {int(k): float(v) for k, v in m["trains_per_day"].items()},
                      m["status"])


def fatigue_dynamic_factor(speed_kmh, determinant_length):
    """Dynamic enhancement of a real train for fatigue, EN 1991-2 D.1(2): 1 + ½(φ' + ½φ'').

    φ' = K/(1 − K + K⁴), K = v/160 for L_Φ <= 20 m, v/(47.16·L_Φ^0.408) above (v in m/s);
    φ'' = 0.56·exp(−L_Φ²/100).

    Parameters
    ----------
    speed_kmh : float
        Train speed (0 < v; the annex's trains run at most 250 km/h).
    determinant_length : float
        L_Φ in m.
    """
    v = finite("speed_kmh", speed_kmh, 0.0, strict=True) / 3.6
    L = finite("determinant_length", determinant_length, 0.0, strict=True)
    k = v / 160.0 if L <= 20.0 else v / (47.16 * L**0.408)
    phi1 = k / (1.0 - k + k**4)
    phi2 = 0.56 * math.exp(-(L**2) / 100.0)
    return 1.0 + 0.5 * (phi1 + 0.5 * phi2)
