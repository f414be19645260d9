"""Railway fatigue by damage-equivalent factors (the λ-methods), beside simulated traffic.

* EN 1992-2 Annex NN.3.1 (reinforcing and prestressing steel in concrete railway bridges):
  Δσ_s,equ = λ_s·Φ·Δσ_s,71, λ_s = λ_s,1·λ_s,2·λ_s,3·λ_s,4 with λ_s,2 = (Vol/25e6)^(1/k2)
  (traffic volume, t/year per track), λ_s,3 = (N_years/100)^(1/k2) (design life) and
  λ_s,4 = (n + (1 − n)s₁^k2 + (1 − n)s₂^k2)^(1/k2) (two tracks, s_i = Δσ_i/Δσ_1+2, n = 0.12);
  verified as γ_F,fat·Δσ_s,equ(N*) <= Δσ_Rsk(N*)/γ_S,fat (EN 1992-1-1 Eq. 6.71).
* EN 1993-2 §9.5.3 (steel details): Δσ_E2 = λ·Φ₂·Δσ_71, λ = λ1·λ2·λ3·λ4 <= λ_max = 1.4, with
  the same forms at slope 5; verified as γ_Ff·Δσ_E2 <= Δσ_C/γ_Mf.
* Δσ_71 is the range of the stress at the detail under LM71 (α = 1) in its most unfavourable
  positions (`vbi_mc.assess.codes.load_models.lm71_extremes`), both tracks loaded when λ4 is used.
* λ1 (λ_s,1) against the critical length: `code_lambda1` reads the EN 1993-2 Table 9.3 and EN
  1992-2 NN.2/NN.3 values of ``vbi_mc/data/railway_fatigue.toml``, a secondary transcription
  (status shown with every use); a user table (`Lambda1Table`) or number; or `lambda1_derived`,
  the λ1 that the Annex D traffic mix gives on the bridge's own influence line (25e6 t/year,
  100 years, one track, the D.1 dynamic enhancement per train, Miner on the slope k) — derived,
  not the code's value, shown beside the table's. `critical_length` says which L and which
  part of the structure a point takes (an assumption for continuous girders, stated).
* `compare_with_simulation`: the λ-method's damage-equivalent range and utilisation beside the
  Miner damage of simulated traffic (damage per passage × trains per day × 365 × life),
  converted to the same damage-equivalent range at N*.

Stresses in Pa (tables in MPa, named so); traffic in t/year; lives in years.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from functools import cache
from importlib import resources

import numpy as np

from vbi_mc.assess import fatigue
from vbi_mc.assess.codes import dynamic_factors as dyn
from vbi_mc.assess.codes import load_models as lm
from vbi_mc.assess.codes.lambda1 import (  # noqa: F401  (λ1's owner; the old names)
    Lambda1,
    Lambda1Table,
    code_lambda1,
    critical_length_of,
)
from vbi_mc.checks import positive

MPA = 1.0e6
CODES = ("EN 1992-2", "EN 1993-2")


@cache
def data():
    """λ-method data (``vbi_mc/data/railway_fatigue.toml``) as a dict."""
    text = resources.files("vbi_mc").joinpath("data/railway_fatigue.toml").read_text()
    return tomllib.loads(text)


def _ref():
    return data()["reference"]


# ----------------------------------------------------------------------------- λ factors


def lambda2(volume_t_per_year, slope):
    """λ₂ = (Vol/25e6)^(1/k): traffic volume per track (t/year) against the reference."""
    return (positive("volume_t_per_year", volume_t_per_year) / _ref()["volume_t_per_year"]) ** (
        1.0 / positive("slope", slope))


def lambda3(design_life_years, slope):
    """λ₃ = (N_years/100)^(1/k): design life against the reference 100 years."""
    return (positive("design_life_years", design_life_years) / _ref()["design_life_years"]) ** (
        1.0 / positive("slope", slope))


def lambda4(s1, s2=None, slope=5.0, n=0.12):
    """λ₄ = (n + (1 − n)·(s₁^k + s₂^k))^(1/k) for two loaded tracks.

    Parameters
    ----------
    s1, s2 : float
        Δσ₁/Δσ₁₊₂ and Δσ₂/Δσ₁₊₂ (ranges with one track loaded over the range with both);
        s2 defaults to 1 − s1 (EN 1993-2's a and 1 − a).
    slope : float
        k (k2 of the EN 1992 curve, 5 for EN 1993-2).
    n : float
        Share of the traffic that crosses simultaneously (0.12 recommended).
    """
    s1 = float(s1)
    s2 = 1.0 - s1 if s2 is None else float(s2)
    for name, s in (("s1", s1), ("s2", s2)):
        if not (math.isfinite(s) and 0.0 <= s <= 1.0):
            raise ValueError(f"{name} = {s!r} must lie in [0, 1]")
    n = float(n)
    if not 0.0 <= n <= 1.0:
        raise ValueError(f"n = {n!r} must lie in [0, 1]")
    k = positive("slope", slope)
    return (n + (1.0 - n) * (s1**k + s2**k)) ** (1.0 / k)


# ----------------------------------------------------------------------------- details


def _detail_parts(detail):
    """(name, point, height, curve, modular_ratio) of an `extract.Detail`-like object."""
    try:
        fibre = detail.fibre if hasattr(detail, "fibre") else detail.height
        return (detail.name, detail.point, fibre, fatigue.curve(detail.curve),
                detail.modular_ratio)
    except AttributeError:
        raise ValueError("detail must have name, point, fibre, curve and modular_ratio "
                         "(vbi_mc.Detail)") from None


def _steel_factor(modular_ratio):
    return 1.0 if modular_ratio is None else positive("modular_ratio", modular_ratio)


def lm71_stress_ranges(bridge, detail, tracks=(0,), lm71=None):
    """Δσ_71 at a detail and, for two tracks, the one-track ranges for λ₄ (Pa).

    Returns
    -------
    dict
        ``range`` (all ``tracks`` loaded), ``per_track`` (each track alone), ``max``, ``min``.
    """
    _, point, height, _, n = _detail_parts(detail)
    f = _steel_factor(n)
    load = lm.LM71(alpha=1.0) if lm71 is None else lm71
    tracks = tuple(tracks)
    both = lm.lm71_extremes(bridge, "stress", point, height, tracks=tracks, lm71=load)
    per = [lm.lm71_extremes(bridge, "stress", point, height, tracks=(t,), lm71=load)
           for t in tracks]
    return {"range": f * both.range, "max": f * both.max, "min": f * both.min,
            "per_track": tuple(f * p.range for p in per)}


# ----------------------------------------------------------------------------- derived λ1


def _passage_history(il_x, il_v, positions, loads, dx, length):
    """Quasi-static effect of a train (axles at positions behind the first) as it passes."""
    s = np.arange(0.0, length + positions[-1] + dx, dx)
    hist = np.zeros(s.size)
    for p, q in zip(positions, loads, strict=True):
        hist += q * np.interp(s - p, il_x, il_v, left=0.0, right=0.0)
    return hist


def lambda1_derived(bridge, detail, mix="standard", slope=None, track=0, determinant_length=None,
                    maintenance="careful", cycles=None, dx=0.1, residue="half",
                    dynamic_enhancement=True):
    """λ₁ derived from the Annex D traffic mix on the bridge's own influence line.

    The Δσ_equ of the mix at the reference conditions (25e6 t/year on one track, 100 years;
    each train type's stress history from the influence line, times its D.1 dynamic
    enhancement, rainflow-counted, Miner's sum on one slope k) over Φ·Δσ_71:
    λ₁ = Δσ_equ,ref/(Φ·Δσ_71), so that λ₁·λ₂·λ₃·λ₄·Φ·Δσ_71 = Δσ_equ for other traffic.

    Parameters
    ----------
    bridge : Bridge
    detail : vbi_mc.extract.Detail
    mix : str, TrafficMix or dict
        An Annex D mix, or FatigueTrain → trains per day (scaled to the reference volume).
    slope : float, optional
        k: default k2 of an EN 1992 curve, 5 for an EN 1993 curve (the λ-factors' slope).
    track : int
    determinant_length : float, optional
        L_Φ for Φ and the D.1 factors; default Table 6.2 from the bridge's spans.
    maintenance : {"careful", "standard"}
        Φ₂ or Φ₃.
    cycles : float, optional
        N of Δσ_equ(N): N* (EN 1992), 2e6 (EN 1993) by default.
    dx : float
        Step of the passage in m.
    dynamic_enhancement : bool
        Apply the D.1 factor 1 + ½(φ' + ½φ'') to each train (True, as the annex does); False
        gives the quasi-static traffic, to separate the dynamic share.

    Returns
    -------
    dict
        ``lambda1``, ``delta_sigma_equ`` (Pa, at ``cycles``), ``delta_sigma_71`` (Pa), ``Phi``,
        ``per_type`` (type → Σ n Δσ^k per passage, Pa^k), ``status`` = "derived".
    """
    name, point, height, sn, n = _detail_parts(detail)
    trains, mix_label = _mix_trains(mix)
    k = _default_slope(sn) if slope is None else positive("slope", slope)
    N = (sn.reference_cycles if cycles is None else positive("cycles", cycles))
    L_phi = (dyn.determinant_length(dyn.bridge_spans(bridge)).value
             if determinant_length is None else positive("determinant_length", determinant_length))
    phi = dyn.dynamic_factor(L_phi, maintenance)
    f = _steel_factor(n)
    il = lm.influence_line(bridge, "stress", point, height, track)
    il_x = il.grid()
    il_v = f * il(il_x)
    per_type, per_day, volume = {}, 0.0, 0.0
    for train, per_train_day in trains:
        hist = _passage_history(il_x, il_v, train.positions, train.loads, dx, bridge.length)
        if dynamic_enhancement:
            hist = hist * lm.fatigue_dynamic_factor(train.speed_kmh, L_phi)
        ranges, _, counts = fatigue.cycles(hist, residue)
        per_type[train.number] = float(np.sum(counts * ranges**k))
        per_day += per_train_day * per_type[train.number]
        volume += 365.0 * per_train_day * train.mass_t
    scale = _ref()["volume_t_per_year"] / volume
    total = per_day * 365.0 * _ref()["design_life_years"] * scale
    d_equ = (total / N) ** (1.0 / k)
    d71 = f * lm.lm71_extremes(bridge, "stress", point, height, tracks=(track,)).range
    return {"detail": name, "lambda1": d_equ / (phi * d71), "delta_sigma_equ": d_equ,
            "delta_sigma_71": d71, "Phi": phi, "slope": k, "cycles": N, "mix": mix_label,
            "per_type": per_type, "status": "derived (Annex D mix on this bridge; not the code's "
            "figure)"}


def _mix_trains(mix):
    """[(FatigueTrain, trains per day)] and a label, from a mix name, a TrafficMix or a dict."""
    if isinstance(mix, str):
        mix = lm.traffic_mix(mix)
    if isinstance(mix, lm.TrafficMix):
        return [(lm.annex_d_train(t), n) for t, n in mix.trains_per_day.items()], mix.key
    if isinstance(mix, dict) and mix:
        out = []
        for train, n in mix.items():
            if not isinstance(train, lm.FatigueTrain):
                raise ValueError("a traffic dict maps FatigueTrain → trains per day")
            out.append((train, positive(f"trains per day of type {train.number}", n)))
        return out, "user traffic"
    raise ValueError(f"mix = {mix!r}: give 'standard', 'heavy', 'light', a TrafficMix or a dict "
                     "FatigueTrain → trains per day")


def _default_slope(sn):
    if sn.cutoff_cycles is None:          # EN 1992-1-1: k2
        return float(sn.slopes[-1])
    return float(data()["en1993_2"]["slope"])


# ----------------------------------------------------------------------------- λ-method


@dataclass(frozen=True)
class LambdaResult:
    """A λ-method verification of one detail; `to_row` gives the table row.

    Attributes
    ----------
    detail, code, clause : str
    curve : SNCurve
    delta_sigma_71 : float
        Pa (steel stress range under LM71, α = 1).
    tracks : tuple
    determinant_length, Phi : float
    lambda1, lambda2, lambda3, lambda4, lam : float
        The factors and their (capped, for EN 1993-2) product.
    lambda1_source : str
    delta_sigma_equ : float
        Δσ_s,equ(N*) or Δσ_E2, Pa.
    resistance : float
        Δσ_Rsk(N*) or Δσ_C, Pa.
    factors : fatigue.PartialFactors
    utilisation : float
        γ_F·γ_M·Δσ_equ/resistance.
    implied_damage : float
        The life damage the check implies, on the slope the λ factors assume:
        utilisation^k (k = 5 for EN 1993-2 §9.5.3, k2 of the curve for EN 1992-2 NN), so that
        scaling the traffic volume or life by a factor r scales it by r, as λ₂ ∝ V^(1/k) and
        λ₃ ∝ t^(1/k) do.
    lambda1_detail : Lambda1
        λ₁ with its source, status, critical length and assumption.
    """

    detail: str
    code: str
    clause: str
    curve: object
    delta_sigma_71: float
    tracks: tuple
    determinant_length: float
    Phi: float
    lambda1: float
    lambda2: float
    lambda3: float
    lambda4: float
    lam: float
    lambda1_source: str
    delta_sigma_equ: float
    resistance: float
    factors: object
    utilisation: float
    implied_damage: float
    status: str
    lambda1_detail: Lambda1 | None = None

    @property
    def ok(self):
        return self.utilisation <= 1.0

    def to_row(self):
        return {"detail": self.detail, "method": f"λ-method ({self.code})",
                "clause": self.clause, "curve": self.curve.name,
                "delta_sigma_71_MPa": self.delta_sigma_71 / MPA, "tracks": self.tracks,
                "L_phi_m": self.determinant_length, "Phi": self.Phi,
                "lambda1": self.lambda1, "lambda1_source": self.lambda1_source,
                "lambda1_status": self.lambda1_detail.status if self.lambda1_detail else "",
                "critical_length_m": (self.lambda1_detail.critical_length if self.lambda1_detail
                                      else math.nan),
                "critical_length_assumption": (self.lambda1_detail.assumption
                                               if self.lambda1_detail else ""),
                "lambda2": self.lambda2, "lambda3": self.lambda3, "lambda4": self.lambda4,
                "lambda": self.lam, "delta_sigma_equ_MPa": self.delta_sigma_equ / MPA,
                "resistance_MPa": self.resistance / MPA, "gamma_F": self.factors.gamma_F,
                "gamma_M": self.factors.gamma_M, "factors_rule": self.factors.rule,
                "utilisation": self.utilisation, "pass": self.ok,
                "life_damage": self.implied_damage, "status": self.status}


def lambda_method(bridge, detail, code=None, lambda1="derived", mix="standard",
                  volume_t_per_year=None, design_life_years=100.0, tracks=(0,),
                  determinant_length=None, critical_length=None, maintenance="careful",
                  partial_factors=None, n_simultaneous=None):
    """The λ-method check of a detail: EN 1992-2 NN.3.1 or EN 1993-2 §9.5.3.

    Parameters
    ----------
    bridge : Bridge
    detail : vbi_mc.extract.Detail
        Point, height (m above the centroid), S-N curve, modular ratio (steel in concrete).
    code : {"EN 1992-2", "EN 1993-2"}, optional
        Default from the curve: EN 1993-2 for EN 1993-1-9 curves, else EN 1992-2.
    lambda1 : float, Lambda1Table, "table" or "derived"
        A value; a table read at ``critical_length``; the code's transcribed table
        (`code_lambda1` for the detail's curve, the part of the structure and ``mix``); or
        `lambda1_derived` on ``mix``.
    mix : str
        Annex D traffic mix for λ₁ (table or derived) and the default volume.
    volume_t_per_year : float, optional
        Traffic per track; default the mix's volume.
    design_life_years : float
    tracks : sequence of int
        Loaded tracks: one (λ₄ = 1) or two (Δσ_71 with both loaded, λ₄ from the one-track
        ranges).
    determinant_length : float, optional
        L_Φ; default Table 6.2 from the spans.
    critical_length : float, optional
        Length at which a λ₁ table is read; default `critical_length` of the detail's point.
    maintenance : {"careful", "standard"}
        Φ₂ (EN 1993-2 uses Φ₂) or Φ₃.
    partial_factors : (γ_F, γ_M), PartialFactors or None
        Default: the curve's recommended factors.
    n_simultaneous : float, optional
        n of λ₄; default 0.12.

    Returns
    -------
    LambdaResult
    """
    name, point, height, sn, n_mod = _detail_parts(detail)
    if code is None:
        code = "EN 1993-2" if sn.cutoff_cycles is not None else "EN 1992-2"
    if code not in CODES:
        raise ValueError(f"code = {code!r} is unknown: allowed {list(CODES)}")
    section = data()["en1992_2" if code == "EN 1992-2" else "en1993_2"]
    k = _default_slope(sn) if code == "EN 1992-2" else float(section["slope"])
    tracks = (tracks,) if isinstance(tracks, (int, np.integer)) else tuple(tracks)
    if len(tracks) not in (1, 2):
        raise ValueError(f"tracks = {tracks!r}: the λ-methods load one or two tracks")
    L_phi = (dyn.determinant_length(dyn.bridge_spans(bridge)).value
             if determinant_length is None else positive("determinant_length", determinant_length))
    phi = dyn.dynamic_factor(L_phi, maintenance)
    ranges = lm71_stress_ranges(bridge, detail, tracks)
    d71 = ranges["range"]
    if d71 <= 0:
        raise ValueError(f"detail {name!r}: LM71 gives no stress range there")
    lam1 = _lambda1(bridge, detail, code, lambda1, mix, k, tracks[0], L_phi, maintenance,
                    critical_length)
    vol = (lm.traffic_mix(mix).volume_t_per_year if volume_t_per_year is None
           else positive("volume_t_per_year", volume_t_per_year))
    lam2 = lambda2(vol, k)
    lam3 = lambda3(design_life_years, k)
    nsim = section["n_simultaneous"] if n_simultaneous is None else n_simultaneous
    lam4 = 1.0 if len(tracks) == 1 else lambda4(ranges["per_track"][0] / d71,
                                                ranges["per_track"][1] / d71, k, nsim)
    lam = lam1.value * lam2 * lam3 * lam4
    if code == "EN 1993-2":
        lam = min(lam, float(section["lambda_max"]))
    d_equ = lam * phi * d71
    pf = fatigue.partial_factors_for(sn, partial_factors)
    util = pf.gamma_F * pf.gamma_M * d_equ / sn.reference_range
    implied = util ** k            # the λ factors' slope, not the curve's (issue 25)
    return LambdaResult(name, code, section["clause"], sn, d71, tracks, L_phi, phi,
                        lam1.value, lam2, lam3, lam4, lam, lam1.source, d_equ,
                        sn.reference_range, pf, util, implied, section["status"], lam1)


def _lambda1(bridge, detail, code, lambda1, mix, slope, track, L_phi, maintenance, given_length):
    point, sn = detail.point, fatigue.curve(detail.curve)
    if isinstance(lambda1, str) and lambda1 == "table":
        L, part, assumed = critical_length_of(bridge, point, given_length)
        lambda1 = code_lambda1(code, sn, part, mix if isinstance(mix, str) else "standard")
    elif isinstance(lambda1, str):
        if lambda1 != "derived":
            raise ValueError(f"lambda1 = {lambda1!r}: give a number, a Lambda1Table, 'table' "
                             "or 'derived'")
        der = lambda1_derived(bridge, detail, mix, slope, track, L_phi, maintenance)
        return Lambda1(der["lambda1"], f"derived from the Annex D {der['mix']} mix on this "
                       "bridge", der["status"], kind="derived")
    elif isinstance(lambda1, Lambda1Table):
        L, _, assumed = critical_length_of(bridge, point, given_length)
    else:
        return Lambda1(positive("lambda1", lambda1), "user", "user", kind="user")
    return Lambda1(lambda1(L), f"{lambda1.source} at L = {L:g} m", lambda1.status, L, assumed)


# ----------------------------------------------------------------------------- comparison


def simulated_equivalent(sn, damage_per_passage, trains_per_day, design_life_years=100.0,
                         days_per_year=365.0, damage_partial_factors=None):
    """Life damage of simulated traffic and its damage-equivalent range at the curve's N_ref.

    Parameters
    ----------
    sn : SNCurve or str
    damage_per_passage : float or array_like
        Miner damage of one passage, computed with ``damage_partial_factors`` (the mean is
        taken over an array of passages, e.g. the speeds of a campaign).
    trains_per_day, design_life_years, days_per_year : float
    damage_partial_factors : (γ_F, γ_M), PartialFactors or None
        The factors the damage was computed with (default: the curve's recommended).

    Returns
    -------
    dict
        ``life_damage`` (factored), ``delta_sigma_equ`` (Pa: the factored equivalent range over
        γ_F·γ_M, comparable with the λ-method's unfactored Δσ_equ), ``utilisation``.
    """
    sn = fatigue.curve(sn)
    d = np.atleast_1d(np.asarray(damage_per_passage, dtype=float))
    if d.size == 0 or np.any(~np.isfinite(d)) or np.any(d < 0):
        raise ValueError("damage_per_passage must be finite numbers >= 0")
    traffic = fatigue.Traffic({"train": float(trains_per_day)}, float(days_per_year),
                              float(design_life_years))
    life = traffic.life_damage({"train": float(d.mean())})
    pf = fatigue.partial_factors_for(sn, damage_partial_factors)
    factored = sn.equivalent_range(life)
    return {"life_damage": life, "delta_sigma_equ": factored / (pf.gamma_F * pf.gamma_M),
            "utilisation": factored / sn.reference_range, "factors": pf,
            "passages": traffic.passages()}


def _lambda_row(result):
    lam = result.to_row()
    return {"detail": result.detail, "method": lam["method"],
            "traffic": "LM71 × Φ × λ", "lambda1": result.lambda1,
            "lambda1_kind": result.lambda1_detail.kind if result.lambda1_detail else "user",
            "critical_length_assumption": lam["critical_length_assumption"],
            "lambda1_source": result.lambda1_source, "lambda1_status": lam["lambda1_status"],
            "critical_length_m": lam["critical_length_m"],
            "delta_sigma_equ_MPa": lam["delta_sigma_equ_MPa"],
            "utilisation": result.utilisation, "life_damage": result.implied_damage,
            "gamma_F": result.factors.gamma_F, "gamma_M": result.factors.gamma_M,
            "Phi": result.Phi, "lambda": result.lam,
            "delta_sigma_71_MPa": lam["delta_sigma_71_MPa"]}


def _simulation_row(result, damage_per_passage, trains_per_day, design_life_years,
                    days_per_year, damage_partial_factors, traffic):
    sim = simulated_equivalent(result.curve, damage_per_passage, trains_per_day, design_life_years,
                               days_per_year, damage_partial_factors)
    return {"detail": result.detail, "method": "Miner, simulated traffic", "traffic": traffic,
            "lambda1": np.nan, "lambda1_kind": "", "critical_length_assumption": "",
            "lambda1_source": "", "lambda1_status": "",
            "critical_length_m": np.nan, "delta_sigma_equ_MPa": sim["delta_sigma_equ"] / MPA,
            "utilisation": sim["utilisation"], "life_damage": sim["life_damage"],
            "gamma_F": sim["factors"].gamma_F, "gamma_M": sim["factors"].gamma_M,
            "Phi": np.nan, "lambda": np.nan, "delta_sigma_71_MPa": np.nan}


def compare_with_simulation(result, damage_per_passage, trains_per_day, design_life_years=100.0,
                            days_per_year=365.0, damage_partial_factors=None, traffic="simulated"):
    """The λ-method result beside the Miner damage of simulated traffic, as a table.

    Parameters
    ----------
    result : LambdaResult or sequence of LambdaResult
        One check, or several of one detail (e.g. λ₁ from the code's table and derived).
    damage_per_passage : float or array_like
        Simulated damage per passage at the same detail (see `simulated_equivalent`).
    trains_per_day, design_life_years, days_per_year : float
    damage_partial_factors : optional
        Factors the simulated damage was computed with.
    traffic : str
        Label of the simulated traffic (e.g. "KTX(15), 120/day").

    Returns
    -------
    pandas.DataFrame
        A row per λ-method result, then the simulation: ``lambda1`` and its source and status,
        ``critical_length_m``, ``delta_sigma_equ_MPa`` at N_ref, ``utilisation``
        (γ_F·γ_M·Δσ_equ/Δσ_ref), ``life_damage``, ``gamma_F``, ``gamma_M`` and descriptive
        columns; and ``ratio_to_lambda``, the equivalent range over the first row's.
    """
    import pandas as pd

    results = [result] if isinstance(result, LambdaResult) else list(result)
    rows = [_lambda_row(r) for r in results]
    rows.append(_simulation_row(results[0], damage_per_passage, trains_per_day,
                                design_life_years, days_per_year, damage_partial_factors,
                                traffic))
    df = pd.DataFrame(rows)
    df["ratio_to_lambda"] = df.delta_sigma_equ_MPa / df.delta_sigma_equ_MPa.iloc[0]
    return df


def lambda_method_table(bridge, details, partial_factors, damage_per_passage, trains_per_day,
                        design_life_years=100.0, traffic="simulated"):
    """The λ-method of every detail that has one, with λ₁ from the code's transcribed table
    (where the detail's curve and critical length have one) and derived, beside the simulated
    traffic's Miner damage, in one table (`compare_with_simulation`).

    ``partial_factors``: (γ_F, γ_M) for all details or a mapping detail name → factors;
    ``damage_per_passage``: detail name → the Miner damage of one simulated passage. Returns
    None when no detail has a λ-method (e.g. only concrete in compression).
    """
    import pandas as pd

    frames = []
    for d in details:
        pf = partial_factors.get(d.name) if isinstance(partial_factors, dict) \
            else partial_factors
        try:
            derived = lambda_method(bridge, d, lambda1="derived", partial_factors=pf,
                                    design_life_years=design_life_years)
        except ValueError:
            continue          # the curve or detail has no λ-method (e.g. concrete)
        try:
            table = lambda_method(bridge, d, lambda1="table", partial_factors=pf,
                                  design_life_years=design_life_years)
        except ValueError as exc:   # no table for the curve, or L outside it: say why
            table = exc
        results = [derived] if isinstance(table, ValueError) else [table, derived]
        frame = compare_with_simulation(results, damage_per_passage[d.name], trains_per_day,
                                        design_life_years, damage_partial_factors=pf,
                                        traffic=traffic)
        if isinstance(table, ValueError):
            missing = {c: np.nan for c in frame.columns} | {
                "detail": d.name, "method": f"λ-method ({derived.code})", "traffic": "",
                "lambda1_kind": "table", "critical_length_assumption": "",
                "lambda1_source": f"no code table: {table}", "lambda1_status": ""}
            frame = pd.DataFrame([missing, *frame.to_dict("records")])
        frames.append(frame)
    return (pd.DataFrame([row for f in frames for row in f.to_dict("records")]) if frames
            else None)
