"""Report section: every value the paper reports beside this campaign's.

For the paper's bridge and train (`is_paper_case`), `paper_comparison` puts each value of the
paper's [results] (``vbi_mc/data/song_choi_2002.toml``) beside this campaign's, with the
difference and, where the paper's own numbers are inconsistent, the evidence.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import scipy.signal

from vbi_mc.assess import columns as colname
from vbi_mc.model import bridges


def is_paper_case(data):
    """Whether the campaign is the paper's: its bridge and a KTX."""
    return data.bridge.name == "song_choi_3span" and data.train.name.startswith("KTX")


def paper_comparison(data):
    """Every value of the paper's [results] beside ours, with the difference (a DataFrame)."""
    paper = bridges.paper_data()["results"]
    runs = data.runs
    model = "3d" if (runs.model == "3d").any() else data.vehicle_model()
    r = runs[runs.model == model]

    def pick(col, speed, dx=None):
        # a point the campaign did not ask for has no column: no value, and a comment says so
        if col not in r:
            return math.nan
        sel = r[(r.speed_kmh == speed) & (r.dx_m.isna() if dx is None else r.dx_m == dx)]
        return float(sel[col].mean()) if len(sel) else math.nan

    f1 = float(data.bridge.frequencies(1)[0])
    d = paper["effective_beating_interval_m"]
    rows = []

    def add(name, ours, key, comment="", index=None, point=None):
        theirs = paper[key] if index is None else paper[key][index]
        if point is not None and point not in data.points:
            comment = f"point {point} is not among the campaign's [outputs] points"
        diff = (ours - theirs) / theirs if np.isfinite(ours) and theirs else math.nan
        rows.append({"quantity": name, "paper": theirs, "vbi-mc": ours,
                     "difference": f"{diff:+.1%}" if np.isfinite(diff) else "–",
                     "comment": comment, "paper key": key})

    add("first natural frequency (Hz)", f1, "fundamental_frequency_hz",
        "section map of the paper's Fig. 9 assumed")
    add("critical speed f1·18.7 m (km/h)", f1 * d * 3.6, "critical_speed_kmh",
        "follows the frequency")
    c400 = pick("defl_C_max_m", 400.0)
    add("max deflection at C, one train, 400 km/h (m)", c400,
        "single_train_max_deflection_C_400kmh_m", "", point="C")
    add("max deflection at C, two trains, 400 km/h, dx = 50 m (m)",
        pick("defl_C_max_m", 400.0, 50.0), "two_trains_max_deflection_C_400kmh_dx50_m",
        "", point="C")
    tb = pick("torsion_B_max_rad", 400.0)
    add("max torsion at B, one train, 400 km/h (rad)", tb,
        "single_train_max_torsion_B_400kmh",
        "statics bounds it: one 17,000 kgf axle at e = 2.5 m at mid-span of a 25 m span of "
        "section c gives T·L/(4GJ) ≈ 1.4e-6 rad; the paper's value is ~20 times more", point="B")
    add("max torsion at B, two trains, 400 km/h, dx = 12.5 m (rad)",
        pick("torsion_B_max_rad", 400.0, 12.5), "two_trains_max_torsion_B_400kmh_dx12_5",
        "as above", point="B")
    b3, b4 = pick("defl_B_max_m", 300.0), pick("defl_B_max_m", 400.0)
    add("deflection increase at B, 300 → 400 km/h, one train (-)", _growth(b3, b4),
        "deflection_increase_B_300_to_400kmh",
        "same trend; the growth depends on how close 400 km/h is to resonance (f1·18.7 m: "
        "466 km/h here, 458 km/h in the paper) and on the paper's irregular profile", point="B")
    c3, c4 = pick("torsion_C_max_rad", 300.0), pick("torsion_C_max_rad", 400.0)
    add("torsion increase at C, 300 → 400 km/h, one train (-)", _growth(c3, c4),
        "torsion_increase_C_300_to_400kmh",
        "the torsion here is quasi-static: the first torsion modes (36.9 Hz) lie far above "
        "the axle-passing frequencies (4.5-6 Hz); the paper's torsion is ~20 times what "
        "statics allows, so its growth cannot be compared", point="C")
    add("Table 4: Δmax/L, one train (-)", c400 / 25.0, "table4_deflection_ratio_1_train",
        "the paper divides 3.890e-4 m by 37.5 m (= 1.037e-5); by the 25 m span it is 1.556e-5",
        point="C")
    add("Table 4: Δmax/L, two trains (-)", pick("defl_C_max_m", 400.0, 50.0) / 25.0,
        "table4_deflection_ratio_2_trains",
        "printed 1.941e-4 is 7.281e-4 / 37.5 m = 1.941e-5 with an exponent misprint; by the "
        "25 m span it is 2.912e-5", point="C")
    _spectral_rows(data, model, paper, add)
    return pd.DataFrame(rows), _table5(r, paper, data.points)


def _growth(before, after):
    """after / before − 1; NaN where before is zero (a 2-D model's torsion) or missing."""
    return after / before - 1.0 if before and np.isfinite(before) else math.nan


def _spectral_rows(data, model, paper, add):
    """The paper's spectral peaks of deflection and torsion beside this campaign's."""
    peaks = _spectral_peaks(data, model)
    for i in range(len(paper["deflection_spectral_peaks_hz_300kmh"])):
        ours = peaks[0][i] if peaks and len(peaks[0]) > i else math.nan
        note = ("power cars and end bogies passing" if i == 0 else
                "passenger bogies passing: v/18.7 m = 4.46 Hz at 300 km/h; 3.7 Hz would need "
                "a 22.5 m bogie pitch")
        add(f"deflection spectral peak {i + 1} at 300 km/h (Hz)", ours,
            "deflection_spectral_peaks_hz_300kmh",
            note if np.isfinite(ours) else "needs the 3d, 300 km/h, one-train history", index=i,
            point="B")
    ours = peaks[1] if peaks else math.nan
    add("torsion spectral peak (Hz)", ours, "torsion_spectral_peak_hz",
        "near the first torsional modes (36.9-37.8 Hz) with the assumed polar inertia Ip = J; "
        "30 Hz would need Ip ≈ 1.5 J (the paper gives no Ip)", point="B")


def _table5(r, paper, points):
    """Paper Table 5: the dx giving the largest mean response, per speed and point."""
    table5 = []
    for key, col in (("table5_dx_for_max_deflection", "defl_{p}_max_m"),
                     ("table5_dx_for_max_torsion", "torsion_{p}_max_rad")):
        for speed, values in paper[key].items():
            two = r[(r.speed_kmh == float(speed)) & r.dx_m.notna()]
            for p, theirs in zip("ABC", values, strict=True):
                if len(two) and p in points:
                    ours = float(two.groupby("dx_m")[col.format(p=p)].mean().idxmax())
                else:
                    ours = math.nan
                table5.append({"table 5": key.removeprefix("table5_dx_for_").replace("_", " "),
                               "speed (km/h)": float(speed), "point": p, "paper dx (m)": theirs,
                               "vbi-mc dx (m)": ours, "same": ours == theirs})
    return pd.DataFrame(table5)


def _spectral_peaks(data, model):
    if "B" not in data.points:
        return None
    for case, _, h in data.histories:
        if case["model"] == model and case["speed_kmh"] == 300.0 and not np.isfinite(
                case.get("dx_m", math.nan)):
            t = h.t_s.to_numpy()
            fs = 1.0 / (t[1] - t[0])
            f, s = scipy.signal.periodogram(h[colname.history("deflection", "B")].to_numpy(), fs=fs)
            sel = (f > 0.3) & (f < 10.0)
            # peaks at least 0.8 Hz apart: the record's side lobes are 1/T ≈ 0.2 Hz apart
            idx, _ = scipy.signal.find_peaks(s[sel], distance=max(1, int(0.8 / (f[1] - f[0]))))
            top = sorted(idx, key=lambda i: s[sel][i], reverse=True)[:2]
            defl = sorted(float(f[sel][i]) for i in top)
            f, s = scipy.signal.periodogram(h[colname.history("torsion", "B")].to_numpy(), fs=fs)
            sel = f > 15.0
            tors = float(f[sel][np.argmax(s[sel])]) if sel.any() else math.nan
            return defl, tors
    return None
