"""Moves queued jobs from the database to the executor, and notices workers that died.

Runs as a thread in the server. At start-up every job left `running` by a dead dispatcher of this
host, or with a silent heartbeat, is re-queued (at most MAX_ATTEMPTS attempts in all). A process-pool
worker killed mid-job breaks the whole pool (BrokenProcessPool): the pool is rebuilt and its jobs go
back to the queue.
"""

from __future__ import annotations

import fcntl
import logging
import os
import threading
import time
from collections.abc import Callable
from concurrent.futures import Executor, Future
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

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
        unavailable_backoff_s: tuple[float, float] = (1.0, 10.0),
    ) -> None:
        self.settings = settings
        self.factory = executor_factory
        self.executor: Executor = executor_factory()
        self.slots = slots or max(1, settings.workers)
        self.poll_s = poll_s
        # While the executor cannot take jobs, claims pause: first for backoff[0] s, doubling up to
        # backoff[1] s, so an unreachable scheduler costs a connection attempt now and then, not
        # one per poll, and the queued jobs keep their attempts.
        self.backoff_s = unavailable_backoff_s
        self._backoff = unavailable_backoff_s[0]
        self._paused_until = 0.0
        self.worker = queue.worker_name()
        self.running: dict[int, Future[str]] = {}
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="xcski-dispatcher", daemon=True)

    def start(self) -> None:
        with get_sessionmaker(self.settings.database_url)() as db:
            requeued = queue.requeue_orphaned(db)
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
                        queue.requeue_stale(db)
            except Exception:  # noqa: BLE001 - the dispatcher must outlive any one bad job or DB hiccup
                log.exception("dispatcher loop error")
            self._wake.wait(self.poll_s)
            self._wake.clear()

    def _fill(self) -> None:
        url, data_dir = self.settings.database_url, str(self.settings.data_dir)
        if time.monotonic() < self._paused_until:
            return
        while len(self.running) < self.slots and not self._stop.is_set():
            with get_sessionmaker(url)() as db:
                claimed = queue.claim_next(db, self.worker)
            if claimed is None:
                return
            job_id, run = claimed
            try:
                self.running[job_id] = self.executor.submit(run_job, job_id, url, data_dir, run)
            except (BrokenProcessPool, RuntimeError) as exc:
                # Nothing ran: the job goes back to the queue as it was, and claiming pauses.
                with get_sessionmaker(url)() as db:
                    queue.unclaim(db, job_id, self.worker, f"the job executor is unavailable ({exc})")
                log.warning("job executor unavailable, next try in %.0f s: %s", self._backoff, exc)
                self._paused_until = time.monotonic() + self._backoff
                self._backoff = min(2 * self._backoff, self.backoff_s[1])
                self._rebuild(f"executor unavailable: {exc}")
                return
            self._backoff = self.backoff_s[0]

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
        if self._stop.is_set():
            # Shutting down (a SIGTERM to the process group also killed the pool): a new pool would
            # spawn workers that outlive the server.
            return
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


class SingleDispatcher:
    """Runs the :class:`Dispatcher` in exactly one process per data folder.

    With several web server processes (``XCSKI_WEB_WORKERS``) each one starts this; the process that
    holds an exclusive ``flock`` on ``<data dir>/dispatcher.lock`` dispatches, the others retry the
    lock every ``retry_s``. Two dispatchers would both re-queue "stale" running jobs at start-up and
    each fill its own pool (twice the configured workers). The kernel drops the lock when its holder
    dies, however it dies, so another process takes over; its start-up re-queues the jobs the dead
    one was running (a run that outlives its parent cannot write: see runner, run ownership).
    Processes spawned by the pool do not inherit the lock (spawn closes inherited descriptors).
    """

    def __init__(
        self,
        settings: Settings,
        executor_factory: Callable[[], Executor],
        retry_s: float = 1.0,
    ) -> None:
        self.settings = settings
        self.factory = executor_factory
        self.retry_s = retry_s
        self.dispatcher: Dispatcher | None = None
        self._fd: int | None = None
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None

    @property
    def lock_path(self) -> Path:
        return self.settings.data_dir / "dispatcher.lock"

    def _try_acquire(self) -> bool:
        fd = os.open(self.lock_path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            return False
        os.ftruncate(fd, 0)
        os.write(fd, f"{queue.worker_name()}\n".encode())  # who dispatches, for a curious admin
        self._fd = fd
        return True

    def _take_over(self) -> bool:
        with self._lock:
            if self.dispatcher is not None:
                return True
            if self._stop.is_set() or not self._try_acquire():
                return False
            try:
                dispatcher = Dispatcher(self.settings, self.factory)
                dispatcher.start()
            except BaseException:
                assert self._fd is not None
                os.close(self._fd)  # let another process (or the next retry) have it
                self._fd = None
                raise
            self.dispatcher = dispatcher
            log.info("this process (%s) dispatches jobs", queue.worker_name())
            return True

    def _retry(self) -> None:
        while not self._stop.wait(self.retry_s):
            try:
                if self._take_over():
                    return
            except Exception:  # noqa: BLE001 - keep trying; the lock holder may be starting up
                log.exception("taking over the job dispatcher")

    def start(self) -> None:
        if not self._take_over():
            self._thread = threading.Thread(target=self._retry, name="xcski-dispatcher-lease", daemon=True)
            self._thread.start()

    @property
    def active(self) -> bool:
        return self.dispatcher is not None

    def wake(self) -> None:
        if self.dispatcher is not None:
            self.dispatcher.wake()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)
        with self._lock:
            if self.dispatcher is not None:
                self.dispatcher.stop()
                self.dispatcher = None
            if self._fd is not None:
                os.close(self._fd)  # releases the lock
                self._fd = None
