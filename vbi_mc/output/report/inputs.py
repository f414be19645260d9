"""Report section: inputs and provenance.
"""

from __future__ import annotations

import pandas as pd

from vbi_mc import __version__
from vbi_mc.output.render import Table
from vbi_mc.output.report.data import mass_per_length


def inputs(data):
    """The provenance table and the bridge's modes and frequencies per bridge design case."""
    return [provenance(data), frequencies(data)]


def frequencies(data):
    """Per bridge design case (every mass bound, ...): mass per length and first frequencies."""
    rows = []
    for label, _, bridge in data.bridge_cases:
        f = bridge.frequencies(3)
        rows.append({"bridge case": label or "the campaign's bridge",
                     "mass per length (t/m)": mass_per_length(bridge) / 1e3,
                     **{f"f{i + 1} (Hz)": float(v) for i, v in enumerate(f)}})
    return Table("frequencies", "The first natural frequencies of the bridge in every bridge "
                 "design case (each mass bound of EN 1991-2 §6.4.6.3.2 is its own case).",
                 pd.DataFrame(rows))


def _modes(meta):
    """What the run kept of the bridge's modes (meta.json ``modes``)."""
    modes = meta.get("modes")
    if not modes:
        return [("bridge modes kept", "not recorded by the run that wrote these results")]
    kept = modes.get("kept", "–")
    if modes.get("n_all"):
        kept = f"{kept} (of {modes['n_all']} modes)"
    return [("bridge modes kept", f"{kept}; setting {modes.get('setting', '–')}")]


def _filter(data):
    """The deck-acceleration filter the run applied (meta.json), else the one of the bridge."""
    applied = (data.meta.get("modes") or {}).get("deck_filter")
    f = applied or data.deck_filter
    where = ("as applied by the run" if applied else
             "of the first case's bridge; the run did not record it")
    return [("deck-acceleration filter", f"{f['filter']}: gain {f['gain_at_f_max']:.4f} at "
             f"f_max = {f['f_max_hz']:.4g} Hz ({f['rule']}), {f['gain_at_2_f_max']:.3f} at "
             f"2 f_max ({where})")]


def provenance(data):
    m, c = data.meta, data.camp
    f = data.bridge.frequencies(3)
    rows = [
        ("campaign", c.name), ("description", c.description or "–"),
        ("results", str(data.dir)), ("passages", m["n_passages"]), ("cases", m["n_cases"]),
        ("models", ", ".join(c.models)), ("dt (s)", c.dt), ("design", c.design),
        ("seed", c.seed), ("spec hash (SHA-256)", m["spec_hash"]),
        ("bridge", f"{data.bridge!r}"),
        ("first frequencies (Hz)", ", ".join(f"{v:.3f}" for v in f)
         + (" (the first bridge case; every case below)" if len(data.bridge_cases) > 1
            else "")),
        ("train" if len(c.labels) == 1 else "trains",
         f"{data.train!r}" if len(c.labels) == 1 else ", ".join(c.labels)),
        ("second train", "yes, opposite direction" if c.second else "no"),
        ("track", "smooth" if c.smooth else f"{c.track.psd} {c.track.params or ''}, "
         f"wavelengths {c.track.wavelengths_m[0]:g}-{c.track.wavelengths_m[1]:g} m, "
         f"{c.track.n_terms} terms"),
        *_modes(m), *_filter(data),
        *_time_step(m.get("time_step")),
        ("wall time of the run that produced the table (s)", m.get("wall_s")),
        ("passages resumed from an earlier run", m.get("resumed_passages", 0)),
        ("versions", ", ".join(f"{k} {v}" for k, v in m.get("versions", {}).items())),
        *_where(m),
        ("report by", f"vbi_mc {__version__}"),
    ]
    rows += [("default applied", note) for note in c.notes]
    return Table("provenance", "Inputs and provenance.",
                 pd.DataFrame(rows, columns=["item", "value"]))


def _where(meta):
    """The commit, the backend and the machine of the run (meta.json; older runs: absent)."""
    src, hw = meta.get("source"), meta.get("hardware")
    rows = [("source", "not a git checkout of vbi-mc (an installed package)" if not src else
             f"commit {src['commit'][:12]}" + (" with uncommitted changes" if src["dirty"]
                                                else ""))] if "source" in meta else []
    if "backend" in meta:
        where = meta.get("scheduler")
        rows.append(("backend", f"{meta['backend']}, jobs {meta.get('jobs')}"
                     + (f", scheduler {where} ({meta.get('cluster', '?')}, "
                        f"{meta.get('dask_workers', '?')} workers)" if where else "")))
    if hw:
        rows.append(("hardware", f"{hw['cpu']}, {hw['cores']} cores, {hw['memory_gib']} GiB, "
                     f"{hw['os']}"))
    return rows


def _time_step(rule):
    """The ballasted track's time-step rule and whether the run met it (`meta.json`)."""
    if not rule:
        return []
    res = ", ".join(f"{f:.0f}" for f in rule["resonances_hz"]) or "none"
    verdict = ("met" if rule["resolved"] else "NOT MET: the contact outputs may differ from a "
               "converged solution by more than 1 %")
    return [("time step on the ballasted track", f"{rule['dt_used_s']:g} s "
             f"({'given' if rule['given'] else 'chosen by the rule'}); the rule gives "
             f"{rule['dt_s']:g} s ({rule['rule']}; sleeper passing "
             f"{rule['sleeper_passing_hz']:.0f} Hz, wheel-track resonances {res} Hz; "
             f"{rule['governs']} governs): {verdict}")]
