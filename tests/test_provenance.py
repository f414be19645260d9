"""meta.json provenance (issue 25): every dependency's version, the project's commit when run
from a checkout (nothing when not), the hardware; the run's own records are checked on the
campaigns of tests/test_campaign.py (serial and dask)."""

import subprocess
from importlib import metadata
from pathlib import Path

import pytest

from vbi_mc.campaign import provenance

ROOT = Path(provenance.__file__).resolve().parents[2]


def test_versions_name_every_dependency_as_installed():
    v = provenance.versions()
    for name in ("numpy", "scipy", "pandas", "pyarrow", "joblib", "numba", "llvmlite",
                 "rainflow", "pydantic", "matplotlib", "fpdf2"):
        assert v[name] == metadata.version(name), name
    assert "dask" not in v and "vbi_mc" in v and "python" in v
    # the declared dependencies are all among them (pyproject's list, parsed here apart)
    text = (ROOT / "pyproject.toml").read_text()
    declared = text[text.index("dependencies = ["):].split("]")[0]
    for line in declared.splitlines()[1:]:
        name = line.strip().strip('",').split(">")[0].split("=")[0].split("[")[0]
        if name:
            assert name in v, name
    pytest.importorskip("dask.distributed")
    with_dask = provenance.versions("dask")
    assert with_dask["distributed"] == metadata.version("distributed")


def _git(*args):
    return subprocess.run(["git", "-C", str(ROOT), *args], capture_output=True, text=True,
                          check=False)


@pytest.mark.skipif(_git("rev-parse", "HEAD").returncode != 0, reason="not a git checkout")
def test_source_is_the_checkouts_commit_and_whether_it_is_dirty():
    src = provenance.source()
    assert src["commit"] == _git("rev-parse", "HEAD").stdout.strip()
    dirty = bool(_git("status", "--porcelain", "--untracked-files=no").stdout.strip())
    assert src["dirty"] is dirty and Path(src["root"]) == ROOT


def test_no_checkout_and_no_git_give_nothing_not_an_error(tmp_path, monkeypatch):
    # an installed package: no pyproject.toml of vbi-mc above it
    monkeypatch.setattr(provenance, "__file__", str(tmp_path / "site" / "vbi_mc" / "x" / "p.py"))
    assert provenance.source() is None
    # a vbi-mc tree that is not a git repository (an unpacked sdist)
    (tmp_path / "site").mkdir()
    (tmp_path / "site" / "pyproject.toml").write_text('[project]\nname = "vbi-mc"\n')
    assert provenance.source() is None
    # git missing from the PATH
    monkeypatch.setattr(provenance, "__file__", str(ROOT / "vbi_mc" / "campaign" / "p.py"))
    monkeypatch.setenv("PATH", str(tmp_path))
    assert provenance.source() is None


def test_hardware_says_what_ran_it():
    hw = provenance.hardware()
    assert hw["cores"] >= 1 and hw["cpu"] and hw["os"]
    assert hw["memory_gib"] is None or hw["memory_gib"] > 0.1
