"""Reading a campaign file: the schema first, then every check that needs the built objects.

`load` validates a file completely before anything runs: the schema (`vbi_mc.campaign.schema`)
checks every key's type, shape, range and size, then the bridge, trains, profile grid and
filters are built and checked, and the sizes of the run (passages, the memory of a batch) are
counted. Every error is one `SpecError` line naming the file, the key, a short excerpt of the
value and what is allowed. Defaults that change results are stated (`Checker.notes`).
"""

from __future__ import annotations

import itertools
import math
import os
import tomllib
from pathlib import Path

from pydantic import ValidationError

from vbi_mc.assess import columns as colname
from vbi_mc.assess import fatigue, limits
from vbi_mc.assess.codes import dynamic_analysis as dyn
from vbi_mc.assess.extract import Detail
from vbi_mc.campaign import build, point_designs, sampling, train_names
from vbi_mc.campaign import time_step as steps
from vbi_mc.campaign.definition import Campaign
from vbi_mc.campaign.memory import batch_memory, cache_note
from vbi_mc.campaign.schema import messages, sections, tables
from vbi_mc.campaign.schema.tables import UNCERTAIN
from vbi_mc.campaign.schema.values import LIMITS, SpecError, excerpt, shorten
from vbi_mc.excitation import psd, track
from vbi_mc.model.bridge import Bridge
from vbi_mc.model.contact import HertzContact
from vbi_mc.model.track_structure import TrackStructure
from vbi_mc.solve import profile_range

MAX_FILE_BYTES = 1 << 20
MAX_BATCH_BYTES = float(os.environ.get("VBI_MC_MAX_BATCH_GIB", "4")) * 2**30


def read_text(path):
    """The file's text, or a one-line SpecError saying why it cannot be read as UTF-8 TOML."""
    try:
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise SpecError(f"{path}: {size} bytes: a campaign file is text of at most "
                            f"{MAX_FILE_BYTES} bytes")
        raw = path.read_bytes()
    except OSError as exc:
        raise SpecError(f"{path}: cannot read the campaign file ({exc.strerror})") from None
    if raw.startswith((b"\xff\xfe", b"\xfe\xff")):
        raise SpecError(f"{path}: the file is UTF-16 encoded: save it as UTF-8 (TOML)")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise SpecError(f"{path}: not a UTF-8 text file (byte 0x{raw[exc.start]:02x} at "
                        f"offset {exc.start}): save it as UTF-8 (TOML)") from None
    return text.removeprefix("\ufeff")


def _toml(text, path):
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SpecError(f"{path}: not valid TOML: {str(exc)[:200]}") from None


def bridges_from_file(path):
    """The bridge(s) of a TOML file: a campaign file, or a file holding a [bridge] table.

    Returns [(label, Bridge)]: one bridge, or the lower and upper mass bounds when
    ``non_structural_mass_kg_m`` gives two values. Raises `SpecError` naming the file and key.
    """
    path = Path(path)
    data = _toml(read_text(path), path)
    if not isinstance(data.get("bridge"), dict):
        raise SpecError(f"{path}: no [bridge] table (give a campaign file or a file with a "
                        "[bridge] table)")
    try:
        table = tables.BridgeFile.model_validate(data).bridge
    except ValidationError as exc:
        raise SpecError(f"{path}: {shorten(messages.describe(exc, data))}") from None
    if table.damping_model is None:
        table = table.model_copy(update={
            "damping_model": "modal" if "en1991" in data else "rayleigh"})
    nsm = table.non_structural_mass_kg_m
    masses = nsm if isinstance(nsm, list) else [nsm]
    out = []
    for label, m in zip(["lower mass", "upper mass"] if len(masses) == 2 else [""], masses,
                        strict=True):
        try:
            bridge = build.bridge(table, None, 1.0, 1.0, float(m))
            bridge.frequencies(1)
        except ValueError as exc:
            raise SpecError(f"{path}: [bridge]: {shorten(exc)}") from None
        out.append((label, bridge))
    return out


def load(path, batch_size=None):
    """Read and validate a campaign file; raises `SpecError` naming file, key and value.

    Nothing is written and nothing runs: after the schema, the bridge, trains, profile grid,
    filter and the sizes of the run (passages, memory of a batch) are checked.
    """
    path = Path(path)
    return loads(read_text(path), path, batch_size)


def loads(text, path="<campaign>", batch_size=None):
    """`load` from the text of a campaign file (``path`` names it in messages)."""
    data = _toml(text, path)
    spec = messages.validate(data, path)
    return Checker(path, spec, data, text).campaign(batch_size)


def _batch_size(given, default):
    if given is None:
        return default
    if isinstance(given, bool) or not isinstance(given, int) or not 1 <= given <= 4096:
        raise SpecError(f"--batch-size = {excerpt(given)}: allowed an integer 1 .. 4096")
    return given


class Checker:
    """The checks that need the built bridge, trains, design and profile grid."""

    def __init__(self, path, spec, data, text):
        self.path, self.spec, self.data, self.text = str(path), spec, data, text

    def fail(self, key, value, allowed):
        raise SpecError(f"{self.path}: {shorten(f'{key} = {excerpt(value)}: {allowed}')}")

    def refuse(self, where, exc):
        raise SpecError(f"{self.path}: {shorten(f'{where}: {exc}')}") from None

    def train(self, table):
        return build.train(table, self.path)

    def campaign(self, batch_size):
        s = self.spec
        bsize = _batch_size(batch_size, s.campaign.batch_size)
        models = tuple(s.campaign.model if isinstance(s.campaign.model, list)
                       else [s.campaign.model])
        bridge = self.bridge()
        train_list, second = self.trains(bridge)
        variables, uncertain = self.variables(train_list)
        spectrum = self.track(models)
        points = self.points(bridge)
        details = self.details(bridge)
        camp = Campaign(
            path=self.path, name=s.campaign.name, seed=s.campaign.seed, models=models,
            dt=s.campaign.dt, batch_size=bsize, description=s.campaign.description,
            bridge=self.bridge_table, trains=tuple(train_list), second=second,
            variables=variables, design=s.sampling.design,
            parameter_sets=s.sampling.parameter_sets,
            profiles_per_case=s.sampling.profiles_per_case, uncertain=uncertain,
            track=s.track, points=points,
            histories=[tuple(h) for h in s.outputs.histories], details=details,
            partial_factors=self.partial_factors(details), residue=s.fatigue.residue,
            traffic=s.traffic if s.traffic is not None else s.fatigue.traffic,
            checks=self.checks(),
            text=self.text, raw=self.data, notes=tuple(self.notes(bridge)),
            en1991=s.en1991, refine=self.refine(), weights=self.weights(variables, train_list),
            modes=s.campaign.modes, subset=s.subset, reliability=s.reliability,
            design_twist=s.limits.design_twist_m,
            representation=s.track.representation or (
                "gaussian" if s.subset is not None else "random_phase"))
        if s.track.model == "ballasted":
            steps.apply_ballasted_rule(camp, given="dt" in self.data.get("campaign", {}))
        longest = max((self.train(t) for _, t in train_list), key=lambda t: t.length)
        self.sizes(camp, longest, bridge)
        self.filter(camp, bridge)
        self.profile_period(camp, spectrum)
        self.histories(camp)
        if camp.subset is not None:
            self.subset_design(camp)
        return camp

    def checks(self):
        """The code checks of [limits] codes; one deck-acceleration limit for a declared track
        form."""
        lim = self.spec.limits
        drop = {"ballasted": "en1990_deck_acc_direct",
                "direct_fastened": "en1990_deck_acc_ballasted"}.get(lim.track_form)
        return tuple(x for x in limits.DEFAULT_LIMITS
                     if x.code in lim.codes and colname.limit_id(x) != drop)

    def subset_design(self, camp):
        """Subset simulation needs the irregularity as its only random input."""
        if camp.smooth or not set(camp.models) <= {"2d", "3d"}:
            self.fail("[sampling] design", "subset", "subset simulation moves the track "
                      "irregularity: it needs a psd and the models '2d' or '3d'")
        spread = [v.name for v in camp.variables if not v.is_grid]
        if spread:
            self.fail("[sampling] design", "subset", f"subset simulation is run per design "
                      f"case: give {', '.join(spread)} as grid values (design cases), not "
                      "distributions")
        if self.spec.sampling.profiles_per_case != 1:
            self.fail("[sampling] profiles_per_case", self.spec.sampling.profiles_per_case,
                      "with design = 'subset' the samples are [subset] n_per_level per level")
        known = {colname.limit_id(lim) for lim in camp.checks}
        details = [d.name for d in camp.details]
        for i, ls in enumerate(camp.subset.limit_states):
            where = f"[[subset.limit_states]] #{i + 1}"
            if ls.limit is not None and ls.limit not in known:
                self.fail(f"{where} limit", ls.limit, f"allowed {sorted(known)}")
            if ls.quantity is not None and not colname.is_peak(ls.quantity, camp.points,
                                                                details):
                self.fail(f"{where} quantity", ls.quantity, "not a column of the runs table "
                          "(e.g. body_acc_max_m_s2, unloading_ratio_max, acc_<point>_max_m_s2, "
                          "defl_<point>_max_m)")

    # ------------------------------------------------------------------ the parts
    def bridge(self):
        table = self.spec.bridge
        if not table.damping_model:
            # EN 1991-2's damping ratios are meant for every mode considered
            table = table.model_copy(update={
                "damping_model": "modal" if self.spec.en1991 else "rayleigh"})
        self.bridge_table = table
        nsm = table.non_structural_mass_kg_m
        try:
            bridge = build.bridge(table, None, 1.0, 1.0,
                                  float(nsm[0] if isinstance(nsm, list) else nsm))
        except ValueError as exc:
            self.refuse("[bridge]", exc)
        b = self.data["bridge"]
        try:
            bridge.frequencies(1)
        except ValueError as exc:
            self.fail("[bridge] supports_m", b.get("supports_m", b.get("builtin")), str(exc))
        if bridge.free.size < 3:
            self.fail("[bridge] element_lengths_m", b.get("element_lengths_m"),
                      "the bridge needs at least 3 free degrees of freedom")
        return bridge

    def trains(self, bridge):
        """[(label, table)] of the campaign's trains, each built and checked, and the second."""
        n_tracks = len(bridge.tracks)
        if self.spec.train is not None:
            items = [("[train]", self.data["train"], self.spec.train)]
        else:
            items = [(f"[[trains]] #{i + 1}", raw, model) for i, (raw, model) in
                     enumerate(zip(self.data["trains"], self.spec.trains, strict=True))]
        out = []
        for where, raw, model in items:
            try:
                names = train_names.expand(raw, self.path)
            except ValueError as exc:
                self.refuse(where, exc)
            for name in names:
                spec = model if name is None else model.model_copy(update={"name": name})
                try:
                    built = self.train(spec)
                    train_names.check_vbi(built, raw, self.spec.campaign.model)
                except ValueError as exc:
                    self.refuse(where, exc)
                label = raw.get("label") if len(names) == 1 and raw.get("label") else built.name
                if model.track >= n_tracks:
                    self.fail(f"{where} track", model.track,
                              f"allowed 0..{n_tracks - 1} (the bridge's tracks)")
                if label in [lab for lab, _ in out]:
                    self.fail(f"{where} label", label, "two trains have this label: give each "
                              "a different label")
                out.append((label, spec))
        return out, self.second_train(n_tracks)

    def second_train(self, n_tracks):
        s2 = self.spec.second_train
        if s2 is None:
            return None
        track_ = s2.track if s2.track is not None else (1 if n_tracks > 1 else 0)
        second = s2.model_copy(update={"track": track_})
        if second.track >= n_tracks:
            self.fail("[second_train] track", second.track, f"allowed 0..{n_tracks - 1}")
        if s2.kind is not None:
            try:
                self.train(second)
            except ValueError as exc:
                self.refuse("[second_train]", exc)
        return second

    def variables(self, train_list):
        sm = self.data.get("sampling", {})
        if self.spec.en1991 is not None:
            e = self.spec.en1991
            speeds = dyn.design_speeds(e.max_line_speed_kmh, e.speed_factor, e.start_speed_kmh,
                                       e.step_kmh)
            variables = [sampling.Variable("speed_kmh", values=tuple(float(v) for v in speeds))]
        else:
            variables = [self.variable("[sampling] speeds_kmh", "speed_kmh", sm["speeds_kmh"],
                                       1.0, 1000.0, " km/h")]
        nsm = self.data["bridge"].get("non_structural_mass_kg_m")
        if isinstance(nsm, list):
            # lower and upper bounds of the mass are design cases (EN 1991-2 §6.4.6.3.2)
            masses = [float(v) for v in nsm]
            nominal = self.spec.en1991.nominal_mass_kg_m if self.spec.en1991 else None
            if nominal is not None:
                if not min(masses) < nominal < max(masses):
                    self.fail("[en1991] nominal_mass_kg_m", nominal, "a mass between the "
                              f"bounds of [bridge] non_structural_mass_kg_m = {nsm}")
                masses.append(float(nominal))
            variables.append(sampling.Variable("bridge.non_structural_mass_kg_m",
                                               values=tuple(masses)))
        elif self.spec.en1991 is not None and self.spec.en1991.nominal_mass_kg_m is not None:
            self.fail("[en1991] nominal_mass_kg_m", self.spec.en1991.nominal_mass_kg_m,
                      "needs the bounds: give [bridge] non_structural_mass_kg_m = [lower, "
                      "upper]")
        if "dx_m" in sm:
            variables.append(self.variable("[sampling] dx_m", "dx_m", sm["dx_m"], 0.0,
                                           10_000.0, " m", allow_none=True))
        uncertain = {}
        for group, entries in self.data.get("uncertain", {}).items():
            for k, v in entries.items():
                key = f"{group}.{k}"
                low, high = UNCERTAIN[key][1]
                variables.append(self.variable(f"[uncertain.{group}] {k}", key, v, low, high, ""))
                uncertain[key] = v
                bare = [lab for lab, spec in train_list if self.train(spec).vehicle is None]
                if key.startswith("train.") and key != "train.axle_load_factor" and bare:
                    self.fail(f"[uncertain.{group}] {k}", v, f"needs trains with a vehicle "
                              f"model ({', '.join(bare)} has none)")
        psets = self.spec.sampling.parameter_sets
        if psets > 1 and all(v.is_grid for v in variables):
            self.fail("[sampling] parameter_sets", psets, "more than 1 needs a distribution in "
                      "[sampling] or [uncertain]")
        return variables, uncertain

    def variable(self, key, name, value, low, high, unit, allow_none=False):
        try:
            if isinstance(value, dict) and "dist" in value:
                return sampling.Variable(name, dist=sampling.distribution(value, key))
            return sampling.Variable(name, values=sampling.grid_values(
                value, key, low, high, unit, allow_none=allow_none))
        except ValueError as exc:
            raise SpecError(f"{self.path}: {shorten(exc)}") from None

    def track(self, models):
        """The spectrum of the [track] table (None: smooth), its grid and structure checked."""
        tk = self.spec.track
        if tk.model == "ballasted":
            self.ballasted(tk, models)
        spectrum = None
        if tk.psd != "none":
            try:
                spectrum = track.Spectrum(psd.make(tk.psd, **tk.params),
                                          tuple(tk.wavelengths_m), tk.n_terms)
            except ValueError as exc:
                self.refuse("[track]", exc)
            m_grid = spectrum.period / tk.dx_m
            if spectrum.period / math.ceil(m_grid) > math.pi / spectrum.omega_hi:
                self.fail("[track] dx_m", tk.dx_m, f"the profile grid must resolve the "
                          f"shortest wavelength {tk.wavelengths_m[0]:g} m: use dx_m <= "
                          f"{tk.wavelengths_m[0] / 2:g}")
        nprof = self.spec.sampling.profiles_per_case
        if nprof > 1 and (spectrum is None or not set(models) & {"2d", "3d"}):
            why = ("the track is smooth (psd = 'none')" if spectrum is None else
                   f"the model(s) {list(models)} have no track irregularity")
            self.fail("[sampling] profiles_per_case", nprof, f"{why}: use 1")
        return spectrum

    def ballasted(self, tk, models):
        """The ballasted track's structure and contact, built once to check them."""
        force = [m for m in models if m not in ("2d", "3d")]
        if force:
            self.fail("[track] model", "ballasted", f"the ballasted track needs vehicle models "
                      f"('2d', '3d'): not with {force}")
        try:
            TrackStructure(**tk.structure_parameters())
            HertzContact(**tk.contact_arguments())
        except ValueError as exc:
            self.refuse("[track.structure]", exc)

    def points(self, bridge):
        points = self.spec.outputs.points
        if points is None:
            return list(bridge.points)
        for p in points:
            if p not in bridge.points:
                self.fail("[outputs] points", p, f"allowed {sorted(bridge.points)}")
        return list(points)

    def details(self, bridge):
        out = []
        for i, d in enumerate(self.spec.fatigue.detail):
            where = f"[[fatigue.detail]] #{i + 1}"
            if d.point not in bridge.points:
                self.fail(f"{where} point", d.point, f"allowed {sorted(bridge.points)}")
            sec = bridge.section_at(bridge.points[d.point])
            try:
                Bridge.fibre_height(d.level, sec)
            except ValueError as exc:
                self.fail(f"{where} {d.level_key}", d.level, str(exc))
            out.append(Detail(d.name or f"detail{i + 1}", d.point, d.level, d.curve,
                              d.modular_ratio))
        return out

    def refine(self):
        """The [en1991] refinement settings (None: no refinement, or no [en1991])."""
        e = self.spec.en1991
        if e is None or e.refine is False:
            return None
        return tables.RefineTable() if e.refine is True else e.refine

    def partial_factors(self, details):
        """Detail name → the `fatigue.PartialFactors` its damage uses (the rule stated)."""
        f = self.spec.fatigue
        out = {}
        for d in details:
            try:
                out[d.name] = fatigue.partial_factors_for(d.curve, f.partial_factors, f.method,
                                                          f.consequence)
            except ValueError as exc:
                self.fail("[fatigue] partial_factors", f.partial_factors, str(exc))
        return out

    def weights(self, variables, train_list):
        """Design variable → {value: weight} for the pooled probabilities."""
        given = self.spec.sampling.weights
        if given is None:
            return {}
        out = {}
        grids = {v.name: v for v in variables}
        for key, name in (("speeds_kmh", "speed_kmh"), ("dx_m", "dx_m"), ("trains", "train")):
            w = getattr(given, key)
            if w is None:
                continue
            if name == "train":
                values = [lab for lab, _ in train_list]
            elif name in grids and grids[name].is_grid:
                values = list(grids[name].values)
            else:
                self.fail(f"[sampling.weights] {key}", w, f"weights need a grid of {key} (a "
                          "list or a range), not a distribution")
            if len(w) != len(values):
                self.fail(f"[sampling.weights] {key}", w, f"give one weight per value: "
                          f"{len(values)} values, {len(w)} weights")
            if sum(w) <= 0:
                self.fail(f"[sampling.weights] {key}", w, "the weights must not all be 0")
            out[name] = dict(zip(values, w, strict=True))
        return out

    def notes(self, bridge):
        """Defaults that change results, stated (the run prints them, meta.json keeps them)."""
        s, out = self.spec, []
        if "track" not in self.data:
            out.append("[track] not given: the default SNCF-type irregularity (paper Eq. 11, "
                       "A = 2e-6, B = 0.36) on every vehicle model")
        if s.track.model == "ballasted":
            given = sorted(s.track.structure.model_fields_set) if s.track.structure else []
            out.append("[track] model = 'ballasted': rail, pads, sleepers and ballast of the "
                       "published set (Zhai, Wang & Lin 2004, UIC 60; vbi_mc/data/"
                       f"ballasted_track.toml, status 'verify') except {given or 'none'}; "
                       f"contact {s.track.contact!r}")
        if "EN 1990" in s.limits.codes and s.limits.track_form is None:
            out.append("[limits] track_form not given: the deck acceleration is checked against "
                       "both EN 1990 A2.4.4.2.1 limits (3.5 m/s² ballasted, 5 m/s² direct "
                       "fastening); declare 'ballasted' or 'direct_fastened' for one verdict")
        out += self._damping_notes(bridge)
        if s.bridge.builtin is None:
            out += self._section_notes() + build.track_warnings(s.bridge, bridge)
        if s.en1991 is not None and "start_speed_kmh" not in self.data["en1991"]:
            out.append("[en1991] start_speed_kmh not given: 144 km/h (40 m/s)")
        if s.train is not None and s.train.kind == "ktx" and s.train.axle_load is None:
            out.append("[train] axle_load not given: static axle loads from the Table 3 masses")
        if s.fatigue.partial_factors is None:
            for d in self.details(bridge):
                pf = fatigue.partial_factors_for(d.curve, None, s.fatigue.method,
                                                 s.fatigue.consequence)
                out.append(f"[[fatigue.detail]] {d.name}: partial factors not given: {pf}")
        return out

    def _damping_notes(self, bridge):
        out, table = [], self.spec.bridge
        if bridge.damping_model == "modal":
            out.append(f"modal damping: ratio {bridge.damping_ratio:.4g} in every mode")
        if table.damping_ratio == "EN1991-2":
            span = float(build.span_lengths(table).max())
            extra = " + the additional damping of Eq. 6.13" if table.additional_damping else ""
            out.append(f"damping ratio {bridge.damping_ratio:.4g} from EN 1991-2 Table 6.6 "
                       f"({table.bridge_type}, span {span:g} m{extra})")
        if (bridge.damping_model == "rayleigh" and not bridge.damping_frequencies
                and bridge.damping_ratio > 0):
            m = bridge.modes()
            f_b = next(f for f, k in zip(m.frequencies, m.kinds, strict=True) if k == "bending")
            tors = [f for f, k in zip(m.frequencies, m.kinds, strict=True) if k == "torsion"]
            out.append(f"Rayleigh damping matched at the first bending ({f_b:.2f} Hz) and "
                       + (f"first torsion mode ({tors[0]:.2f} Hz)" if tors
                          else "second bending mode"))
        return out

    def _section_notes(self):
        out = sections.notes(self.spec.bridge)
        for i, sec in enumerate(self.data["bridge"].get("sections", [])):
            if "y_top_m" not in sec or "y_bottom_m" not in sec:
                y = math.sqrt(3 * sec["inertia_m4"] / sec["area_m2"])
                out.append(f"[bridge] sections[{i}]: fibre distances y_top_m / y_bottom_m "
                           f"not given: {y:.3f} m, half the depth of the solid rectangle of "
                           "the same A and I (sqrt(3I/A))")
            if "polar_inertia_m4" not in sec:
                out.append(f"[bridge] sections[{i}]: polar_inertia_m4 not given: the "
                           "torsion constant J is used for the torsional mass")
        if "damping_ratio" not in self.data["bridge"]:
            out.append("[bridge] damping_ratio not given: 0 (no structural damping)")
        return out

    # ------------------------------------------------------------------ whole-run checks
    def sizes(self, camp, train, bridge):
        """Cases, passages and a batch's memory, counted before anything is allocated."""
        grid = [len(v.values) for v in camp.variables if v.is_grid]
        cells = math.prod(grid)
        random = any(not v.is_grid for v in camp.variables)
        per_cell = point_designs.per_cell(camp, random)
        n_cases = cells * per_cell * len(camp.models)
        if n_cases > LIMITS["cases"]:
            raise SpecError(f"{self.path}: [sampling]: the design has {n_cases:.3g} cases "
                            f"(grid cells x parameter_sets x models): at most "
                            f"{LIMITS['cases']:.3g}")
        passages = cells * per_cell * sum(camp.samples_per_case({"model": m})
                                          for m in camp.models)
        if passages > LIMITS["passages"]:
            raise SpecError(f"{self.path}: [sampling] profiles_per_case = "
                            f"{camp.profiles_per_case}: the campaign has {passages:.3g} passages: "
                            f"at most {LIMITS['passages']:.3g}")
        need = batch_memory(camp, train, bridge)
        if need > MAX_BATCH_BYTES:
            raise SpecError(f"{self.path}: [campaign] dt = {camp.dt:g}, batch_size = "
                            f"{camp.batch_size}: one batch needs about {need / 2**30:.3g} GiB"
                            f"{cache_note(camp)} (limit {MAX_BATCH_BYTES / 2**30:.3g} GiB, "
                            "VBI_MC_MAX_BATCH_GIB): raise dt or lower batch_size")
        self.n_passages = passages

    def filter(self, camp, bridge):
        """The deck-acceleration filter's corner must lie below the Nyquist frequency of dt."""
        if set(camp.models) <= {"static"}:
            return
        scale = 1.0
        e = sampling.extremes(camp.variables, "bridge.youngs_modulus_factor")
        r = sampling.extremes(camp.variables, "bridge.density_factor")
        if e or r:
            scale = math.sqrt((e or (1.0, 1.0))[1] / (r or (1.0, 1.0))[0])
        f = bridge.frequencies(3) * scale
        cut = max(30.0, 1.5 * f[0], f[2])
        nyquist = 0.5 / camp.dt
        top = limits.DECK_FILTER_FACTOR * cut
        if top >= nyquist:
            self.fail("[campaign] dt", camp.dt, f"its Nyquist frequency {nyquist:.4g} Hz must "
                      f"exceed the EN 1990 deck-acceleration cut-off: the filter is flat to "
                      f"max(30 Hz, 1.5 f1, f3) = {cut:.4g} Hz with its corner at "
                      f"{limits.DECK_FILTER_FACTOR:g} times that, {top:.4g} Hz: use dt < "
                      f"{0.5 / top:.3g} s")

    def profile_period(self, camp, spectrum):
        """Profiles must be shorter than the spectral representation's period."""
        if spectrum is None or not set(camp.models) & {"2d", "3d"}:
            return
        longest = 0.0
        for case in _corner_cases(camp):
            br, ps = camp.build(case)
            for p in ps:
                lo, hi = profile_range(br, p, dt=camp.dt, approach_length=camp.track.approach_m,
                                       passages=ps)
                longest = max(longest, hi - lo + 2.0)
        if longest >= spectrum.period:
            self.fail("[track] n_terms", camp.track.n_terms,
                      f"the profiles must cover {longest:.0f} m but repeat every "
                      f"{spectrum.period:.0f} m: raise n_terms or the shortest wavelength")

    def histories(self, camp):
        if not camp.histories:
            return
        cases = camp.cases
        for cid, smp in camp.histories:
            if cid >= len(cases):
                self.fail("[outputs] histories", [cid, smp], f"case {cid} does not exist: the "
                          f"campaign has cases 0..{len(cases) - 1}")
            n = camp.samples_per_case(cases.iloc[cid])
            if smp >= n:
                self.fail("[outputs] histories", [cid, smp], f"case {cid} has samples "
                          f"0..{n - 1}")


def _corner_cases(camp):
    """Cases at the extremes of speed and dx: the longest profiles are among them."""
    ranges = {}
    for v in camp.variables:
        if v.name in ("speed_kmh", "dx_m"):
            if v.is_grid:
                vals = [x for x in v.values if not math.isnan(x)]
                ranges[v.name] = sorted({min(vals), max(vals)}) if vals else []
                if any(math.isnan(x) for x in v.values):
                    ranges[v.name].append(math.nan)
            else:
                ranges[v.name] = [float(x) for x in v.dist.ppf([1e-9, 1 - 1e-9])]
    speeds = ranges["speed_kmh"]
    dxs = ranges.get("dx_m", [math.nan]) or [math.nan]
    for speed, dx in itertools.product(speeds, dxs):
        yield {"speed_kmh": speed, "dx_m": dx}
