"""Campaign files as a new user writes them: every mistake refused in one line, before anything
runs or is written (issue 10), and a property-based fuzz test over mutated valid files."""

import datetime
import json
import math
import re
import time
import tracemalloc
import warnings
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_campaign import BASE, INLINE

from vbi_mc import campaign, cli
from vbi_mc.campaign import schema

ROOT = Path(__file__).parents[1]


def load_text(tmp_path, text, name="c.toml"):
    path = tmp_path / name
    (path.write_bytes if isinstance(text, bytes) else path.write_text)(text)
    return campaign.load(path), path


def refused(tmp_path, text, name="c.toml"):
    path = tmp_path / name
    (path.write_bytes if isinstance(text, bytes) else path.write_text)(text)
    with pytest.raises(campaign.SpecError) as err:
        campaign.load(path)
    msg = str(err.value)
    assert "\n" not in msg and len(msg) <= 400, msg
    assert msg.startswith(f"{path}: "), msg
    return msg


STIFF = INLINE.replace("1.25, 1.25, 1.25, 1.25, 1.25, 1.25, 1.25, 1.25, 1.25, 1.25,\n"
                       "                     1.25, 1.25, 1.25, 1.25, 1.25, 1.25, 1.25, 1.25, "
                       "1.25, 1.25", "0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5") \
    .replace("supports_m = [0.0, 25.0]", "supports_m = [0.0, 5.0]") \
    .replace("points_m = { M = 12.5 }", "points_m = { M = 2.5 }")

# (what a user wrote, what the one-line message must say)
CLASSES = {
    "binary garbage": (b"\x00\x9f\x92\x96 not toml \xff\xfe", r"not a UTF-8 text file \(byte"),
    "UTF-16 file": (BASE.encode("utf-16"), r"UTF-16 encoded: save it as UTF-8"),
    "dt as text": (BASE.replace("dt = 0.002", 'dt = "0.002"'),
                   r"\[campaign\] dt = '0.002': must be a number"),
    "seed as a word": (BASE.replace("seed = 11", 'seed = "eleven"'),
                       r"\[campaign\] seed = 'eleven': must be an integer"),
    "PSD parameter as text": (BASE.replace('psd = "sncf"', 'psd = "sncf"\nparams = { A = "x" }'),
                              r"\[track\]: params.A = 'x': must be a number"),
    "wavelengths as text": (BASE.replace('psd = "sncf"', 'psd = "sncf"\nwavelengths_m = "1-80"'),
                            r"\[track\] wavelengths_m = '1-80': must be a list"),
    "wavelengths as a scalar": (BASE.replace('psd = "sncf"', 'psd = "sncf"\nwavelengths_m = 3'),
                                r"\[track\] wavelengths_m = 3: must be a list"),
    "three wavelengths": (BASE.replace('psd = "sncf"', 'psd = "sncf"\nwavelengths_m = [1, 2, 3]'),
                          r"\[track\] wavelengths_m = \[1, 2, 3\]: has 3 items: allowed at most 2"),
    "loads and positions differ": (
        INLINE.replace('kind = "hslm"\nname = "A4"',
                       'kind = "moving_forces"\nloads_N = [1.0, 2.0]\npositions_m = [0, 1, 2]'),
        r"\[train\]: loads_N has 2 values but positions_m has 3"),
    "n_passenger as a word": (BASE.replace("n_passenger = 3", 'n_passenger = "three"'),
                              r"\[train\] n_passenger = 'three': must be an integer"),
    "1e7 passenger cars": (BASE.replace("n_passenger = 3", "n_passenger = 10000000"),
                           r"\[train\] n_passenger = 10000000: must be <= 40"),
    "a speed step of 1e-9": (
        BASE.replace("speeds_kmh = [320.0]",
                     "speeds_kmh = { start = 100.0, stop = 250.0, step = 1e-9 }"),
        r"\[sampling\] speeds_kmh = .*the range has 1.5e\+11 values: at most 10000"),
    "a dt of 1e-9": (BASE.replace("dt = 0.002", "dt = 1e-9"),
                     r"\[campaign\] dt = 1e-09.*one batch needs about .* GiB"),
    "a long list with one bad entry": (
        BASE.replace("speeds_kmh = [320.0]",
                     "speeds_kmh = [" + ", ".join(["300.0"] * 5000) + ', "fast"]'),
        r"\[sampling\] speeds_kmh = \[300.0, .*… \(5001 items\): item 5000 = 'fast'"),
    "a single support": (INLINE.replace("supports_m = [0.0, 25.0]", "supports_m = [0.0]"),
                         r"\[bridge\] supports_m = \[0.0\]: .*rigid-body mode"),
    "a wavelength the grid cannot resolve": (
        BASE.replace('psd = "sncf"', 'psd = "sncf"\nwavelengths_m = [0.05, 80.0]'),
        r"\[track\] dx_m = 0.05: the profile grid must resolve the shortest wavelength"),
    "dt too coarse for the acceleration filter": (
        STIFF, r"\[campaign\] dt = 0.002: its Nyquist frequency 250 Hz must exceed the EN 1990 "
               r"deck-acceleration cut-off"),
    "a history of a case that does not exist": (
        BASE.replace("histories = [[1, 2]]", "histories = [[7, 0]]"),
        r"\[outputs\] histories = \[7, 0\]: case 7 does not exist: the campaign has cases 0..1"),
    "a history of a sample that does not exist": (
        BASE.replace("histories = [[1, 2]]", "histories = [[1, 5]]"),
        r"\[outputs\] histories = \[1, 5\]: case 1 has samples 0..4"),
    "a typo in a key": (
        INLINE.replace("poisson_ratio", "poison_ratio"),
        r"\[bridge\]: unknown key\(s\) \['poison_ratio'\] \(did you mean 'poisson_ratio'\?\)"),
    "a typo in a table": (BASE.replace("[sampling]", "[sampeling]"),
                          r"unknown table\(s\) \['sampeling'\] \(did you mean 'sampling'\?\)"),
    "a damping ratio in percent": (
        INLINE.replace("damping_ratio = 0.02", "damping_ratio = 1.6"),
        r"\[bridge\] damping_ratio = 1.6: must be < 1: a damping ratio is a fraction of "
        r"critical damping \(1.6 % is 0.016\)"),
    "an uncertain damping ratio in percent": (
        BASE.replace('damping_ratio = { dist = "uniform", loc = 0.03, scale = 0.04 }',
                     "damping_ratio = [2.0, 5.0]"),
        r"\[uncertain.bridge\] damping_ratio = \[2.0, 5.0\]: item 0 = 2.0 is outside 0 .. 0.99: "
        r"a damping ratio is a fraction of critical damping \(2 % is 0.02\)"),
    "an unknown S-N curve": (
        BASE.replace('curve = "post-tensioning curved tendons in steel ducts"', 'curve = "x"'),
        r"\[\[fatigue.detail\]\] #1 curve = 'x': S-N curve 'x' is unknown"),
}


@pytest.mark.parametrize("name", list(CLASSES))
def test_each_class_of_mistake_is_refused_in_one_line(tmp_path, name):
    text, message = CLASSES[name]
    msg = refused(tmp_path, text)
    assert re.search(message, msg), msg


def test_messages_quote_at_most_a_short_excerpt(tmp_path):
    msg = refused(tmp_path, CLASSES["a long list with one bad entry"][0])
    assert len(msg) < 200 + len(str(tmp_path))


def test_the_size_guard_answers_at_once_and_allocates_nothing(tmp_path):
    for name in ("a speed step of 1e-9", "1e7 passenger cars", "a dt of 1e-9"):
        path = tmp_path / "c.toml"
        path.write_text(CLASSES[name][0])
        tracemalloc.start()
        t0 = time.perf_counter()
        with pytest.raises(campaign.SpecError):
            campaign.load(path)
        elapsed = time.perf_counter() - t0
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        assert elapsed < 1.0, f"{name}: {elapsed:.2f} s"
        assert peak < 50 * 2**20, f"{name}: {peak / 2**20:.0f} MiB"


def test_refused_at_load_means_nothing_is_written(tmp_path, capsys):
    for name in ("a single support", "dt too coarse for the acceleration filter",
                 "a wavelength the grid cannot resolve", "a history of a case that does not exist"):
        path = tmp_path / "c.toml"
        path.write_text(CLASSES[name][0])
        out = tmp_path / "results"
        assert cli.main(["run", str(path), "--out", str(out), "--quiet"]) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"vbi-mc: error: {path}: ") and err.count("\n") == 1
        assert "Traceback" not in err
        assert not out.exists(), f"{name}: {sorted(out.rglob('*'))}"


def test_the_stated_defaults_of_an_inline_bridge(tmp_path):
    camp, _ = load_text(tmp_path, INLINE)
    notes = " ".join(camp.notes)
    assert "fibre distances y_top_m / y_bottom_m not given" in notes
    assert "sqrt(3I/A)" in notes and "polar_inertia_m4 not given" in notes
    assert "Rayleigh damping matched at the first bending" in notes


# ----------------------------------------------------------------------------- fuzzing

VALID = {"base": BASE, "inline": INLINE,
         "default": (ROOT / "campaigns" / "default.toml").read_text(),
         "paper": (ROOT / "campaigns" / "paper.toml").read_text(),
         "en1991": (ROOT / "campaigns" / "en1991_hslm.toml").read_text(),
         "subset": BASE.replace("dx_m = [0.0, 37.5]\nprofiles_per_case = 5",
                                'dx_m = [0.0, 37.5]\ndesign = "subset"').replace(
             "[uncertain.bridge]\ndamping_ratio = { dist = \"uniform\", loc = 0.03, scale = "
             "0.04 }\n", "").replace("histories = [[1, 2]]", "") + """
[subset]
limit_states = [{ quantity = "body_acc_max_m_s2", threshold = 0.4 }, { limit = "uic_deflection" }]
n_per_level = 200

[sampling.weights]
speeds_kmh = [1.0]
"""}


def _toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (datetime.date, datetime.datetime)):
        return v.isoformat()
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(k)} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(type(v))


def to_toml(data, prefix=()):
    """A small TOML writer for the fuzz test: tables, arrays of tables, inline values."""
    lines, subs = [], []
    for k, v in data.items():
        if isinstance(v, dict) and prefix is not None:
            subs.append((k, v))
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v) and prefix:
            subs.append((k, v))
        else:
            lines.append(f"{json.dumps(k)} = {_toml_value(v)}")
    out = "\n".join(lines) + "\n"
    for k, v in subs:
        name = ".".join(json.dumps(p) for p in (*prefix, k))
        if isinstance(v, list):
            for item in v:
                out += f"\n[[{name}]]\n" + to_toml(item, None)
        else:
            out += f"\n[{name}]\n" + to_toml(v, (*prefix, k))
    return out


def _leaves(data, path=()):
    """Paths to every key of every table (and every list item), for mutation."""
    out = []
    if isinstance(data, dict):
        for k, v in data.items():
            out.append((*path, k))
            out += _leaves(v, (*path, k))
    elif isinstance(data, list):
        for i, v in enumerate(data[:3]):
            out.append((*path, i))
            out += _leaves(v, (*path, i))
    return out


VALUES = st.one_of(
    st.sampled_from(["", "x", "0.002", "none", "3d", "static", "A1", "bottom", "ktx", "sncf",
                     "z" * 500, "EN1993:71", "é"]),
    st.sampled_from([-1, 0, 1, 2, 3, 7, 10**7, 2**70, -(2**70)]),
    st.sampled_from([-1.5, 0.0, 1e-9, 2.7, 0.05, 1e300, math.nan, math.inf, -math.inf]),
    st.booleans(),
    st.sampled_from([[], [1], [1, 2, 3], ["a"], [[1]], [1.0, "none"], [0.0] * 20_000,
                     [{"a": 1}]]),
    st.sampled_from([{}, {"dist": "norm"}, {"dist": "norm", "loc": 1, "scale": 0.1},
                     {"start": 0.0, "stop": 1.0, "step": 1e-9}, {"unknown": 1}]),
    st.just(datetime.date(1979, 5, 27)),
)


def _get(data, path):
    for p in path[:-1]:
        data = data[p]
    return data


@st.composite
def mutated(draw):
    import tomllib

    name = draw(st.sampled_from(sorted(VALID)))
    data = tomllib.loads(VALID[name])
    kind = draw(st.sampled_from(["value", "value", "value", "delete", "add", "list", "bytes",
                                 "truncate"]))
    paths = _leaves(data)
    if kind in ("value", "delete", "list", "add"):
        path = draw(st.sampled_from(paths))
        parent = _get(data, path)
        if kind == "value":
            parent[path[-1]] = draw(VALUES)
        elif kind == "delete":
            if isinstance(parent, list):
                parent.pop(path[-1])
            else:
                del parent[path[-1]]
        elif kind == "list":
            target = parent[path[-1]]
            if isinstance(target, list) and target:
                target.append(target[0]) if draw(st.booleans()) else target.pop()
            else:
                parent[path[-1]] = [target, target]
        else:
            holder = parent if isinstance(parent, dict) else data
            holder[draw(st.sampled_from(["speed", "dtt", "Model", "seeds", "x y"]))] = 1
        return to_toml(data)
    text = VALID[name]
    if kind == "truncate":
        return text[:draw(st.integers(0, len(text)))]
    raw = text.encode()
    choice = draw(st.sampled_from(["utf16", "latin1", "garbage", "bom"]))
    if choice == "utf16":
        return text.encode("utf-16")
    if choice == "latin1":
        return text.replace('name = "', 'name = "café ').encode("latin-1", errors="replace")
    if choice == "bom":
        return b"\xef\xbb\xbf" + raw
    at = draw(st.integers(0, len(raw)))
    return raw[:at] + draw(st.binary(min_size=1, max_size=8)) + raw[at:]


KEY_WORDS = None


def _key_words():
    """Every table and key name of the schema, and the words of encoding and syntax errors."""
    global KEY_WORDS
    if KEY_WORDS is None:
        words = set()

        def walk(model):
            for k, f in model.model_fields.items():
                words.add(k)
                sub = schema.model_of(f.annotation)
                if sub is not None and sub is not model:
                    walk(sub)

        walk(schema.CampaignFile)
        KEY_WORDS = words | {"TOML", "UTF-8", "UTF-16", "--batch-size"}
    return KEY_WORDS


@settings(max_examples=1000, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                 HealthCheck.function_scoped_fixture])
@given(mutated())
def test_fuzz_mutated_campaign_files_load_or_are_refused_cleanly(tmp_path, text):
    path = tmp_path / "fuzz.toml"
    (path.write_bytes if isinstance(text, bytes) else path.write_text)(text)
    before = sorted(p.name for p in tmp_path.iterdir())
    try:
        camp = campaign.load(path)
    except campaign.SpecError as exc:
        msg = str(exc)
        assert "\n" not in msg, msg
        assert len(msg) <= 400, msg
        assert msg.startswith(f"{path}: "), msg
        body = msg[len(str(path)) + 2:]
        assert any(re.search(rf"\b{re.escape(w)}\b", body) for w in _key_words()), msg
    else:
        cases = camp.cases
        assert 1 <= len(cases) <= schema.LIMITS["cases"]
        assert camp.dt > 0 and camp.batch_size >= 1
    assert sorted(p.name for p in tmp_path.iterdir()) == before


# ----------------------------------------------------------------------------- library calls


def _library_calls():
    import vbi_mc as vm
    from vbi_mc.excitation import psd, track
    from vbi_mc.model import trains

    prof = track.generate(psd.SNCF(), (0.0, 50.0), n=1, seed=0)
    return {
        "generate dx=0": (lambda: track.generate(psd.SNCF(), (0.0, 50.0), dx=0), r"dx = 0 "),
        "generate dx=NaN": (lambda: track.generate(psd.SNCF(), (0.0, 50.0), dx=math.nan),
                            r"dx = nan "),
        "generate n=2.7": (lambda: track.generate(psd.SNCF(), (0.0, 50.0), n=2.7),
                           r"n = 2.7 must be a positive integer"),
        "quality band reversed": (lambda: track.quality_index(prof, (25.0, 3.0)),
                                  r"band = \(25.0, 3.0\)"),
        "quality band NaN": (lambda: track.quality_index(prof, (math.nan, 25.0)),
                             r"band = \(nan, 25.0\) must be finite"),
        "PSD parameter text": (lambda: psd.SNCF(A="x"),
                               r"SNCF.A = 'x' must be a positive finite number"),
        "section area text": (lambda: vm.Section("a", 1.0, 1.0), r"Section.area"),
        "modes n=2.7": (lambda: vm.bridges.song_choi_3span().modes(2.7), r"n = 2.7"),
        "loads and positions": (lambda: trains.moving_forces([1.0, 2.0], [0.0, 1.0, 2.0]),
                                r"loads has 2 values but positions has 3"),
        "KTX cars 2.7": (lambda: trains.ktx(2.7), r"n_passenger must be an integer"),
        "section stiffness overflows": (
            lambda: vm.Bridge([1.0] * 4, [vm.Section(1.0, 1e300, 1.0)] * 4, [0.0, 4.0], 3e10,
                              0.2, 2500.0),
            r"sections\[0\]\.inertia = 1e\+300 makes E·I = inf"),
        "section mass overflows": (
            lambda: vm.Bridge([1.0] * 4, [vm.Section(1e299, 1.0, 1.0)] * 4, [0.0, 4.0], 3e10,
                              0.2, 2500.0),
            r"sections\[0\]\.area = 1e\+299 makes ρ·A \+ non-structural mass = 2\.5e\+302"),
    }


@pytest.mark.parametrize("name", list(_library_calls()))
def test_library_functions_refuse_bad_arguments_naming_them(name):
    call, message = _library_calls()[name]
    with pytest.raises(ValueError, match=message):
        call()


def test_every_key_is_documented_and_the_reference_is_current():
    from vbi_mc.campaign.schema import docs as schema_docs

    assert schema_docs.undocumented() == []
    readme = (ROOT / "campaigns" / "README.md").read_text(encoding="utf-8")
    assert readme == schema_docs.reference(), ("campaigns/README.md is stale: regenerate it "
                                               "with python -m vbi_mc.campaign.schema.docs")


def test_a_stray_entry_in_a_huge_list_is_named_by_index_and_value(tmp_path):
    speeds = [f"{200 + i * 1e-3:.3f}" for i in range(100_000)]
    speeds[73_512] = '"fast"'
    text = (ROOT / "campaigns" / "default.toml").read_text().replace(
        "speeds_kmh = { start = 200.0, stop = 400.0, step = 50.0 }",
        f"speeds_kmh = [{', '.join(speeds)}]")
    message = refused(tmp_path, text)
    assert "item 73512 = 'fast' is not a finite number" in message
    lengths = ", ".join(["1.25"] * 5000 + ['"x"'])
    text = (ROOT / "campaigns" / "en1991_hslm.toml").read_text()
    start = text.index("element_lengths_m = [")
    end = text.index("]", start) + 1
    message = refused(tmp_path, text[:start] + f"element_lengths_m = [{lengths}]" + text[end:])
    assert "at most 2000" in message and "item 5000 = 'x' is not a finite number" in message


def test_finite_inputs_whose_products_overflow_are_refused_quietly(tmp_path):
    """A lognormal of scale 0 and an inertia of 1e300 m⁴ are each refused in one line, naming
    the field, without the NumPy or SciPy warnings their arithmetic used to print first."""
    text = (ROOT / "campaigns" / "en1991_hslm.toml").read_text()
    start = text.index("inertia_m4 = ")
    end = text.index("\n", start)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        message = refused(tmp_path, text[:start] + "inertia_m4 = 1e300" + text[end:])
        assert "[bridge]: sections[0].inertia = 1e+300 makes E·I = inf" in message
        text = (ROOT / "campaigns" / "default.toml").read_text()
        assert "s = 0.3, scale = 0.05" in text
        message = refused(tmp_path, text.replace("s = 0.3, scale = 0.05", "s = 0.3, scale = 0"))
        assert "damping_ratio" in message and "has no finite quantiles" in message


def test_a_track_off_the_deck_is_warned_when_the_run_starts(tmp_path, capsys):
    """An eccentricity of 20 m (a unit slip, or measured from a kerb) runs, but not silently."""
    camp, _ = load_text(tmp_path, INLINE)
    assert not [n for n in camp.notes if "tracks_m" in n]
    off = INLINE.replace("tracks_m = [2.0]", "tracks_m = [20.0, -2.0]")
    camp, path = load_text(tmp_path, off)
    warned = [n for n in camp.notes if "tracks_m" in n]
    assert len(warned) == 1 and warned[0].startswith("WARNING: [bridge] tracks_m[0] = 20 m lies "
                                                     "beyond the width of the widest section")
    camp, _ = load_text(tmp_path, off.replace("tracks_m = [20.0, -2.0]",
                                              "tracks_m = [2.0, -7.0]\ndeck_width_m = 12.0"),
                          "c2.toml")
    warned = [n for n in camp.notes if "tracks_m" in n]
    assert warned == ["WARNING: [bridge] tracks_m[1] = -7 m lies beyond half the deck_width_m = "
                      "12 m: a track's eccentricity is its signed distance in m from the girder "
                      "axis"]
    # the run prints it as a warning, not as a default
    assert cli.main(["run", str(path), "--out", str(tmp_path / "r"), "--jobs", "1",
                     "--quiet"]) == 0
    err = capsys.readouterr().err
    assert "  warning: [bridge] tracks_m[0] = 20 m lies beyond" in err
