"""What produced a results directory beyond the campaign file: the versions of every
dependency, the project's commit, the backend and the hardware (``meta.json``).

Versions are read from the installed distributions' metadata (`importlib.metadata`), so a
package that is imported under another name (fpdf2 as ``fpdf``) is still found; the list is
the project's declared dependencies plus llvmlite (numba's compiler, which decides the compiled
step) and, for a dask run, dask and distributed. The commit is read only when the package is
imported from a git checkout of this project (its top level holds ``pyproject.toml`` naming
vbi-mc): an installed wheel records nothing there rather than some unrelated repository's.
"""

from __future__ import annotations

import os
import platform
import subprocess
from importlib import metadata
from pathlib import Path

DEPENDENCIES = ("numpy", "scipy", "pandas", "pyarrow", "joblib", "threadpoolctl", "numba",
                "llvmlite", "rainflow", "pydantic", "matplotlib", "fpdf2")
DASK = ("dask", "distributed")


def versions(backend="loky"):
    """Distribution name → version of vbi-mc, Python and every dependency the run used."""
    from vbi_mc import __version__

    names = DEPENDENCIES + (DASK if backend == "dask" else ())
    out = {"vbi_mc": __version__, "python": platform.python_version()}
    for name in names:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def _git(root, *args):
    done = subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True,
                          timeout=10, check=False)
    return done.stdout.strip() if done.returncode == 0 else None


def source():
    """{"commit", "dirty", "root"} when vbi_mc is imported from its own git checkout, else None.

    ``dirty``: tracked files differ from the commit (untracked files are not counted: results
    depend on what is imported, and a stray notes file is not).
    """
    root = Path(__file__).resolve().parents[2]
    project = root / "pyproject.toml"
    try:
        if not project.is_file() or 'name = "vbi-mc"' not in project.read_text("utf-8"):
            return None
        top = _git(root, "rev-parse", "--show-toplevel")
        if top is None or Path(top).resolve() != root:
            return None
        commit = _git(root, "rev-parse", "HEAD")
        status = _git(root, "status", "--porcelain", "--untracked-files=no")
    except (OSError, subprocess.SubprocessError):   # no git on the PATH, or it hung
        return None
    if commit is None:
        return None
    return {"commit": commit, "dirty": bool(status), "root": str(root)}


def _cpu_model():
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _memory_bytes():
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):    # not on every platform
        return None


def hardware():
    """The machine that ran the campaign process: CPU model, cores, memory, OS."""
    memory = _memory_bytes()
    return {"cpu": _cpu_model(), "machine": platform.machine(), "cores": os.cpu_count(),
            "memory_gib": None if memory is None else round(memory / 2**30, 1),
            "os": platform.platform(), "host": platform.node()}
