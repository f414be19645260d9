"""Campaign engine: validation, reproducibility across execution settings, resume."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from vbi_mc import campaign, cli

BASE = """\
[campaign]
name = "tiny"
seed = 11
model = "3d"
dt = 0.002
batch_size = 64

[bridge]
builtin = "song_choi_3span"

[train]
kind = "ktx"
n_passenger = 3

[second_train]
track = 1

[sampling]
speeds_kmh = [320.0]
dx_m = [0.0, 37.5]
profiles_per_case = 5

[uncertain.bridge]
damping_ratio = { dist = "uniform", loc = 0.03, scale = 0.04 }

[track]
psd = "sncf"
approach_m = 30

[outputs]
points = ["A", "B", "C"]
histories = [[1, 2]]

[[fatigue.detail]]
name = "tendon_A"
point = "A"
fibre = -1.6
curve = "post-tensioning curved tendons in steel ducts"
modular_ratio = 5.5
"""


def write(tmp_path, text, name="c.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


INVALID = [
    (BASE.replace('model = "3d"', 'model = "4d"'), r"\[campaign\] model = '4d'.*allowed"),
    (BASE.replace("dt = 0.002", "dt = 0.0"), r"\[campaign\] dt = 0.0.*> 0"),
    (BASE.replace("seed = 11", "seed = -3"), r"\[campaign\] seed = -3"),
    (BASE.replace('builtin = "song_choi_3span"', 'builtin = "golden_gate"'),
     r"\[bridge\] builtin = 'golden_gate'.*song_choi_3span"),
    (BASE.replace("speeds_kmh = [320.0]", "speeds_kmh = [320.0, -10.0]"),
     r"\[sampling\] speeds_kmh.*-10.0 is outside"),
    (BASE.replace("[second_train]\ntrack = 1\n", ""), r"\[sampling\] dx_m.*second_train"),
    (BASE.replace("[uncertain.bridge]", "[uncertain.deck]"),
     r"\[uncertain\]: unknown key\(s\) \['deck'\]"),
    (BASE.replace('dist = "uniform"', 'dist = "banana"'), r"dist = 'banana' is not"),
    (BASE.replace("scale = 0.04", "scale = -0.04"), r"no finite quantiles|do not fit"),
    (BASE.replace('points = ["A", "B", "C"]', 'points = ["A", "Z"]'),
     r"\[outputs\] points = 'Z'.*allowed"),
    (BASE.replace('curve = "post-tensioning curved tendons in steel ducts"',
                  'curve = "unobtainium"'), r"fatigue.detail.*unobtainium"),
    (BASE.replace('n_passenger = 3', 'n_passenger = 3\ntrack = 4'), r"\[train\] track = 4"),
    (BASE + "\n[sweep]\nspeed = 1\n", r"unknown table\(s\) \['sweep'\]"),
    (BASE.replace("profiles_per_case = 5", "profiles_per_case = 5\nparameter_set = 2"),
     r"\[sampling\]: unknown key\(s\) \['parameter_set'\]"),
    (BASE.replace('model = "3d"', 'model = "static"'), r"profiles_per_case = 5.*irregularity"),
    (BASE.replace('psd = "sncf"', 'psd = "sncf"\nn_terms = 64'),
     r"\[track\] n_terms = 64.*repeat every"),
    ("[campaign\nname = 1", r"not valid TOML"),
]


@pytest.mark.parametrize(("text", "message"), INVALID)
def test_invalid_campaign_files_name_file_key_and_value(tmp_path, text, message):
    path = write(tmp_path, text)
    with pytest.raises(campaign.SpecError, match=message) as err:
        campaign.load(path)
    assert str(path) in str(err.value)
    assert "\n" not in str(err.value)


def test_cli_reports_a_bad_file_in_one_line_with_status_2(tmp_path, capsys):
    path = write(tmp_path, BASE.replace("dt = 0.002", "dt = -1"))
    assert cli.main(["run", str(path), "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("vbi-mc: error:") and "dt = -1" in err and "\n" not in err
    assert not (tmp_path / "r" / "runs.parquet").exists()
    assert cli.main(["run", str(tmp_path / "missing.toml")]) == 2


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("ref")
    path = write(tmp, BASE)
    out = campaign.run(campaign.load(path), out=tmp / "r", jobs=1, progress=False)
    return path, out, pd.read_parquet(out / "runs.parquet")


def test_results_table_meta_and_histories(reference):
    path, out, runs = reference
    assert len(runs) == 2 * 5
    assert list(runs[["case_id", "sample"]].itertuples(index=False, name=None)) == [
        (c, s) for c in range(2) for s in range(5)]
    for col in ("speed_kmh", "dx_m", "bridge.damping_ratio", "defl_C_max_m",
                "torsion_B_max_rad", "stress_bottom_A_max_Pa", "acc_B_track1_max_m_s2",
                "deck_twist_max_m", "body_acc_max_m_s2", "contact_force_min_N",
                "unloading_ratio_max", "damage_tendon_A", "limit_uic_deflection_utilisation",
                "limit_en1990_deck_acc_ballasted_pass", "track0_sigma_d1_m"):
        assert col in runs.columns
    assert runs["bridge.damping_ratio"].nunique() == 2          # one draw per case
    assert runs.defl_C_max_m.nunique() == 10                     # every profile differs
    meta = json.loads((out / "meta.json").read_text())
    assert meta["n_passages"] == 10 and meta["seed"] == 11 and len(meta["spec_hash"]) == 64
    assert {"vbi_mc", "numpy", "scipy", "numba", "llvmlite", "rainflow", "pydantic",
            "fpdf2", "joblib"} <= set(meta["versions"])
    assert "dask" not in meta["versions"] and meta["backend"] == "loky"
    assert meta["hardware"]["cores"] >= 1 and "source" in meta     # None outside a checkout
    deck_filter = meta["modes"]["deck_filter"]                   # EN 1990's f_max, passed flat
    assert deck_filter["gain_at_f_max"] >= 0.99 and deck_filter["gain_at_2_f_max"] <= 0.1
    assert "order 8" in deck_filter["filter"] and deck_filter["f_max_hz"] >= 30.0
    assert (out / "campaign.toml").read_text() == path.read_text()
    hist = pd.read_parquet(out / "histories" / "case000001_sample000002.parquet")
    assert {"t_s", "deflection_B_m", "stress_bottom_A_Pa"} <= set(hist.columns)
    assert hist.deflection_B_m.abs().max() == pytest.approx(
        runs.query("case_id == 1 and sample == 2").defl_B_max_m.iloc[0], rel=1e-12)


def test_any_passage_regenerated_after_the_run(reference):
    """Results.regenerate rebuilds a sample's full histories: against the one the campaign
    saved, 1e-9 of each channel's peak (deck accelerations 1e-8: the measured 2e-9 is the
    rounding of a small difference of large modal terms; see vbi_mc.campaign.regenerate)."""
    from vbi_mc.assess import columns as colname
    from vbi_mc.output import results

    _, out, runs = reference
    res = results.open_results(out)
    full = res.regenerate(1, 2)
    saved = res.history(1, 2)
    assert full.t.tolist() == saved.t_s.tolist()
    for name, hist in colname.history_channels(full, res.campaign.points).items():
        ref = saved[name].to_numpy()
        tol = 1e-8 if name.startswith("acceleration") else 1e-9
        assert abs(hist.ravel() - ref).max() <= tol * abs(ref).max(), name
    row = runs.query("case_id == 1 and sample == 2").iloc[0]
    assert abs(full.deflection("C")).max() == pytest.approx(row.defl_C_max_m, rel=1e-9)
    # every channel, the vehicles too, not just what was saved
    assert full.has_vehicles and full.body_acceleration.shape[0] == full.t.size
    assert {"moment_B_Nm", "deflection_B_track1_m"} <= set(full.to_frame().columns)
    with pytest.raises(results.ResultsError, match="case 1 has samples 0..4"):
        res.regenerate(1, 5)
    with pytest.raises(results.ResultsError, match="not a case"):
        res.regenerate(7, 0)


def _same(a, b):
    pd.testing.assert_frame_equal(a, b, check_exact=True)


def test_two_loky_workers_give_the_identical_table(reference, tmp_path):
    path, _, runs = reference
    out = campaign.run(campaign.load(path), out=tmp_path / "r", jobs=2, progress=False)
    _same(pd.read_parquet(out / "runs.parquet"), runs)


def test_batch_sizes_give_the_identical_table(reference, tmp_path):
    path, _, runs = reference
    for size in (1, 64):
        out = campaign.run(campaign.load(path, batch_size=size), out=tmp_path / f"r{size}",
                           jobs=1, progress=False)
        _same(pd.read_parquet(out / "runs.parquet"), runs)


def test_dask_local_cluster_gives_the_identical_table(reference, tmp_path):
    pytest.importorskip("dask.distributed")
    path, _, runs = reference
    out = campaign.run(campaign.load(path), out=tmp_path / "r", backend="dask", workers=2,
                       progress=False)
    _same(pd.read_parquet(out / "runs.parquet"), runs)
    meta = json.loads((out / "meta.json").read_text())      # where it ran, not just jobs
    assert meta["scheduler"].startswith("tcp://") and meta["cluster"] == "local"
    assert meta["dask_workers"] == 2 and "distributed" in meta["versions"]


def test_killed_run_resumes_to_the_identical_table(reference, tmp_path):
    path, _, runs = reference
    out = tmp_path / "r"
    cmd = [sys.executable, "-m", "vbi_mc.cli", "run", str(path), "--jobs", "1",
           "--batch-size", "1", "--out", str(out), "--quiet"]
    env = dict(os.environ, PYTHONPATH=str(Path(campaign.__file__).parents[2]))
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while time.time() < deadline and len(list((out / "chunks").glob("*.parquet"))) < 3:
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    done = len(list((out / "chunks").glob("*.parquet")))
    assert 3 <= done < 10, "the run was not interrupted midway"
    assert not (out / "runs.parquet").exists()
    assert cli.main(["run", str(path), "--jobs", "1", "--out", str(out), "--quiet"]) == 0
    meta = json.loads((out / "meta.json").read_text())
    assert meta["resumed_passages"] >= 3
    _same(pd.read_parquet(out / "runs.parquet"), runs)


def test_resuming_a_different_campaign_is_refused(reference, tmp_path):
    path, out, _ = reference
    other = write(tmp_path, BASE.replace("seed = 11", "seed = 12"))
    with pytest.raises(campaign.SpecError, match="different campaign"):
        campaign.run(campaign.load(other), out=out, progress=False)


def test_designs_and_seeds():
    from vbi_mc import seeds as seed_rule
    from vbi_mc.campaign import sampling

    speed = sampling.Variable("v", values=(200.0, 300.0))
    damp = sampling.Variable("xi", dist=sampling.distribution({"dist": "uniform", "loc": 0.01,
                                                               "scale": 0.04}))
    for method in ("grid_mc", "lhs", "sobol"):
        frame = sampling.design([speed, damp], method, n=8, seed=3)
        assert len(frame) == 16 and frame.xi.between(0.01, 0.05).all()
        again = sampling.design([speed, damp], method, n=8, seed=3)
        pd.testing.assert_frame_equal(frame, again)
    lhs = sampling.design([damp], "lhs", n=10, seed=1)
    # a Latin hypercube puts one point in each tenth of the range
    bins = ((lhs.xi - 0.01) / 0.004).astype(int)
    assert sorted(bins) == list(range(10))
    a = seed_rule.profile(5, 1, 2, 0).generate_state(2)
    b = seed_rule.profile(5, 1, 2, 1).generate_state(2)
    assert (a != b).any()


INLINE = """\
[campaign]
name = "inline bridge, HSLM"
model = ["moving_force", "static"]
dt = 0.002

[bridge]
element_lengths_m = [1.25, 1.25, 1.25, 1.25, 1.25, 1.25, 1.25, 1.25, 1.25, 1.25,
                     1.25, 1.25, 1.25, 1.25, 1.25, 1.25, 1.25, 1.25, 1.25, 1.25]
sections = [{ area_m2 = 6.0, inertia_m4 = 4.5, torsion_constant_m4 = 9.0 }]
supports_m = [0.0, 25.0]
youngs_modulus_Pa = 3.4e10
poisson_ratio = 0.2
density_kg_m3 = 2500.0
damping_ratio = 0.02
tracks_m = [2.0]
points_m = { M = 12.5 }

[train]
kind = "hslm"
name = "A4"

[sampling]
speeds_kmh = [160.0, 280.0]

[outputs]
points = ["M"]
"""


def test_inline_bridge_and_force_models(tmp_path):
    path = write(tmp_path, INLINE)
    camp = campaign.load(path)
    out = campaign.run(camp, out=tmp_path / "r", jobs=1, progress=False)
    runs = pd.read_parquet(out / "runs.parquet")
    assert list(runs.model) == ["moving_force", "moving_force", "static", "static"]
    assert runs.dx_m.isna().all() and "body_acc_max_m_s2" not in runs
    # the static model's deflection does not depend on speed; the dynamic one does
    static = runs[runs.model == "static"].defl_M_max_m.to_numpy()
    dyn = runs[runs.model == "moving_force"].defl_M_max_m.to_numpy()
    assert static[0] == pytest.approx(static[1], rel=1e-3)
    assert abs(dyn[1] - dyn[0]) > 1e-3 * dyn[0]
    assert (runs.limit_en1990_deck_acc_ballasted_utilisation[runs.model == "static"] == 0).all()


def _descendants(pid):
    """PIDs of all processes below ``pid`` (read from /proc)."""
    children = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                ppid = int((d / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            children.setdefault(ppid, []).append(int(d.name))
    out, todo = set(), [pid]
    while todo:
        for c in children.get(todo.pop(), []):
            out.add(c)
            todo.append(c)
    return out


def _alive(pid):
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return False
    return state != "Z"          # a zombie has exited; only its parent has not reaped it


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="needs /proc to find child processes")
def test_killed_campaign_leaves_no_worker_alive(tmp_path):
    path = write(tmp_path, BASE.replace("profiles_per_case = 5", "profiles_per_case = 40"))
    out = tmp_path / "r"
    cmd = [sys.executable, "-m", "vbi_mc.cli", "run", str(path), "--jobs", "2",
           "--batch-size", "4", "--out", str(out), "--quiet"]
    env = dict(os.environ, PYTHONPATH=str(Path(campaign.__file__).parents[2]))
    log = tmp_path / "stderr.txt"
    with log.open("w") as stderr:   # the workers and loky's resource tracker write here too
        proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=stderr)
    deadline = time.time() + 120
    while time.time() < deadline and not list((out / "chunks").glob("*.parquet")):
        time.sleep(0.05)
    kids = _descendants(proc.pid)
    assert kids, "the campaign started no worker process"
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    deadline = time.time() + 5.0
    while time.time() < deadline and any(_alive(p) for p in kids):
        time.sleep(0.1)
    assert not [p for p in kids if _alive(p)], "workers outlived the killed campaign"
    # the tracker removed the killed run's memmapping folders and semaphores without a warning
    # ("resource_tracker: There appear to be 2 leaked folder objects ...")
    assert "leaked" not in log.read_text(), log.read_text()[-500:]
    assert not list(Path("/dev/shm").glob(f"joblib_memmapping_folder_{proc.pid}_*"))


def test_a_rerun_of_a_finished_campaign_changes_nothing(reference, capsys):
    path, out, _ = reference
    files = {f: f.read_bytes() for f in out.rglob("*") if f.is_file()}
    mtimes = {f: f.stat().st_mtime_ns for f in files}
    assert cli.main(["run", str(path), "--out", str(out), "--quiet"]) == 0
    printed = capsys.readouterr().out
    assert "already complete" in printed and "passages/s" not in printed
    assert {f: f.read_bytes() for f in out.rglob("*") if f.is_file()} == files
    assert {f: f.stat().st_mtime_ns for f in files} == mtimes


def test_a_history_asked_for_later_solves_just_its_passage(reference, tmp_path, capsys):
    """What is recorded does not decide whether results are the same: adding a history to a
    finished campaign keeps its spec hash, solves that one passage again and changes no row."""
    import shutil

    path, done, runs = reference
    out = tmp_path / "r"
    shutil.copytree(done, out)
    chunks = {f: (f.read_bytes(), f.stat().st_mtime_ns) for f in (out / "chunks").iterdir()}
    more = write(tmp_path, BASE.replace("histories = [[1, 2]]", "histories = [[1, 2], [0, 3]]"))
    assert campaign.load(more).spec_hash == campaign.load(path).spec_hash
    assert campaign.state(campaign.load(more), out)[0] == "partial"
    assert cli.main(["run", str(more), "--out", str(out), "--jobs", "1", "--quiet"]) == 0
    err = capsys.readouterr().err
    assert "(all done; 1 newly asked histories: their passages are solved again" in err
    assert {f: (f.read_bytes(), f.stat().st_mtime_ns) for f in (out / "chunks").iterdir()} \
        == chunks
    _same(pd.read_parquet(out / "runs.parquet"), runs)
    meta = json.loads((out / "meta.json").read_text())
    assert meta["resumed_passages"] == len(runs) and meta["spec_hash"] == campaign.load(
        more).spec_hash
    # the history is the one a run asking for it from the start saves
    fresh = campaign.run(campaign.load(more), out=tmp_path / "fresh", jobs=1, progress=False)
    name = "histories/case000000_sample000003.parquet"
    pd.testing.assert_frame_equal(pd.read_parquet(out / name), pd.read_parquet(fresh / name))
    assert campaign.state(campaign.load(more), out)[0] == "complete"
    from vbi_mc.output import results

    assert results.open_results(out).history(0, 3).shape[0] > 0


def test_results_of_the_earlier_spec_hash_are_still_this_campaigns(reference, tmp_path):
    """A directory written before histories left the hash (vbi-mc 0.1.0) is still accepted."""
    import shutil

    path, done, _ = reference
    out = tmp_path / "r"
    shutil.copytree(done, out)
    camp = campaign.load(path)
    old = camp.spec_hashes[1]
    assert old != camp.spec_hash
    for name in ("spec.json", "meta.json"):
        data = json.loads((out / name).read_text())
        data["spec_hash"] = old
        (out / name).write_text(json.dumps(data))
    assert campaign.state(camp, out)[0] == "complete"
    from vbi_mc.output import results

    assert len(results.open_results(out).runs) == 10


def test_every_column_is_the_same_whatever_the_batch_and_the_histories_saved(tmp_path):
    """The default campaign's case at 300 km/h, nine profiles, one history saved: every column
    of batches of 1, 4 and 9 bit-identical. Before the output rows were computed one by one, the
    history's extra rows changed how BLAS blocked the others (stress at C moved by 1e-14)."""
    text = (Path(campaign.__file__).parents[2] / "campaigns" / "default.toml").read_text()
    text = (text.replace("speeds_kmh = { start = 200.0, stop = 400.0, step = 50.0 }",
                         "speeds_kmh = [300.0]")
            .replace('dx_m = ["none", 0.0, 12.5, 25.0, 37.5, 50.0, 62.5, 75.0]', 'dx_m = ["none"]')
            .replace("profiles_per_case = 64", "profiles_per_case = 9")
            .replace("histories = [[0, 0], [13, 0], [20, 0]]", "histories = [[0, 4]]"))
    path = write(tmp_path, text)
    tables = [pd.read_parquet(campaign.run(campaign.load(path, batch_size=size),
                                           out=tmp_path / f"r{size}", jobs=1,
                                           progress=False) / "runs.parquet")
              for size in (9, 4, 1)]
    assert len(tables[0]) == 9
    for other in tables[1:]:
        _same(other, tables[0])


def _worker_pids(keep):
    """The pids that ran 8 tasks on two fresh loky workers, the second task of each holding
    350 MB from then on (loky's leak check replaces a worker grown by 300 MB after its first
    task); ``keep``: the tasks call `no_leak_restarts` as a campaign's tasks do."""
    from joblib.externals.loky import get_reusable_executor

    def task(hold_mb, pause_s):
        import os
        import sys
        import time

        import numpy as np

        from vbi_mc.campaign import worker

        if keep:
            worker.no_leak_restarts()
        if hold_mb:
            sys.modules["vbi_mc.campaign.worker"].held_for_test = np.ones(hold_mb * 2**17)
        time.sleep(pause_s)
        return os.getpid()

    ex = get_reusable_executor(max_workers=2, reuse=False)
    try:
        pids = []
        for hold_mb, pause_s, n in ((0, 0.3, 2), (350, 1.2, 2), (0, 0.3, 4)):
            pids += [f.result() for f in [ex.submit(task, hold_mb, pause_s) for _ in range(n)]]
        return pids
    finally:
        ex.shutdown(wait=True, kill_workers=True)


def test_campaign_workers_are_kept_when_their_memory_grows():
    pytest.importorskip("psutil")          # loky checks for leaks only with psutil
    import warnings

    with warnings.catch_warnings(record=True):
        warnings.simplefilter("always")
        plain = _worker_pids(keep=False)
    assert len(set(plain)) > 2             # the check this guards against is there
    kept = _worker_pids(keep=True)
    assert len(set(kept)) == 2
