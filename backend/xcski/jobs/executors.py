"""The executor behind the queue: a local process pool by default, a Dask cluster when configured.

Both are `concurrent.futures.Executor`s running the same plain function `run_job`; the database job
table stays the source of truth either way.
"""

from __future__ import annotations

import multiprocessing
from concurrent.futures import Executor, ProcessPoolExecutor

from xcski.settings import Settings


def make_local_pool(workers: int) -> ProcessPoolExecutor:
    # spawn, not fork: the server has threads (dispatcher, SQLAlchemy pools) that fork would copy
    # in an undefined state.
    return ProcessPoolExecutor(max_workers=max(1, workers), mp_context=multiprocessing.get_context("spawn"))


def make_executor(settings: Settings) -> Executor:
    if settings.dask_scheduler:
        from distributed import Client

        client = Client(settings.dask_scheduler, set_as_default=False, timeout="20s")
        return client.get_executor(pure=False)
    return make_local_pool(settings.workers)
