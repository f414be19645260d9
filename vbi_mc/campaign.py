"""Monte Carlo campaigns: the campaign file, its cases, parallel execution and the result store.

A campaign file (TOML, see ``campaigns/default.toml``) names a bridge, a train (and optionally a
second one in the opposite direction), the model, the sampled inputs — speeds, dx offsets of the
second train, uncertain parameters, track profiles — and what to extract. `load` validates it
completely before anything runs; every error names the file, the key, the value and what is
allowed.

Execution. A *case* is one coupled system: its speed, dx and parameters. Its samples differ
only by their track profiles, and the system is linear in the irregularity, so up to
``batch_size`` of them are solved together in one integration (padded with smooth profiles to a
multiple of 16, which keeps every column's floating-point path the same whatever the batch
size). Batches run in parallel on joblib (loky, one BLAS thread per worker) or on
dask.distributed. Each finished batch is written as its own Parquet chunk, atomically; a rerun
finds the samples already done and runs only the others, so an interrupted campaign resumes
without losing or duplicating anything. At the end the chunks are gathered into
``runs.parquet``, one row per passage.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import platform
import re
import sys
import time
import tomllib
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np
import pandas as pd

from . import __version__, bridges, extract, limits, psd, sampling, track, trains
from .bridge import Bridge, Section
from .solver import MODELS, Passage, profile_range, simulate

PAD = 16   # solves are padded to a multiple of this many profiles (see module docstring)

UNCERTAIN = {
    # key in [uncertain] → what it scales or sets
    "bridge.damping_ratio": "Rayleigh damping ratio (value)",
    "bridge.youngs_modulus_factor": "factor on E",
    "bridge.density_factor": "factor on the mass density",
    "train.body_mass_factor": "factor on car-body masses and pitch inertias",
    "train.bogie_mass_factor": "factor on bogie frame masses and inertias",
    "train.unsprung_mass_factor": "factor on wheelset masses",
    "train.primary_stiffness_factor": "factor on primary springs",
    "train.primary_damping_factor": "factor on primary dampers",
    "train.secondary_stiffness_factor": "factor on secondary springs",
    "train.secondary_damping_factor": "factor on secondary dampers",
    "train.axle_load_factor": "factor on the static axle loads",
}


class SpecError(ValueError):
    """A campaign file error (reported in one line; the CLI exits with status 2)."""


# ----------------------------------------------------------------------------- reading


class _Reader:
    def __init__(self, path):
        self.path = str(path)

    def fail(self, key, value, allowed):
        raise SpecError(f"{self.path}: {key} = {value!r}: {allowed}")

    def table(self, data, key, allowed, required=False):
        tbl = data.get(key.strip("[]").split(".")[-1])
        if tbl is None:
            if required:
                raise SpecError(f"{self.path}: missing table {key}")
            return {}
        if not isinstance(tbl, dict):
            self.fail(key, tbl, "must be a table")
        extra = sorted(set(tbl) - set(allowed))
        if extra:
            raise SpecError(f"{self.path}: {key}: unknown key(s) {extra}; allowed "
                            f"{sorted(allowed)}")
        return tbl

    def number(self, tbl, section, key, default=None, low=-math.inf, high=math.inf,
               integer=False, low_open=False):
        if key not in tbl:
            if default is None:
                raise SpecError(f"{self.path}: {section} {key} is missing")
            return default
        v = tbl[key]
        ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
        if integer:
            ok = ok and float(v).is_integer()
        below = (v <= low) if low_open else (v < low)
        if not ok or below or v > high:
            kind = "an integer" if integer else "a number"
            lo = f"> {low:g}" if low_open else f">= {low:g}"
            self.fail(f"{section} {key}", v, f"allowed {kind} {lo} and <= {high:g}")
        return int(v) if integer else float(v)

    def choice(self, tbl, section, key, options, default=None):
        v = tbl.get(key, default)
        if v not in options:
            self.fail(f"{section} {key}", v, f"allowed {', '.join(map(str, options))}")
        return v


@dataclass
class Campaign:
    """A validated campaign (see the module docstring). Build one with `load`."""

    path: str
    name: str
    seed: int
    models: tuple
    dt: float
    batch_size: int
    description: str
    bridge_spec: dict
    train_spec: dict
    second: dict | None
    variables: list
    design: str
    parameter_sets: int
    profiles_per_case: int
    uncertain: dict
    track: dict
    points: list
    histories: list
    details: list
    partial_factors: tuple
    residue: str
    traffic: dict | None
    checks: tuple
    text: str
    raw: dict = field(repr=False)

    @property
    def slug(self):
        """File-system name of the campaign."""
        s = re.sub(r"[^A-Za-z0-9_.-]+", "_", self.name).strip("._")
        return s or "campaign"

    @property
    def spec_hash(self):
        """SHA-256 of the campaign's content, without the execution settings."""
        raw = json.loads(json.dumps(self.raw, default=str))
        raw.get("campaign", {}).pop("batch_size", None)
        return hashlib.sha256(json.dumps(raw, sort_keys=True).encode()).hexdigest()

    @property
    def smooth(self):
        return self.track["psd"] == "none"

    def cases(self):
        """The design: one row per case (case_id, model, speed_kmh, dx_m, parameters).

        With several models, the design is repeated for each (the same draws), so that the
        models are compared on the same inputs.
        """
        base = sampling.design(self.variables, self.design, self.parameter_sets, self.seed)
        if "dx_m" not in base:
            base["dx_m"] = np.nan
        parts = []
        for m in self.models:
            part = base.drop(columns="case_id")
            part.insert(0, "model", m)
            parts.append(part)
        frame = pd.concat(parts, ignore_index=True)
        frame.insert(0, "case_id", np.arange(len(frame)))
        return frame

    def samples_per_case(self, case):
        """Track-profile samples of a case: one when nothing random enters its solve."""
        if case["model"] in ("2d", "3d") and not self.smooth:
            return self.profiles_per_case
        return 1

    # ----------------------------------------------------------------- building a case
    def build(self, case):
        """The bridge and passages of one case (a mapping with speed_kmh, dx_m, parameters)."""
        bridge = _bridge(self.path, _freeze(self.bridge_spec),
                         case.get("bridge.damping_ratio"),
                         case.get("bridge.youngs_modulus_factor", 1.0),
                         case.get("bridge.density_factor", 1.0))
        factors = {k.split(".", 1)[1].removesuffix("_factor"): float(v) for k, v in case.items()
                   if k.startswith("train.") and k != "train.axle_load_factor"}
        load_factor = float(case.get("train.axle_load_factor", 1.0))
        train = _train(self.path, _freeze(self.train_spec))
        if factors or load_factor != 1.0:
            train = train.scaled(load_factor, **factors)
        speed = float(case["speed_kmh"])
        passages = [Passage(train, speed, track=self.train_spec.get("track", 0), direction=1)]
        if self.second is not None and not math.isnan(float(case["dx_m"])):
            other = train
            if "kind" in self.second:
                other = _train(self.path, _freeze({k: v for k, v in self.second.items()
                                                   if k not in ("track", "direction")}))
                if factors or load_factor != 1.0:
                    other = other.scaled(load_factor, **factors)
            dx = float(case["dx_m"])
            passages.append(Passage(other, speed, track=self.second.get("track", 1),
                                    direction=self.second.get("direction", -1),
                                    entry_time=dx / (speed / 3.6)))
        return bridge, passages

    def profiles(self, bridge, passages, case_id, samples, model):
        """Track profiles per track for the given samples, padded with smooth ones."""
        if model not in ("2d", "3d") or self.smooth:
            return None
        spectrum = psd.make(self.track["psd"], **self.track["params"])
        n = len(samples)
        padded = int(math.ceil(n / PAD) * PAD)
        out = {}
        for p in passages:
            lo, hi = profile_range(bridge, p, dt=self.dt, approach_length=self.track["approach"],
                                   passages=passages)
            seeds = [sampling.profile_seed(self.seed, case_id, s, p.track) for s in samples]
            prof = track.generate(spectrum, (lo - 1.0, hi + 1.0), seeds=seeds,
                                  wavelengths=self.track["wavelengths"],
                                  n_terms=self.track["n_terms"], dx=self.track["dx"])
            if padded > n:
                pad = np.zeros(prof.samples.shape[:2] + (padded - n,))
                prof = track.TrackProfile(prof.x0, prof.dx, np.concatenate([prof.samples, pad],
                                                                           axis=2))
            out[p.track] = prof
        return out


def _freeze(d):
    return json.dumps(d, sort_keys=True)


@lru_cache(maxsize=32)
def _bridge(path, spec_json, damping_ratio, e_factor, rho_factor):
    spec = json.loads(spec_json)
    if "builtin" in spec:
        base = bridges.BUILT_IN[spec["builtin"]]()
        return bridges.BUILT_IN[spec["builtin"]](
            damping_ratio=damping_ratio, youngs_modulus=base.youngs_modulus * e_factor,
            density=base.density * rho_factor)
    secs = [Section(s["area_m2"], s["inertia_m4"], s["torsion_constant_m4"],
                    s.get("polar_inertia_m4"), s.get("y_top_m"), s.get("y_bottom_m"))
            for s in spec["sections"]]
    return Bridge(spec["element_lengths_m"], secs if len(secs) > 1 else secs[0],
                  spec["supports_m"], spec["youngs_modulus_Pa"] * e_factor,
                  spec["poisson_ratio"], spec["density_kg_m3"] * rho_factor,
                  spec.get("damping_ratio", 0.0) if damping_ratio is None else damping_ratio,
                  tracks=spec.get("tracks_m", [0.0]), points=spec.get("points_m"),
                  name=spec.get("name", "inline bridge"))


@lru_cache(maxsize=32)
def _train(path, spec_json):
    spec = {k: v for k, v in json.loads(spec_json).items() if k != "track"}
    return trains.train_from_spec(spec, where=f"{path}: [train]")


def _variable(reader, tbl, section, key, name, low, high, unit, allow_none=False):
    spec = tbl[key]
    if isinstance(spec, dict) and "dist" in spec:
        try:
            dist = sampling.distribution(spec, f"{section} {key}")
        except ValueError as exc:
            raise SpecError(f"{reader.path}: {exc}") from None
        lo, hi = dist.ppf([1e-9, 1 - 1e-9])   # practical range: draws beyond are never seen
        if lo < low or hi > high:
            reader.fail(f"{section} {key}", spec, f"the distribution must lie in "
                        f"{low:g} .. {high:g}{unit} (its 1e-9 and 1-1e-9 quantiles are "
                        f"{lo:g} and {hi:g})")
        return sampling.Variable(name, dist=dist)
    try:
        return sampling.Variable(name, values=sampling.grid_values(
            spec, f"{section} {key}", low, high, unit, allow_none=allow_none))
    except ValueError as exc:
        raise SpecError(f"{reader.path}: {exc}") from None


def load(path, batch_size=None):
    """Read and validate a campaign file; raises `SpecError` naming file, key and value."""
    path = Path(path)
    rd = _Reader(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise SpecError(f"{path}: cannot read the campaign file ({exc.strerror})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SpecError(f"{path}: not valid TOML: {exc}") from None
    top = {"campaign", "bridge", "train", "second_train", "sampling", "uncertain", "track",
           "outputs", "fatigue", "limits"}
    extra = sorted(set(data) - top)
    if extra:
        raise SpecError(f"{path}: unknown table(s) {extra}; allowed {sorted(top)}")

    c = rd.table(data, "[campaign]", {"name", "seed", "model", "dt", "batch_size",
                                      "description"}, required=True)
    name = c.get("name")
    if not isinstance(name, str) or not name.strip():
        rd.fail("[campaign] name", name, "must be a non-empty string")
    seed = rd.number(c, "[campaign]", "seed", 0, low=0, high=2**63 - 1, integer=True)
    models = c.get("model", "3d")
    models = models if isinstance(models, list) else [models]
    if not models or len(set(models)) != len(models):
        rd.fail("[campaign] model", c.get("model"), f"one of {', '.join(MODELS)} or a list "
                "of different ones")
    for m in models:
        rd.choice({"model": m}, "[campaign]", "model", MODELS)
    models = tuple(models)
    dt = rd.number(c, "[campaign]", "dt", 1e-3, low=0.0, high=0.01, low_open=True)
    bsize = rd.number(c, "[campaign]", "batch_size", 64, low=1, high=4096, integer=True)
    if batch_size is not None:
        bsize = rd.number({"batch_size": batch_size}, "--batch-size", "batch_size", low=1,
                          high=4096, integer=True)

    b = rd.table(data, "[bridge]", {"builtin", "element_lengths_m", "sections", "supports_m",
                                    "youngs_modulus_Pa", "poisson_ratio", "density_kg_m3",
                                    "damping_ratio", "tracks_m", "points_m", "name"},
                 required=True)
    if "builtin" in b:
        if b["builtin"] not in bridges.BUILT_IN:
            rd.fail("[bridge] builtin", b["builtin"], f"allowed {', '.join(bridges.BUILT_IN)}")
        if len(b) > 1:
            raise SpecError(f"{path}: [bridge]: give either builtin or the inline keys, "
                            "not both")
    try:
        base_bridge = _bridge(str(path), _freeze(b), None, 1.0, 1.0)
    except (KeyError, TypeError, ValueError) as exc:
        raise SpecError(f"{path}: [bridge]: {exc}") from None

    t = rd.table(data, "[train]", {"kind", "name", "n_passenger", "axle_load", "loads_N",
                                   "positions_m", "coach", "track"}, required=True)
    try:
        base_train = _train(str(path), _freeze(t))
    except (TypeError, ValueError) as exc:
        raise SpecError(f"{path}: [train]: {exc}") from None
    n_tracks = len(base_bridge.tracks)
    tr = t.get("track", 0)
    if not isinstance(tr, int) or isinstance(tr, bool) or not 0 <= tr < n_tracks:
        rd.fail("[train] track", tr, f"allowed 0..{n_tracks - 1} (the bridge's tracks)")

    second = None
    if "second_train" in data:
        s2 = rd.table(data, "[second_train]", {"track", "direction", "kind", "name",
                                               "n_passenger", "axle_load", "loads_N",
                                               "positions_m", "coach"})
        second = dict(s2)
        tr2 = second.setdefault("track", 1 if n_tracks > 1 else 0)
        if not isinstance(tr2, int) or isinstance(tr2, bool) or not 0 <= tr2 < n_tracks:
            rd.fail("[second_train] track", tr2, f"allowed 0..{n_tracks - 1}")
        if second.setdefault("direction", -1) not in (1, -1):
            rd.fail("[second_train] direction", second["direction"], "allowed +1 or -1")
        if "kind" in second:
            try:
                _train(str(path), _freeze({k: v for k, v in second.items()
                                           if k not in ("track", "direction")}))
            except (TypeError, ValueError) as exc:
                raise SpecError(f"{path}: [second_train]: {exc}") from None

    sm = rd.table(data, "[sampling]", {"speeds_kmh", "dx_m", "design", "parameter_sets",
                                       "profiles_per_case"}, required=True)
    if "speeds_kmh" not in sm:
        raise SpecError(f"{path}: [sampling] speeds_kmh is missing")
    variables = [_variable(rd, sm, "[sampling]", "speeds_kmh", "speed_kmh", 1.0, 1000.0,
                           " km/h")]
    if second is not None:
        if "dx_m" not in sm:
            raise SpecError(f"{path}: [sampling] dx_m is missing (needed by [second_train])")
        variables.append(_variable(rd, sm, "[sampling]", "dx_m", "dx_m", 0.0, 10_000.0, " m",
                                   allow_none=True))
    elif "dx_m" in sm:
        rd.fail("[sampling] dx_m", sm["dx_m"], "needs a [second_train] table")
    design = rd.choice(sm, "[sampling]", "design", sampling.DESIGNS, "grid_mc")
    psets = rd.number(sm, "[sampling]", "parameter_sets", 1, low=1, high=1e6, integer=True)
    nprof = rd.number(sm, "[sampling]", "profiles_per_case", 1, low=1, high=1e6, integer=True)

    unc_raw = data.get("uncertain", {})
    if not isinstance(unc_raw, dict):
        rd.fail("[uncertain]", unc_raw, "must be a table")
    flat = {}
    for group, entries in unc_raw.items():
        if not isinstance(entries, dict) or "dist" in entries:
            rd.fail(f"[uncertain] {group}", entries, f"allowed keys {sorted(UNCERTAIN)}")
        for k, v in entries.items():
            flat[f"{group}.{k}"] = v
    uncertain = {}
    for key, spec in flat.items():
        if key not in UNCERTAIN:
            rd.fail(f"[uncertain] {key}", spec, f"allowed keys {sorted(UNCERTAIN)}")
        low, high = (0.0, 0.99) if key == "bridge.damping_ratio" else (1e-6, 1e6)
        variables.append(_variable(rd, {key: spec}, "[uncertain]", key, key, low, high, ""))
        uncertain[key] = spec
        if (key.startswith("train.") and key != "train.axle_load_factor"
                and base_train.vehicle is None):
            rd.fail(f"[uncertain] {key}", spec, "needs a train with a vehicle model")
    has_random = any(not v.is_grid for v in variables)
    if psets > 1 and not has_random:
        rd.fail("[sampling] parameter_sets", psets, "more than 1 needs a distribution in "
                "[sampling] or [uncertain]")

    tk = rd.table(data, "[track]", {"psd", "params", "wavelengths_m", "n_terms", "dx_m",
                                    "approach_m"})
    if tk.get("psd", "sncf") not in (*psd.FAMILIES, "none"):
        rd.fail("[track] psd", tk.get("psd"), f"allowed {', '.join(psd.FAMILIES)} or 'none' "
                "(smooth track)")
    track_spec = {"psd": tk.get("psd", "sncf"), "params": tk.get("params", {}),
                  "wavelengths": tuple(tk.get("wavelengths_m", track.DEFAULT_WAVELENGTHS)),
                  "n_terms": rd.number(tk, "[track]", "n_terms", track.DEFAULT_TERMS, low=8,
                                       high=2**20, integer=True),
                  "dx": rd.number(tk, "[track]", "dx_m", track.DEFAULT_DX, low=0.0, high=1.0,
                                  low_open=True),
                  "approach": rd.number(tk, "[track]", "approach_m", 100.0, low=0.0,
                                        high=5000.0)}
    spec_obj = None
    if track_spec["psd"] != "none":
        try:
            spectrum = psd.make(track_spec["psd"], **track_spec["params"])
            spec_obj = track.Spectrum(spectrum, track_spec["wavelengths"],
                                      track_spec["n_terms"])
        except ValueError as exc:
            raise SpecError(f"{path}: [track]: {exc}") from None
    if nprof > 1 and (spec_obj is None or not set(models) & {"2d", "3d"}):
        why = ("the track is smooth (psd = 'none')" if spec_obj is None else
               f"the model(s) {list(models)} have no track irregularity")
        rd.fail("[sampling] profiles_per_case", nprof, f"{why}: use 1")

    out = rd.table(data, "[outputs]", {"points", "histories"})
    points = out.get("points", list(base_bridge.points))
    if not isinstance(points, list) or not points:
        rd.fail("[outputs] points", points, "a non-empty list of the bridge's point labels")
    for p in points:
        if p not in base_bridge.points:
            rd.fail("[outputs] points", p, f"allowed {sorted(base_bridge.points)}")
    histories = out.get("histories", [])
    if not isinstance(histories, list) or not all(
            isinstance(h, list) and len(h) == 2 and all(isinstance(i, int) for i in h)
            for h in histories):
        rd.fail("[outputs] histories", histories, "a list of [case_id, sample] pairs")

    fa = rd.table(data, "[fatigue]", {"detail", "partial_factors", "residue", "traffic"})
    details = []
    for i, d in enumerate(fa.get("detail", [])):
        where = f"[[fatigue.detail]] #{i + 1}"
        if not isinstance(d, dict):
            rd.fail(where, d, "must be a table")
        extra = sorted(set(d) - {"name", "point", "height_m", "curve", "modular_ratio"})
        if extra:
            raise SpecError(f"{path}: {where}: unknown key(s) {extra}; allowed name, point, "
                            "height_m, curve, modular_ratio")
        dname = d.get("name", f"detail{i + 1}")
        if not re.fullmatch(r"[A-Za-z0-9_]+", str(dname)):
            rd.fail(f"{where} name", dname, "letters, digits and _ only")
        if d.get("point") not in base_bridge.points:
            rd.fail(f"{where} point", d.get("point"), f"allowed {sorted(base_bridge.points)}")
        height = d.get("height_m", "bottom")
        sec = base_bridge.section_at(base_bridge.points[d["point"]])
        try:
            Bridge._fibre_height(height, sec)
            from . import fatigue as fat
            fat.curve(d.get("curve", "EN1993:71"))
        except ValueError as exc:
            raise SpecError(f"{path}: {where}: {exc}") from None
        n = d.get("modular_ratio")
        if n is not None:
            n = rd.number(d, where, "modular_ratio", low=0.0, high=100.0, low_open=True)
        details.append(extract.Detail(dname, d["point"], height, d.get("curve", "EN1993:71"),
                                      n))
    pf = fa.get("partial_factors", [1.0, 1.0])
    if (not isinstance(pf, list) or len(pf) != 2
            or not all(isinstance(v, (int, float)) and v > 0 for v in pf)):
        rd.fail("[fatigue] partial_factors", pf, "[gamma_F, gamma_M], both > 0")
    residue = rd.choice(fa, "[fatigue]", "residue", ("half", "repeat"), "half")
    traffic = fa.get("traffic")
    if traffic is not None:
        if not isinstance(traffic, dict) or set(traffic) - {"trains_per_day", "design_life_years"}:
            rd.fail("[fatigue] traffic", traffic, "a table with trains_per_day and "
                    "design_life_years")
        rd.number(traffic, "[fatigue.traffic]", "trains_per_day", low=0.0)
        rd.number(traffic, "[fatigue.traffic]", "design_life_years", 100.0, low=0.0,
                  low_open=True)

    lm = rd.table(data, "[limits]", {"codes"})
    codes = lm.get("codes", sorted({x.code for x in limits.DEFAULT_LIMITS}))
    known = sorted({x.code for x in limits.DEFAULT_LIMITS})
    if not isinstance(codes, list) or any(cd not in known for cd in codes):
        rd.fail("[limits] codes", codes, f"a list from {known}")
    checks = tuple(x for x in limits.DEFAULT_LIMITS if x.code in codes)

    camp = Campaign(path=str(path), name=name, seed=seed, models=models, dt=dt, batch_size=bsize,
                    description=str(c.get("description", "")), bridge_spec=b, train_spec=t,
                    second=second, variables=variables, design=design, parameter_sets=psets,
                    profiles_per_case=nprof, uncertain=uncertain, track=track_spec,
                    points=points, histories=histories, details=details,
                    partial_factors=tuple(float(v) for v in pf), residue=residue,
                    traffic=traffic, checks=checks, text=text, raw=data)
    if spec_obj is not None:
        longest = 0.0
        for case in camp.cases().to_dict("records"):
            if case["model"] not in ("2d", "3d"):
                continue
            br, ps = camp.build(case)
            for p in ps:
                lo, hi = profile_range(br, p, dt=dt, approach_length=track_spec["approach"],
                                       passages=ps)
                longest = max(longest, hi - lo + 2.0)
        if longest >= spec_obj.period:
            rd.fail("[track] n_terms", track_spec["n_terms"],
                    f"the profiles must cover {longest:.0f} m but repeat every "
                    f"{spec_obj.period:.0f} m: raise n_terms or the shortest wavelength")
    return camp


# ----------------------------------------------------------------------------- running


def run_unit(path, text, batch_size, case, samples):
    """Solve one batch (samples of one case) and reduce it to rows; runs in a worker."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1):
        camp = _cached_campaign(path, text, batch_size)
        model = case["model"]
        bridge, passages = camp.build(case)
        profs = camp.profiles(bridge, passages, int(case["case_id"]), samples, model)
        cid = int(case["case_id"])
        wanted = [smp for c, smp in camp.histories if c == cid and smp in samples]
        store = extract.channels_needed(bridge, camp.points, camp.details,
                                        histories_at=camp.points if wanted else ())
        res = simulate(bridge, passages, model=model, dt=camp.dt, profiles=profs,
                       approach_length=camp.track["approach"] if profs is not None else None,
                       record=store)
        table = extract.passage_table(res, camp.points, camp.details, camp.checks,
                                      camp.residue, camp.partial_factors).iloc[:len(samples)]
        inputs = pd.DataFrame({"case_id": int(case["case_id"]), "sample": samples,
                               "sample_id": [int(case["case_id"]) * camp.profiles_per_case + s
                                             for s in samples],
                               "seed": [f"{camp.seed}:{int(case['case_id'])}:{s}"
                                        for s in samples]})
        for k, v in case.items():
            if k != "case_id":
                inputs[k] = v if isinstance(v, str) else float(v)
        if profs is not None:
            for tr, prof in sorted(profs.items()):
                inputs[f"track{tr}_sigma_d1_m"] = track.quality_index(prof)[:len(samples)]
        rows = pd.concat([inputs.reset_index(drop=True), table.reset_index(drop=True)], axis=1)
        histories = {}
        for cid, smp in camp.histories:
            if cid == int(case["case_id"]) and smp in samples:
                j = samples.index(smp)
                frame = pd.DataFrame({"t_s": res.t})
                for name, hist in res_channels(res, camp.points).items():
                    frame[name] = np.asarray(hist)[:, j] if np.ndim(hist) == 2 else hist
                histories[(cid, smp)] = frame
        return rows, histories


def res_channels(res, points):
    out = {}
    for p in points:
        out[f"deflection_{p}_m"] = res.deflection(p)
        out[f"torsion_{p}_rad"] = res.torsion(p)
        out[f"stress_top_{p}_Pa"] = res.stress(p, "top")
        out[f"stress_bottom_{p}_Pa"] = res.stress(p, "bottom")
        out[f"acceleration_{p}_m_s2"] = res.acceleration(p)
    return out


@lru_cache(maxsize=4)
def _cached_campaign(path, text, batch_size):
    return load(path, batch_size=batch_size)


def _write_parquet(frame, path):
    tmp = path.with_suffix(path.suffix + f".tmp{os.getpid()}")
    frame.to_parquet(tmp, index=False)
    os.replace(tmp, path)


def _chunk_name(case_id, samples):
    return f"case{case_id:06d}_s{samples[0]:06d}-{samples[-1]:06d}.parquet"


def done_samples(chunk_dir):
    """(case_id, sample) pairs already in the chunks of a results directory."""
    done = set()
    for f in sorted(Path(chunk_dir).glob("*.parquet")):
        part = pd.read_parquet(f, columns=["case_id", "sample"])
        done.update(zip(part.case_id.astype(int), part["sample"].astype(int), strict=True))
    return done


class _Progress:
    """A progress bar with ETA on a terminal; a line per tenth of the work otherwise."""

    def __init__(self, total, stream=sys.stderr):
        self.total, self.done, self.t0, self.stream = total, 0, time.perf_counter(), stream
        self.tty = hasattr(stream, "isatty") and stream.isatty()
        self.last_tenth = -1
        self.start = None

    def update(self, n):
        if self.start is None:
            self.start = self.done + n   # what was already done does not count in the rate
            self.t0 = time.perf_counter()
        self.done += n
        el = time.perf_counter() - self.t0
        new = self.done - self.start
        rate = new / el if el > 0 and new > 0 else 0.0
        eta = (self.total - self.done) / rate if rate > 0 else math.inf
        eta_s = "--:--" if not math.isfinite(eta) else f"{int(eta) // 60:02d}:{int(eta) % 60:02d}"
        text = f"{self.done}/{self.total} passages  {rate:6.1f}/s  ETA {eta_s}"
        if self.tty:
            bar = "#" * int(30 * self.done / max(self.total, 1))
            self.stream.write(f"\r[{bar:<30}] {text} ")
        else:
            tenth = int(10 * self.done / max(self.total, 1))
            if tenth == self.last_tenth:
                return
            self.last_tenth = tenth
            self.stream.write(f"{text}\n")
        self.stream.flush()

    def close(self):
        if self.tty:
            self.stream.write("\n")


def run(camp, out=None, jobs=1, backend="loky", scheduler=None, workers=None, progress=True,
        fresh=False):
    """Run a campaign; returns the results directory.

    Parameters
    ----------
    camp : Campaign
    out : path, optional
        Results directory (default ``results/<campaign slug>``).
    jobs : int
        joblib workers (loky).
    backend : {"loky", "dask"}
    scheduler : str, optional
        dask scheduler address; default a local cluster of ``workers`` processes.
    fresh : bool
        Discard earlier results in the directory instead of resuming.
    """
    out = Path(out) if out is not None else Path("results") / camp.slug
    chunks = out / "chunks"
    spec_file = out / "spec.json"
    if fresh and out.exists():
        for f in list(chunks.glob("*")) + [out / "runs.parquet", spec_file]:
            if f.exists():
                f.unlink()
    chunks.mkdir(parents=True, exist_ok=True)
    if spec_file.exists():
        old = json.loads(spec_file.read_text())
        if old.get("spec_hash") != camp.spec_hash:
            raise SpecError(f"{out} holds results of a different campaign (spec hash "
                            f"{old.get('spec_hash', '?')[:12]}); use --fresh or another --out")
    else:
        spec_file.write_text(json.dumps({"spec_hash": camp.spec_hash, "name": camp.name}))
    (out / "campaign.toml").write_text(camp.text)

    cases = camp.cases()
    done = done_samples(chunks)
    units = []
    total = 0
    for case in cases.to_dict("records"):
        cid = int(case["case_id"])
        n = camp.samples_per_case(case)
        total += n
        todo = [s for s in range(n) if (cid, s) not in done]
        for k in range(0, len(todo), camp.batch_size):
            units.append((case, todo[k:k + camp.batch_size]))
    bar = _Progress(total) if progress else None
    if bar:
        bar.update(len(done))
    t0 = time.perf_counter()
    hist_dir = out / "histories"

    def store(result, samples, case):
        rows, hists = result
        _write_parquet(rows, chunks / _chunk_name(int(case["case_id"]), samples))
        for (cid, smp), frame in hists.items():
            hist_dir.mkdir(exist_ok=True)
            _write_parquet(frame, hist_dir / f"case{cid:06d}_sample{smp:06d}.parquet")
        if bar:
            bar.update(len(samples))

    args = [(camp.path, camp.text, camp.batch_size, case, samples) for case, samples in units]
    if backend == "loky" and jobs == 1:
        for a in args:
            store(run_unit(*a), a[4], a[3])
    elif backend == "loky":
        from joblib import Parallel, delayed, parallel_config

        with parallel_config(backend="loky", n_jobs=jobs, inner_max_num_threads=1):
            gen = Parallel(return_as="generator_unordered")(
                delayed(_tagged)(i, *a) for i, a in enumerate(args))
            for i, result in gen:
                store(result, args[i][4], args[i][3])
    elif backend == "dask":
        from dask.distributed import Client, LocalCluster, as_completed

        cluster = None
        if scheduler is None:
            cluster = LocalCluster(n_workers=workers or jobs or 1, threads_per_worker=1,
                                   processes=True, dashboard_address=None)
            client = Client(cluster)
        else:
            client = Client(scheduler)
        try:
            futures = [client.submit(_tagged, i, *a, pure=False) for i, a in enumerate(args)]
            for fut in as_completed(futures):
                i, result = fut.result()
                store(result, args[i][4], args[i][3])
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    else:
        raise SpecError(f"backend = {backend!r} is unknown: allowed loky, dask")
    if bar:
        bar.close()
    wall = time.perf_counter() - t0
    runs = gather(out)
    _write_meta(camp, out, runs, cases, wall, len(done), backend, jobs, workers)
    return out


def _tagged(i, *args):
    return i, run_unit(*args)


def gather(out):
    """Collect the chunks of a results directory into ``runs.parquet`` (sorted, one row each)."""
    out = Path(out)
    parts = [pd.read_parquet(f) for f in sorted((out / "chunks").glob("*.parquet"))]
    runs = pd.concat(parts, ignore_index=True).sort_values(["case_id", "sample"])
    runs = runs.reset_index(drop=True)
    if runs.duplicated(["case_id", "sample"]).any():
        raise RuntimeError(f"{out}: duplicated samples in the chunks")
    _write_parquet(runs, out / "runs.parquet")
    return runs


def _write_meta(camp, out, runs, cases, wall, resumed, backend, jobs, workers):
    import pyarrow
    import scipy

    new = len(runs) - resumed
    meta = {
        "campaign": camp.name, "spec_hash": camp.spec_hash, "seed": camp.seed,
        "models": list(camp.models), "dt_s": camp.dt, "design": camp.design,
        "n_cases": int(len(cases)), "n_passages": int(len(runs)),
        "profiles_per_case": camp.profiles_per_case, "batch_size": camp.batch_size,
        "backend": backend, "jobs": jobs, "workers": workers,
        "resumed_passages": int(resumed), "wall_s": round(wall, 3),
        "passages_per_s": round(new / wall, 3) if wall > 0 and new > 0 else None,
        "finished_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "versions": {"vbi_mc": __version__, "python": platform.python_version(),
                     "numpy": np.__version__, "scipy": scipy.__version__,
                     "pandas": pd.__version__, "pyarrow": pyarrow.__version__},
        "bridge": camp.bridge_spec, "train": camp.train_spec, "second_train": camp.second,
        "track": {k: list(v) if isinstance(v, tuple) else v for k, v in camp.track.items()},
        "cases": cases.to_dict("list"),
    }
    (out / "meta.json").write_text(json.dumps(meta, indent=2, default=float))
