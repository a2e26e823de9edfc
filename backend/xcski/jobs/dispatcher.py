"""Moves queued jobs from the database to the executor, and notices workers that died.

Runs as a thread in the server. At start-up every job left `running` by a dead process is re-queued
(at most MAX_ATTEMPTS attempts in all). A process-pool worker killed mid-job breaks the whole pool
(BrokenProcessPool): the pool is rebuilt and its jobs go back to the queue.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from concurrent.futures import Executor, Future
from concurrent.futures.process import BrokenProcessPool

from xcski.jobs import queue
from xcski.jobs.runner import run_job
from xcski.settings import Settings
from xcski.store.db import get_sessionmaker

log = logging.getLogger("xcski.jobs")


class Dispatcher:
    def __init__(
        self,
        settings: Settings,
        executor_factory: Callable[[], Executor],
        slots: int | None = None,
        poll_s: float = 0.2,
    ) -> None:
        self.settings = settings
        self.factory = executor_factory
        self.executor: Executor = executor_factory()
        self.slots = slots or max(1, settings.workers)
        self.poll_s = poll_s
        self.worker = queue.worker_name()
        self.running: dict[int, Future[str]] = {}
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="xcski-dispatcher", daemon=True)

    def start(self) -> None:
        with get_sessionmaker(self.settings.database_url)() as db:
            requeued = queue.requeue_stale(db)
        if requeued:
            log.info("re-queued jobs left running by a previous process: %s", requeued)
        self._thread.start()

    def wake(self) -> None:
        self._wake.set()

    def stop(self) -> None:
        self._stop.set()
        self._wake.set()
        self._thread.join(timeout=10)
        self.executor.shutdown(wait=False, cancel_futures=True)

    def _loop(self) -> None:
        ticks = 0
        while not self._stop.is_set():
            try:
                self._reap()
                self._fill()
                ticks += 1
                if ticks % 100 == 0:  # every ~20 s: jobs whose heartbeat went silent (a Dask worker died)
                    with get_sessionmaker(self.settings.database_url)() as db:
                        queue.requeue_stale(db, older_than_s=queue.STALE_HEARTBEAT_S)
            except Exception:  # noqa: BLE001 - the dispatcher must outlive any one bad job or DB hiccup
                log.exception("dispatcher loop error")
            self._wake.wait(self.poll_s)
            self._wake.clear()

    def _fill(self) -> None:
        url, data_dir = self.settings.database_url, str(self.settings.data_dir)
        while len(self.running) < self.slots and not self._stop.is_set():
            with get_sessionmaker(url)() as db:
                job_id = queue.claim_next(db, self.worker)
            if job_id is None:
                return
            try:
                self.running[job_id] = self.executor.submit(run_job, job_id, url, data_dir)
            except (BrokenProcessPool, RuntimeError) as exc:
                self._rebuild(f"executor unavailable: {exc}")
                with get_sessionmaker(url)() as db:
                    queue.requeue_or_fail(db, job_id, "the worker pool restarted")
                return

    def _reap(self) -> None:
        broken = False
        for job_id, future in list(self.running.items()):
            if not future.done():
                continue
            del self.running[job_id]
            exc = future.exception()
            if exc is None:
                continue
            # The worker died (killed, out of memory) or the cluster lost it: back to the queue.
            reason = "the worker process stopped" if isinstance(exc, BrokenProcessPool) else repr(exc)
            log.warning("job %s: %s", job_id, reason)
            with get_sessionmaker(self.settings.database_url)() as db:
                queue.requeue_or_fail(db, job_id, reason)
            broken = broken or isinstance(exc, BrokenProcessPool)
        if broken:
            self._rebuild("a worker process died")

    def _rebuild(self, reason: str) -> None:
        log.warning("rebuilding the job executor: %s", reason)
        for job_id, future in list(self.running.items()):
            future.cancel()
            del self.running[job_id]
            with get_sessionmaker(self.settings.database_url)() as db:
                queue.requeue_or_fail(db, job_id, reason)
        try:
            self.executor.shutdown(wait=False, cancel_futures=True)
        except Exception:  # noqa: BLE001
            log.exception("shutting down the broken executor")
        self.executor = self.factory()
