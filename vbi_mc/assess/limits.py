"""Serviceability limits of the codes, as data, and their evaluation (paper Table 4).

A `Limit` says which code and clause, which quantity, the limit (or limits by speed band), how the
quantity is evaluated and how sure we are of the number (``status``: "as quoted by the paper",
"checked", or "verify" for commonly quoted values not read in the primary source; see
``shared/reference/standards.md`` §3). `measure` turns a `Response` into the quantities, per
location; `check` compares any such values — one passage, or arrays of many — with the limits
and returns rows: code, clause, quantity, location, value, limit, utilisation, pass.

Quantities
----------
``deflection_ratio``
    max |v| at a span's mid-span (centroid, as in the paper) divided by the span length.
``deflection_ratio_track``
    EN 1990 A2.4.4.2.3(2) measures the deflection "along any track": max |v + e·φ| under each
    track (the rail line of the track centre, eccentricity e), over stations at 0.40, 0.45,
    0.50, 0.55 and 0.60 of each span (the largest deflection of a span of a continuous girder
    lies near, not at, its middle), divided by the span. Under an eccentric track the torsion
    adds e·φ to the centroid deflection, so this is the larger of the two.
``twist_uic``
    the change of the deck's transverse slope over 3 m, per 1 m transverse, |φ(x+3) − φ(x)|·1 m
    (the paper's reading of the UIC limit "0.4 mm per 3 m longitudinal and 1 m transverse").
``deck_twist``
    EN 1990 A2.4.4.2.2: the twist of a track of gauge s = 1.435 m over 3 m,
    |s·φ(x+3) − s·φ(x)|, from the deflections under its two rails (v ± s/2·φ).
``total_twist``
    EN 1990 A2.4.4.2.2(3): the deck twist above plus the twist the track already has without
    traffic (its design twist, e.g. in a transition curve; `measure`'s ``design_twist``, default
    0 m, stated in the check's description).
``deck_acceleration``
    max |a| of the vertical deck acceleration at the points, at the centroid and under each
    track, counting the frequencies up to f_max = max(30 Hz, 1.5 f₁, f₃) in full (`deck_filter`:
    flat to f_max, −31 dB at 2 f_max).
``body_acceleration``
    max |vertical acceleration| of any car body's centre of gravity (passenger comfort).

Twist is evaluated over 3 m windows on both sides of every support (where the deck's rotation is
restrained and the rotation gradient is largest; off the deck the track is taken as untwisted)
and centred on every output point.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numba
import numpy as np

from vbi_mc.solve.modal import en1990_f_max

GAUGE = 1.435          # m, standard gauge
TWIST_BASE = 3.0       # m
DEFLECTION_STATIONS = (0.40, 0.45, 0.50, 0.55, 0.60)   # fractions of each span
DESIGN_TWIST = 0.0     # m over 3 m: default track design twist for the total-twist check


def train_speed(speed_kmh, field="speed_kmh"):
    """Speeds as a float or array, refusing negative and NaN values."""
    a = np.asarray(speed_kmh, dtype=float)
    bad = ~np.isfinite(a) | (a < 0)
    if np.any(bad):
        first = a[bad].flat[0]
        raise ValueError(f"{field} = {first!r} is not allowed: a train speed >= 0 km/h")
    return float(a) if a.ndim == 0 else a


@dataclass(frozen=True)
class Limit:
    """One code check.

    Parameters
    ----------
    code, clause : str
    quantity : str
        One of `QUANTITIES`.
    limit : float or tuple of (speed_kmh_upper, limit)
        A single value, or limits by speed band: the first band whose upper speed is >= the
        train speed applies.
    unit : str
    description : str
        How the value is evaluated, in words.
    status : str
    key : str
        Short name used in result tables (``limit_<key>_utilisation``).
    """

    code: str
    clause: str
    quantity: str
    limit: object
    unit: str
    description: str
    status: str
    key: str = ""

    def __post_init__(self):
        if self.quantity not in QUANTITIES:
            raise ValueError(f"Limit quantity {self.quantity!r} is unknown: allowed "
                             f"{sorted(QUANTITIES)}")
        values = ([v for _, v in self.limit] if isinstance(self.limit, tuple)
                  else [self.limit])
        for v in values:
            if not (math.isfinite(float(v)) and float(v) > 0):
                raise ValueError(f"Limit {self.code} {self.quantity}: limit {v!r} must be a "
                                 "positive number")
        if isinstance(self.limit, tuple):
            uppers = [float(u) for u, _ in self.limit]
            if uppers != sorted(uppers) or len(set(uppers)) != len(uppers) or uppers[0] < 0:
                raise ValueError(f"Limit {self.code} {self.quantity}: the speed bands' upper "
                                 f"speeds {uppers} must increase from >= 0 km/h")

    def value_at(self, speed_kmh=None):
        """The limit for a train speed (km/h); bands need a speed (>= 0, not NaN)."""
        if not isinstance(self.limit, tuple):
            return float(self.limit)
        if speed_kmh is None:
            raise ValueError(f"{self.code} {self.quantity}: the limit depends on speed; give "
                             "speed_kmh")
        speed_kmh = train_speed(speed_kmh)
        for upper, value in self.limit:
            if speed_kmh <= upper:
                return float(value)
        return float(self.limit[-1][1])


QUANTITIES = ("deflection_ratio", "deflection_ratio_track", "twist_uic", "deck_twist",
              "total_twist", "deck_acceleration", "body_acceleration")

DEFAULT_LIMITS = (
    Limit("UIC", "as quoted in Song & Choi Table 4", "deflection_ratio", 1 / 1700, "-",
          "max |v| at mid-span / span", "as quoted by the paper", key="uic_deflection"),
    Limit("UIC", "as quoted in Song & Choi Table 4", "twist_uic", 0.4e-3, "m",
          "|Δφ| over 3 m × 1 m transverse", "as quoted by the paper", key="uic_twist"),
    Limit("Shinkansen", "as quoted in Song & Choi Table 4", "deflection_ratio", 1 / 1800, "-",
          "max |v| at mid-span / span", "as quoted by the paper", key="shinkansen_deflection"),
    Limit("EN 1990", "A2.4.4.2.1 (ballasted track)", "deck_acceleration", 3.5, "m/s²",
          "max |a| up to f_max = max(30 Hz, 1.5 f1, f3) in full", "3.5 checked; f_max verify",
          key="en1990_deck_acc_ballasted"),
    Limit("EN 1990", "A2.4.4.2.1 (direct fastening)", "deck_acceleration", 5.0, "m/s²",
          "max |a| up to f_max = max(30 Hz, 1.5 f1, f3) in full", "verify",
          key="en1990_deck_acc_direct"),
    Limit("EN 1990", "A2.4.4.2.2", "deck_twist", ((120.0, 4.5e-3), (200.0, 3.0e-3),
                                                  (math.inf, 1.5e-3)), "m",
          "twist over 3 m, gauge 1.435 m, by speed band", "verify", key="en1990_deck_twist"),
    Limit("EN 1990", "A2.4.4.2.2(3)", "total_twist", 7.5e-3, "m",
          "deck twist over 3 m (gauge 1.435 m) + the track's design twist (default 0 m)",
          "verify", key="en1990_total_twist"),
    Limit("EN 1990", "A2.4.4.2.3", "deflection_ratio_track", 1 / 600, "-",
          "max |v + e·φ| along each track (0.40-0.60 of each span) / span", "verify",
          key="en1990_deflection_l600"),
    Limit("EN 1990", "A2.4.4.3 comfort: very good", "body_acceleration", 1.0, "m/s²",
          "max |car-body vertical acceleration|", "verify", key="en1990_comfort_very_good"),
    Limit("EN 1990", "A2.4.4.3 comfort: good", "body_acceleration", 1.3, "m/s²",
          "max |car-body vertical acceleration|", "verify", key="en1990_comfort_good"),
    Limit("EN 1990", "A2.4.4.3 comfort: acceptable", "body_acceleration", 2.0, "m/s²",
          "max |car-body vertical acceleration|", "verify", key="en1990_comfort_acceptable"),
)


# ----------------------------------------------------------------------------- kernels


def lowpass(history, dt, cutoff_hz, order=4, lengths=None):
    """Zero-phase Butterworth low-pass of histories along axis 0 (time).

    ``scipy.signal.sosfiltfilt`` with its default odd padding of 3·(2·sections + 1) steps,
    compiled over a batch of histories at once (`_filtfilt`: the same operations in the same
    order, so the same numbers; tests/test_limits.py). ``lengths`` (B,): column b is a history
    of its first lengths[b] steps only (a batch of simulations of different durations), filtered
    as if alone and holding its last value after them.
    """
    nyquist = 0.5 / dt
    if not 0 < cutoff_hz < nyquist:
        raise ValueError(f"cutoff_hz = {cutoff_hz!r} must lie in (0, {nyquist:g}) Hz for "
                         f"dt = {dt:g} s")
    sos, zi = _butter(order, cutoff_hz / nyquist)
    x = np.asarray(history, dtype=float)
    edge = 3 * (2 * sos.shape[0] + 1)
    flat = x.reshape(x.shape[0], -1) if x.ndim else x
    n = np.full(flat.shape[1] if x.ndim else 1, x.shape[0] if x.ndim else 0, dtype=np.intp)
    if lengths is not None:
        n = np.minimum(np.broadcast_to(np.asarray(lengths, dtype=np.intp), n.shape), n)
    if x.ndim == 0 or x.size == 0 or n.min() <= edge:
        if lengths is not None and x.ndim and np.any(n < x.shape[0]):
            raise ValueError(f"lengths must exceed the filter's padding ({edge} steps)")
        import scipy.signal

        return scipy.signal.sosfiltfilt(sos, x, axis=0)      # its messages for short input
    out = np.empty(flat.shape)
    for b in range(0, flat.shape[1], _BLOCK):
        cols = slice(b, b + _BLOCK)
        out[:, cols] = _filtfilt(sos, zi, np.ascontiguousarray(flat[:, cols]), edge,
                                 np.ascontiguousarray(n[cols]))
    return out.reshape(x.shape)


# histories filtered together: 32 lanes of independent recurrences ran 1.8-2.4 times faster per
# history than 8 (records of 1,000-12,000 steps, AVX2); 64 lanes' 128 state values do not fit
# in AVX2's 16 vector registers and ran slower than 16 lanes
_BLOCK = 32


@lru_cache(maxsize=64)
def _butter(order, wn):
    """Butterworth sections and their step-response initial state, designed once per (order,
    normalised cut-off): a campaign filters every passage's accelerations with the same few.
    (scipy.signal is imported here, not with the module: it is a fifth of a worker's start.)"""
    import scipy.signal

    sos = scipy.signal.butter(order, wn, output="sos")
    if np.any(sos[:, 2] == 0) or np.any(sos[:, 5] == 0):
        raise ValueError(f"a Butterworth of order {order} has a first-order section: use an "
                         "even order")
    return sos, scipy.signal.sosfilt_zi(sos)


@numba.njit(cache=True, nogil=True)
def _sections(sos, z, y):
    """Second-order sections (transposed direct form II, as scipy's ``sosfilt``) over the rows
    of y (n, B) in place, from the state z (sections, 2, B). Each section runs over the whole
    record before the next (its input is the one before's output, step by step, so each
    history's arithmetic is that of sosfilt); the batch is the inner loop, whose independent
    recurrences keep the vector units busy, and a section's state stays in registers."""
    n, nb = y.shape
    for s in range(sos.shape[0]):
        b0, b1, b2, a1, a2 = sos[s, 0], sos[s, 1], sos[s, 2], sos[s, 4], sos[s, 5]
        z0, z1 = z[s, 0].copy(), z[s, 1].copy()
        for i in range(n):
            row = y[i]
            for b in range(nb):
                c = row[b]
                new = b0 * c + z0[b]
                z0[b] = b1 * c - a1 * new + z1[b]
                z1[b] = b2 * c - a2 * new
                row[b] = new


@numba.njit(cache=True, nogil=True)
def _initial_state(zi, first, z):
    """z = zi·first: sosfilt_zi's steady state scaled to each column's first value."""
    for s in range(zi.shape[0]):
        for j in range(2):
            for b in range(first.size):
                z[s, j, b] = zi[s, j] * first[b]


@numba.njit(cache=True, nogil=True)
def _filtfilt(sos, zi, x, edge, n):
    """``sosfiltfilt(sos, x[:n[b], b])`` of every column b of x (rows, B), odd padding of
    ``edge`` steps: the extended history filtered forwards, then its reverse forwards (each
    column reversed about its own end); rows from n[b] on hold the column's last value. The
    loops run along the rows (each touches a row of the batch at a time)."""
    rows, nb = x.shape
    span = n.max() + 2 * edge
    ext = np.zeros((span, nb))
    for k in range(edge):
        for b in range(nb):
            ext[k, b] = 2 * x[0, b] - x[edge - k, b]
    for i in range(rows):
        for b in range(nb):
            if i < n[b]:
                ext[edge + i, b] = x[i, b]
    for k in range(edge):
        for b in range(nb):
            m = n[b]
            ext[m + edge + k, b] = 2 * x[m - 1, b] - x[m - 2 - k, b]
    z = np.empty((sos.shape[0], 2, nb))
    _initial_state(zi, ext[0], z)
    _sections(sos, z, ext)
    last = n + 2 * edge - 1
    rev = np.zeros((span, nb))              # the reverse of each column, from its own end
    for i in range(span):
        for b in range(nb):
            if i <= last[b]:
                rev[i, b] = ext[last[b] - i, b]
    _initial_state(zi, rev[0], z)
    _sections(sos, z, rev)
    out = np.empty((rows, nb))
    for i in range(rows):
        for b in range(nb):
            m = n[b]
            out[i, b] = rev[last[b] - edge - i, b] if i < m else rev[last[b] - edge - m + 1, b]
    return out


def acceleration_cutoff(bridge):
    """EN 1990 A2.4.4.2.1 frequency limit for deck acceleration: max(30 Hz, 1.5 f₁, f₃)
    (`vbi_mc.solve.modal.en1990_f_max`, which also sets the moving-force path's modes)."""
    return en1990_f_max(bridge)


# EN 1990 A2.4.4.2.1 counts the frequencies (with their mode shapes) up to f_max: the deck
# acceleration's filter passes them in full. A zero-phase Butterworth (filtered forward and
# back, so its gain is |H|²) of order 8 with its cut-off at 1.6·f_max has a gain of 0.9995 at
# f_max and 0.027 (−31 dB) at 2·f_max; the order-4 filter at f_max used before had 0.5 at f_max,
# which halved the third mode of a simply supported span (f₃ = f_max).
DECK_FILTER_ORDER = 8
DECK_FILTER_FACTOR = 1.6


def deck_filter(history, dt, f_max, lengths=None):
    """The deck acceleration as EN 1990 counts it: flat to ``f_max``, filtered above
    (``lengths`` as `lowpass`)."""
    return lowpass(history, dt, DECK_FILTER_FACTOR * f_max, DECK_FILTER_ORDER, lengths)


def deck_filter_gain(f, f_max):
    """The zero-phase gain of `deck_filter` at frequency ``f`` (Hz)."""
    ratio = np.asarray(f, dtype=float) / (DECK_FILTER_FACTOR * f_max)
    return 1.0 / (1.0 + ratio ** (2 * DECK_FILTER_ORDER))


def deck_filter_description(f_max):
    """What the deck-acceleration filter is, for meta.json and the report."""
    return {"f_max_hz": float(f_max), "rule": "max(30 Hz, 1.5 f1, f3), EN 1990 A2.4.4.2.1",
            "filter": f"zero-phase Butterworth, order {DECK_FILTER_ORDER}, cut-off "
                      f"{DECK_FILTER_FACTOR:g} f_max = {DECK_FILTER_FACTOR * f_max:.4g} Hz",
            "gain_at_f_max": float(deck_filter_gain(f_max, f_max)),
            "gain_at_2_f_max": float(deck_filter_gain(2 * f_max, f_max))}


def cross_level(phi, gauge=GAUGE):
    """Difference of the rail deflections of a track of ``gauge`` for a deck rotation φ (m)."""
    return gauge * np.asarray(phi, dtype=float)


def twist(phi_start, phi_end, gauge=GAUGE):
    """Twist over a base: change of the cross-level between its two ends (m)."""
    return cross_level(phi_end, gauge) - cross_level(phi_start, gauge)


def twist_windows(bridge, base=TWIST_BASE):
    """3 m windows (label, x_start, x_end) where twist is evaluated; off-deck ends are None."""
    from vbi_mc.model.bridge import SUPPORT_KINDS

    out = []
    for node, kind in bridge.supports:
        x = float(bridge.nodes[node])
        holds_phi = 2 in SUPPORT_KINDS[kind]
        for lo, hi in ((x - base, x), (x, x + base)):
            a = None if lo < 0 else lo
            b = None if hi > bridge.length else hi
            if (a is None or b is None) and holds_phi:
                continue  # untwisted track onto a section that cannot rotate: no twist
            out.append((f"support {x:g} m [{lo:g}, {hi:g}]", a, b))
    for label, x in bridge.points.items():
        lo, hi = max(0.0, x - base / 2), min(bridge.length, x + base / 2)
        out.append((f"{label} [{lo:g}, {hi:g}]", lo, hi))
    return out


# ----------------------------------------------------------------------------- measuring


def _peak(a):
    return np.abs(np.asarray(a)).max(axis=0)


def _squeeze(a):
    a = np.asarray(a)
    return float(a) if a.ndim == 0 else a


def spans(bridge):
    """(label, mid-span x, span length) of every span between supports."""
    sup = bridge.support_positions
    out = []
    for i, (a, b) in enumerate(zip(sup[:-1], sup[1:], strict=True)):
        out.append((f"span {i + 1}", 0.5 * (a + b), b - a))
    return out


def _check_quantities(quantities):
    unknown = [q for q in quantities if q not in QUANTITIES]
    if unknown:
        raise ValueError(f"quantities {unknown} are unknown: allowed {list(QUANTITIES)}")


def track_stations(bridge, stations=DEFLECTION_STATIONS):
    """(label, x positions, span length) of every span, at ``stations`` (fractions of a span)."""
    fr = np.asarray(stations, dtype=float)
    if fr.size == 0 or np.any(~np.isfinite(fr)) or np.any((fr <= 0) | (fr >= 1)):
        raise ValueError(f"stations = {stations!r} must be fractions of a span in (0, 1)")
    sup = bridge.support_positions
    out = []
    for i, (a, b) in enumerate(zip(sup[:-1], sup[1:], strict=True)):
        out.append((f"span {i + 1}", tuple(float(a + f * (b - a)) for f in fr), b - a))
    return out


def channels_needed(bridge, quantities=QUANTITIES):
    """(peak channels, history channels) that `measure` reads (see
    `vbi_mc.solve.response.channel`)."""
    from vbi_mc.solve.response import channel

    _check_quantities(quantities)
    peaks, hists = [], []
    if "deflection_ratio" in quantities:
        peaks += [channel(bridge, "deflection", mid) for _, mid, _ in spans(bridge)]
    if "deflection_ratio_track" in quantities:
        peaks += [channel(bridge, "deflection", x, t)
                  for _, stations, _ in track_stations(bridge)
                  for x in stations for t in range(len(bridge.tracks))]
    if {"twist_uic", "deck_twist", "total_twist"} & set(quantities):
        peaks += [channel(bridge, "twist", (a, b)) for _, a, b in twist_windows(bridge)]
    if "deck_acceleration" in quantities:
        for label in bridge.points:
            hists += [channel(bridge, "acceleration", label, t)
                      for t in (None, *range(len(bridge.tracks)))]
    return peaks, hists


def measure(res, quantities=QUANTITIES, design_twist=DESIGN_TWIST):
    """The quantities of a `Response`: dict quantity → dict location → value (float, or (B,)).

    Parameters
    ----------
    res : Response
    quantities : sequence of str
        Any of `QUANTITIES`.
    design_twist : float
        The track's own twist over 3 m without traffic (m, >= 0), added to the deck twist for
        ``total_twist`` (EN 1990 A2.4.4.2.2(3)); default 0.
    """
    _check_quantities(quantities)
    design_twist = float(design_twist)
    if not (math.isfinite(design_twist) and design_twist >= 0):
        raise ValueError(f"design_twist = {design_twist!r} must be a twist >= 0 m over 3 m")
    bridge = res.bridge
    out = {}
    if "deflection_ratio" in quantities:
        out["deflection_ratio"] = {label: res.peak("deflection", mid) / span
                                   for label, mid, span in spans(bridge)}
    if "deflection_ratio_track" in quantities:
        along = {}
        for label, stations, span in track_stations(bridge):
            for t in range(len(bridge.tracks)):
                peaks = [np.asarray(res.peak("deflection", x, t)) for x in stations]
                along[f"{label} track {t}"] = _squeeze(np.max(peaks, axis=0)) / span
        out["deflection_ratio_track"] = along
    if {"twist_uic", "deck_twist", "total_twist"} & set(quantities):
        uic, deck = {}, {}
        for label, a, b in twist_windows(bridge):
            base = res.peak("twist", (a, b))          # |Δφ| over the window
            uic[label] = base * 1.0                   # per 1 m transverse
            deck[label] = base * GAUGE
        if "twist_uic" in quantities:
            out["twist_uic"] = uic
        if "deck_twist" in quantities:
            out["deck_twist"] = deck
        if "total_twist" in quantities:
            out["total_twist"] = {k: v + design_twist for k, v in deck.items()}
    if "deck_acceleration" in quantities:
        dt = res.t[1] - res.t[0]
        cut = acceleration_cutoff(bridge)
        acc = {}
        for label in bridge.points:
            for track in (None, *range(len(bridge.tracks))):
                name = label if track is None else f"{label} track {track}"
                hist = res.acceleration(label, track)
                acc[name] = (_peak(deck_filter(hist, dt, cut, res.steps))
                             if res.model != "static" else _peak(hist))
        out["deck_acceleration"] = acc
    if "body_acceleration" in quantities and res.has_vehicles:
        out["body_acceleration"] = {"all car bodies": res.peak_body_acceleration()}
    return out


def check(values, limits=DEFAULT_LIMITS, speed_kmh=None):
    """Compare measured values with limits.

    Parameters
    ----------
    values : dict or Response
        quantity → location → value (float or array over passages), as `measure` returns; a
        `Response` is measured first.
    limits : sequence of Limit
    speed_kmh : float or array, optional
        Train speed, for limits given by speed band (default: the response's fastest train);
        negative or NaN speeds are refused.

    Returns
    -------
    pandas.DataFrame
        One row per limit and location (array values give array cells).
    """
    import pandas as pd

    from vbi_mc.solve.response import Response

    if isinstance(values, Response):
        if speed_kmh is None:
            speed_kmh = max(p.speed_kmh for p in values.passages)
        values = measure(values)
    if speed_kmh is not None:
        speed_kmh = train_speed(speed_kmh)
    rows = []
    for lim in limits:
        for location, value in values.get(lim.quantity, {}).items():
            if isinstance(lim.limit, tuple):
                limit = (np.vectorize(lim.value_at)(speed_kmh) if np.ndim(speed_kmh)
                         else lim.value_at(speed_kmh))
            else:
                limit = lim.value_at()
            util = np.asarray(value) / limit
            rows.append(dict(code=lim.code, clause=lim.clause, quantity=lim.quantity,
                             location=location, value=value, limit=limit, unit=lim.unit,
                             utilisation=util if np.ndim(util) else float(util),
                             **{"pass": (util <= 1.0) if np.ndim(util) else bool(util <= 1.0)},
                             status=lim.status))
    return pd.DataFrame(rows)
