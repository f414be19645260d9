"""What a worker does with a task: solve a case's batch of passages and reduce it to rows.

A task is a list of (case, samples, saved samples) items; `run_task` solves each item in one
batched integration (BLAS on one thread: the workers are the parallelism), the one-passage
items of a force model over one bridge all in one batch (`BATCHES`: moving forces mode by mode,
quasi-static loads on influence lines, a column per passage, one table for all), and returns
the passages' rows of the runs table and the time histories asked for. The campaign is rebuilt from
its text in the worker (cached), so a task carries no large object. `watch_parent` makes a
worker exit when the campaign process has died, even by SIGKILL.
"""

from __future__ import annotations

import os
import threading
import time
from functools import lru_cache

import numpy as np
import pandas as pd

from vbi_mc.assess import columns as colname
from vbi_mc.assess import extract
from vbi_mc.campaign.loader import loads
from vbi_mc.excitation import track
from vbi_mc.solve import simulate
from vbi_mc.solve.integrators.exact_modal import moving_force_batch
from vbi_mc.solve.integrators.quasi_static import static_batch

# the force models whose passages over one bridge a worker solves in one call
BATCHES = {"moving_force": moving_force_batch, "static": static_batch}


def run_task(path, text, batch_size, items):
    """Solve the items of one task and reduce them to rows; runs in a worker.

    ``items`` is a list of (case, samples, saved) with ``saved`` the samples whose histories
    are kept (and, for subset simulation, the standard-normal points of the samples). Returns
    [(rows, histories)] in the same order; the force-model passages of one bridge are solved
    together (`sweeps`, `solve_sweep`), their rows coming all with the first of them (None for
    the others): what a task returns is read as the concatenation of its rows.
    """
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1):
        camp = cached_campaign(path, text, batch_size)
        out = [None] * len(items)
        for group in sweeps(camp, items):
            for i, result in zip(group, solve_sweep(camp, [items[i] for i in group]),
                                 strict=True):
                out[i] = result
        for i, item in enumerate(items):
            if out[i] is None:
                out[i] = solve(camp, *item)
        return out


def sweeps(camp, items):
    """Indices of the items solved together by `solve_sweep`: the one-sample cases of the force
    models (moving forces, solved mode by mode, and quasi-static loads) of each bridge."""
    groups = {}
    for i, item in enumerate(items):
        case, samples = item[0], item[1]
        if case["model"] in BATCHES and len(samples) == 1 and len(item) < 4:
            bridge = camp.bridge_of(case)
            groups.setdefault((id(bridge), case["model"]), (bridge, []))[1].append(i)
    return [members for _, members in groups.values()]


def solve(camp, case, samples, saved, normals=None):
    """The rows (one per sample) and saved histories of one case's batch of samples."""
    model = case["model"]
    cid = int(case["case_id"])
    bridge, passages = camp.build(case)
    if normals is not None:
        normals = {int(k.removeprefix("track")): u
                   for k, u in camp.normal_layout(passages).split(normals).items()}
    profs = camp.profiles(bridge, passages, cid, samples, model, normals)
    store = extract.channels_needed(bridge, camp.points, camp.details,
                                    histories_at=camp.points if saved else ())
    res = simulate(bridge, passages, model=model, dt=camp.dt, profiles=profs,
                   approach_length=camp.track.approach_m if profs is not None else None,
                   record=store, modes=camp.modes, **track_arguments(camp.track))
    table = _table(camp, res).iloc[:len(samples)]
    rows = _rows(camp, case, samples, table, profs)
    return rows, _histories(camp, cid, samples, saved, res)


def solve_sweep(camp, items):
    """`solve` of one-sample items of one force model and one bridge, in one batch (`BATCHES`,
    a column per item): the rows of all of them come with the first item (the others' are
    None), the histories with each."""
    built = [camp.build(item[0]) for item in items]
    bridge = built[0][0]
    saved = any(item[2] for item in items)
    store = extract.channels_needed(bridge, camp.points, camp.details,
                                    histories_at=camp.points if saved else ())
    model = items[0][0]["model"]
    kw = {"modes": camp.modes} if model == "moving_force" else {}
    res = BATCHES[model](bridge, [passages for _, passages in built], store, dt=camp.dt, **kw)
    rows = _inputs(camp, [(case, samples) for case, samples, _ in items])
    rows = pd.concat([rows, _table(camp, res)], axis=1)
    return [(rows if j == 0 else None,
             _histories(camp, int(case["case_id"]), samples, kept, res.column(j)) if kept
             else {})
            for j, (case, samples, kept) in enumerate(items)]


def _table(camp, res):
    return extract.passage_table(res, camp.points, camp.details, camp.checks, camp.residue,
                                 camp.partial_factors, camp.design_twist)


def _rows(camp, case, samples, table, profs):
    """The runs-table rows of a case's samples: their inputs beside their peak quantities."""
    inputs = _inputs(camp, [(case, samples)])
    if profs is not None:
        for tr, prof in sorted(profs.items()):
            inputs[colname.track_sigma(tr)] = track.quality_index(prof)[:len(samples)]
    return pd.concat([inputs, table.reset_index(drop=True)], axis=1)


def _inputs(camp, cases):
    """The inputs columns of the rows of (case, samples) pairs: case id, sample, its id and
    seed, then the case's design values (text as text, numbers as floats)."""
    cols = {"case_id": [], "sample": [], "sample_id": [], "seed": []}
    for case, samples in cases:
        cid = int(case["case_id"])
        cols["case_id"] += [cid] * len(samples)
        cols["sample"] += list(samples)
        cols["sample_id"] += [cid * camp.profiles_per_case + s for s in samples]
        cols["seed"] += [f"{camp.seed}:{cid}:{s}" for s in samples]
        for k, v in case.items():
            if k != "case_id":
                cols.setdefault(k, []).extend([v if isinstance(v, str) else float(v)]
                                              * len(samples))
    return pd.DataFrame(cols)


def _histories(camp, cid, samples, saved, res):
    """The saved samples' histories at the campaign's points, each a DataFrame against t_s."""
    histories = {}
    for smp in saved:
        j = samples.index(smp)
        frame = pd.DataFrame({"t_s": res.t})
        for name, hist in colname.history_channels(res, camp.points).items():
            frame[name] = np.asarray(hist)[:, j] if np.ndim(hist) == 2 else hist
        histories[(cid, smp)] = frame
    return histories


def track_arguments(track_table):
    """simulate's track and contact of a campaign's [track] (nothing for the rigid track)."""
    if track_table.model == "rigid":
        return {}
    return {"track": track_table.structure_parameters(),
            "contact": track_table.contact_arguments()}


@lru_cache(maxsize=4)
def cached_campaign(path, text, batch_size):
    return loads(text, path, batch_size=batch_size)


_WATCHED = []


def watch_parent(pid, poll_s=0.5):
    """In a worker process: exit as soon as the campaign process ``pid`` has died.

    A campaign killed with SIGKILL cannot stop its workers; they would otherwise run on
    (holding memory and a core) until their queue times out. Each worker polls the campaign
    process and exits without cleaning up when it is gone: its work is not wanted any more.
    """
    if pid is None or _WATCHED or pid == os.getpid():
        return
    _WATCHED.append(pid)

    def watch():
        while True:
            time.sleep(poll_s)
            try:
                os.kill(pid, 0)
            except ProcessLookupError:
                os._exit(1)
            except PermissionError:      # the pid was reused by another user's process
                os._exit(1)

    threading.Thread(target=watch, name="vbi-mc campaign watch", daemon=True).start()


def no_leak_restarts():
    """In a loky worker: keep the worker however much its memory has grown since its first task.

    loky takes a worker whose memory has grown by 300 MB after its first task for a leaking one
    and replaces it, with the warning "A worker stopped while some jobs were given to the
    executor". A campaign's worker grows past that by design: its first task is `started`'s
    pause (loky measures the worker after it and checks only after later tasks, which all come
    through `tagged`), and the solves that follow load the compiled step and keep their last
    cases' coupling matrices (`vbi_mc.solve.case_cache`). Each replacement threw those away,
    started a new process and told the user of a leak there is not. What a worker holds is
    bounded instead by the campaign's own count (`vbi_mc.campaign.memory`, checked when the
    file is loaded).
    """
    try:
        from joblib.externals.loky import process_executor
    except ImportError:
        return
    # read by the worker's loop after every task; a loky without it has no such check
    if hasattr(process_executor, "_MAX_MEMORY_LEAK_SIZE"):
        process_executor._MAX_MEMORY_LEAK_SIZE = float("inf")


def started(pause_s):
    """A worker is up, with this module imported (a pause, so that each worker takes one)."""
    time.sleep(pause_s)
    return os.getpid()


def tagged(i, campaign_pid, *args):
    """`run_task` in a worker watching the campaign process: (i, its result)."""
    no_leak_restarts()
    watch_parent(campaign_pid)
    return i, run_task(*args)
