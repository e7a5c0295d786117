"""Executors for parallel work: in process, local processes that survive a dead worker, or Dask.

Training, flyability sampling, the evaluation and the campaigns all hand their tasks to a
``concurrent.futures`` executor from :func:`make_executor`, so the same code serves one
process, a laptop's cores and a Dask cluster.
"""

from __future__ import annotations

import contextlib
from concurrent.futures import Executor, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool

from drake_ca.core.errors import check_range


class RespawningProcessPool(Executor):
    """A local process pool that replaces itself when a worker process dies.

    A dead worker breaks a ``ProcessPoolExecutor`` for good: every pending future fails with
    ``BrokenProcessPool``. The run loop resubmits failed chunks; this pool then starts a
    fresh set of processes, so the work is retried and nothing is lost.
    """

    def __init__(self, max_workers: int):
        self._max_workers = int(max_workers)
        self._pool = ProcessPoolExecutor(max_workers=self._max_workers)
        self.respawns = 0

    def submit(self, fn, /, *args, **kwargs):
        try:
            return self._pool.submit(fn, *args, **kwargs)
        except BrokenProcessPool:
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = ProcessPoolExecutor(max_workers=self._max_workers)
            self.respawns += 1
            return self._pool.submit(fn, *args, **kwargs)

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        self._pool.shutdown(wait=wait, cancel_futures=cancel_futures)


@contextlib.contextmanager
def make_executor(*, workers: int = 1, dask_local: int | None = None, dask_scheduler: str | None = None):
    """A ``concurrent.futures`` executor: None (in process), local processes, or Dask."""
    if dask_local is not None or dask_scheduler is not None:
        from distributed import Client, LocalCluster

        if dask_scheduler is not None:
            client = Client(dask_scheduler)
            cluster = None
        else:
            check_range("dask_local", dask_local, 1, 1024)
            cluster = LocalCluster(n_workers=int(dask_local), threads_per_worker=1, processes=True, dashboard_address=None)
            client = Client(cluster)
        try:
            yield client.get_executor()
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
        return
    check_range("workers", workers, 1, 1024)
    if workers == 1:
        yield None
        return
    with RespawningProcessPool(int(workers)) as pool:
        yield pool
