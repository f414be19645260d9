"""Where a campaign's tasks run: in this process, on joblib's loky workers, or on dask.

Every executor has one method, `Executor.map`, that takes the tasks' `run_task` arguments and
yields (index, result) as each finishes; the campaign's runner stores what comes back, so that
each backend is written once. Workers run with BLAS on one thread and watch the campaign
process (`vbi_mc.campaign.worker.watch_parent`), exiting when it dies.
"""

from __future__ import annotations

import os

from vbi_mc.campaign.worker import run_task, started, tagged

BACKENDS = ("loky", "dask")


class Executor:
    """Runs tasks; ``map(args)`` yields (index into args, result) in any order."""

    def map(self, args):
        raise NotImplementedError

    def start(self):
        """Have the workers up before the first task (the progress line's clock starts after:
        a worker's start is not the work's rate)."""

    def close(self):
        pass

    def describe(self):
        """Where the tasks ran, for meta.json (after `close` too)."""
        return {}


class Serial(Executor):
    """One after another in this process (``--jobs 1``)."""

    def map(self, args):
        for i, a in enumerate(args):
            yield i, run_task(*a)


class Loky(Executor):
    """joblib's loky workers on this machine, one BLAS thread each."""

    def __init__(self, jobs):
        self.jobs = jobs

    def map(self, args):
        from joblib import Parallel, delayed

        me = os.getpid()
        with self._config():
            yield from Parallel(return_as="generator_unordered")(
                delayed(tagged)(i, me, *a) for i, a in enumerate(args))

    def start(self):
        from joblib import Parallel, delayed

        # one short task per worker: loky keeps the same workers for the tasks that follow
        with self._config():
            Parallel()(delayed(started)(0.2) for _ in range(self.jobs))

    def _config(self):
        from joblib import parallel_config

        _start_quiet_resource_tracker()
        return parallel_config(backend="loky", n_jobs=self.jobs, inner_max_num_threads=1)


# After a SIGKILL of the campaign, loky's resource tracker (a process of its own) removes the
# memmapping folders and semaphores the campaign could not, and warns for each kind that it had
# to ("There appear to be 2 leaked folder objects"). The cleanup is its job and nothing is left
# for the user to do, so the tracker starts with that warning off; its others stay on.
QUIET_TRACKER = "ignore:resource_tracker:UserWarning:joblib.externals.loky.backend.resource_tracker"


def _start_quiet_resource_tracker():
    """Start loky's resource tracker (once per process) with its leak warning filtered."""
    from joblib.externals.loky.backend import resource_tracker

    saved = os.environ.get("PYTHONWARNINGS")
    os.environ["PYTHONWARNINGS"] = ",".join(w for w in (saved, QUIET_TRACKER) if w)
    try:
        resource_tracker.ensure_running()
    finally:
        if saved is None:
            del os.environ["PYTHONWARNINGS"]
        else:
            os.environ["PYTHONWARNINGS"] = saved


class Dask(Executor):
    """A dask.distributed scheduler (``scheduler``) or a local cluster of ``workers``."""

    def __init__(self, scheduler, workers):
        self.scheduler, self.workers = scheduler, workers
        self.client = self.cluster = None

    def _connect(self):
        from dask.distributed import Client, LocalCluster

        if self.client is None:
            if self.scheduler is None:
                self.cluster = LocalCluster(n_workers=self.workers, threads_per_worker=1,
                                            processes=True, dashboard_address=None)
                self.client = Client(self.cluster)
            else:
                self.client = Client(self.scheduler)
            # kept now: after close the client no longer knows its scheduler
            info = self.client.scheduler_info()
            self.seen = {"scheduler": self.client.scheduler.address,
                         "cluster": "local" if self.scheduler is None else "remote",
                         "dask_workers": len(info.get("workers", {}))}
        return self.client

    def describe(self):
        return dict(getattr(self, "seen", None) or {"scheduler": self.scheduler})

    def map(self, args):
        from dask.distributed import as_completed

        client = self._connect()
        me = None if self.scheduler is not None else os.getpid()  # remote workers cannot watch
        futures = [client.submit(tagged, i, me, *a, pure=False) for i, a in enumerate(args)]
        for fut in as_completed(futures):
            yield fut.result()

    def close(self):
        if self.client is not None:
            self.client.close()
        if self.cluster is not None:
            self.cluster.close()


def make(backend, jobs=1, scheduler=None, workers=None):
    """The executor of a backend ("loky" or "dask") and its settings."""
    if backend == "dask":
        return Dask(scheduler, workers or jobs or 1)
    return Serial() if jobs == 1 else Loky(jobs)
