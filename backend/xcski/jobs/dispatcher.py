"""Moves queued jobs from the database to the executor, and notices workers that died.

Runs as a thread in the server. A process-pool worker killed mid-job breaks the whole pool
(BrokenProcessPool): the pool is rebuilt and its jobs go back to the queue, each counting one attempt
(at most MAX_ATTEMPTS in all). At start-up every job left `running` by a dead dispatcher of this host,
or with a silent heartbeat, is re-queued the same way.

A server that is told to stop (SIGTERM, Ctrl-C) is no fault of its jobs: as soon as the signal arrives
(``StopFlag``, set by commands.server) the dispatcher stops claiming, gives its running jobs back to
the queue without counting an attempt (queue.requeue_interrupted, stage "re-queued: the server was
stopped") and then ends their runs; a run still going somewhere cannot write once the job is claimed
again (runner, run ownership). So whatever is still `running` at the next start was left by a crash.
"""

from __future__ import annotations

import fcntl
import logging
import os
import socket
import threading
import time
from collections.abc import Callable
from concurrent.futures import Executor, Future
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

from xcski.jobs import queue
from xcski.jobs.executors import end_executor
from xcski.jobs.runner import run_job
from xcski.settings import Settings
from xcski.store.db import get_sessionmaker

log = logging.getLogger("xcski.jobs")

STOP_REASON = "the server was stopped"


class StopFlag:
    """Set once when the server is told to stop; read by the dispatcher and the event streams.

    It is set from uvicorn's signal handler (commands.server), hence a plain attribute rather than a
    threading.Event: Event.set takes a lock, and a second Ctrl-C arriving inside that set() would run
    the handler again in the same thread, which would then wait for that lock forever.
    """

    def __init__(self) -> None:
        self._set = False

    def set(self) -> None:
        self._set = True

    def is_set(self) -> bool:
        return self._set


class Dispatcher:
    def __init__(
        self,
        settings: Settings,
        executor_factory: Callable[[], Executor],
        slots: int | None = None,
        poll_s: float = 0.2,
        unavailable_backoff_s: tuple[float, float] = (1.0, 10.0),
        stopping: StopFlag | None = None,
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
        # The server's stop signal (set by commands.server); without a server, only stop() stops.
        self.stopping = stopping if stopping is not None else StopFlag()
        # Held by each round of the loop and by the wind-down, so the wind-down sees every claim the
        # loop made and the loop claims nothing after it.
        self._lock = threading.Lock()
        self._wound_down = False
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
        """Stop dispatching: the running jobs go back to the queue uncounted, their runs end."""
        self._stop.set()
        self._wake.set()
        if self._thread.is_alive():
            self._thread.join(timeout=10)
        self._wind_down()

    def _stopping(self) -> bool:
        return self._stop.is_set() or self.stopping.is_set()

    def _loop(self) -> None:
        ticks = 0
        while not self._stop.is_set():
            if self.stopping.is_set():
                # At once, not when the app's shutdown calls stop(): uvicorn first drains its
                # connections (an upload in flight, a slow client), and a supervisor that loses
                # patience SIGKILLs the server, which would leave the jobs to count as crashed.
                self._wind_down()
                return
            try:
                with self._lock:
                    if self._wound_down:
                        return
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
        while len(self.running) < self.slots and not self._stopping():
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
            broken = broken or isinstance(exc, BrokenProcessPool)
            if self._stopping():
                # Told to stop: a worker that was still starting (or, without sigwaitinfo, any
                # worker) may have died of the same Ctrl-C or SIGTERM as the server. No blame.
                with get_sessionmaker(self.settings.database_url)() as db:
                    queue.requeue_interrupted(db, job_id, self.worker, STOP_REASON)
                continue
            # The worker died (killed, out of memory) or the cluster lost it: back to the queue.
            reason = "the worker process stopped" if isinstance(exc, BrokenProcessPool) else repr(exc)
            log.warning("job %s: %s", job_id, reason)
            with get_sessionmaker(self.settings.database_url)() as db:
                queue.requeue_or_fail(db, job_id, reason)
        if broken:
            self._rebuild("a worker process died")

    def _rebuild(self, reason: str) -> None:
        if self._stopping():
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

    def _wind_down(self) -> None:
        """Give this dispatcher's running jobs back to the queue without counting an attempt, then
        end their runs (first the database, so no run ends while its job still looks running)."""
        with self._lock:
            if self._wound_down:
                return
            self._wound_down = True
            running, self.running = self.running, {}
            given_back = []
            for job_id, future in running.items():
                if future.done() and not future.cancelled() and future.exception() is None:
                    continue  # the run wrote its own end (succeeded, failed, cancelled, superseded)
                try:
                    with get_sessionmaker(self.settings.database_url)() as db:
                        status = queue.requeue_interrupted(db, job_id, self.worker, STOP_REASON)
                except Exception:  # noqa: BLE001 - the others still go back; this one counts at the next start
                    log.exception("job %s: giving it back at the server's stop", job_id)
                    continue
                if status == "queued":
                    given_back.append(job_id)
            try:
                end_executor(self.executor)
            except Exception:  # noqa: BLE001 - the server is stopping either way
                log.exception("ending the job executor")
        if given_back:
            log.info("%s: re-queued jobs %s without counting an attempt", STOP_REASON, given_back)


class SingleDispatcher:
    """Runs the :class:`Dispatcher` in exactly one process per data folder.

    With several web server processes (``XCSKI_WEB_WORKERS``) each one starts this; the process that
    holds an exclusive ``flock`` on ``<data dir>/dispatcher.lock`` dispatches, the others retry the
    lock every ``retry_s``. Two dispatchers would both re-queue "stale" running jobs at start-up and
    each fill its own pool (twice the configured workers). The kernel drops the lock when its holder
    dies, however it dies, so another process takes over; its start-up re-queues the jobs the dead
    one was running (a run that outlives its parent cannot write: see runner, run ownership).
    Processes spawned by the pool do not inherit the lock (spawn closes inherited descriptors).

    A job submitted to another web process wakes the holder through a datagram to the loopback port it
    names in ``<data dir>/dispatcher.wake`` (the content only asks for a poll of the queue): without
    it that job waited for the holder's next poll, up to ``Dispatcher.poll_s``.
    """

    def __init__(
        self,
        settings: Settings,
        executor_factory: Callable[[], Executor],
        retry_s: float = 1.0,
        stopping: StopFlag | None = None,
    ) -> None:
        self.settings = settings
        self.factory = executor_factory
        self.retry_s = retry_s
        self.stopping = stopping if stopping is not None else StopFlag()
        self.dispatcher: Dispatcher | None = None
        self._fd: int | None = None
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self._wake_socket: socket.socket | None = None

    @property
    def lock_path(self) -> Path:
        return self.settings.data_dir / "dispatcher.lock"

    @property
    def wake_path(self) -> Path:
        return self.settings.data_dir / "dispatcher.wake"

    def _listen_for_wakes(self, dispatcher: Dispatcher) -> None:
        """Holder: turn other processes' wake datagrams into wakes of this process's dispatcher."""
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.bind(("127.0.0.1", 0))
        sock.settimeout(1.0)  # to notice stop()
        self._wake_socket = sock
        tmp = self.wake_path.with_suffix(".part")
        tmp.write_text(str(sock.getsockname()[1]))
        os.replace(tmp, self.wake_path)

        def listen() -> None:
            with sock:
                while not self._stop.is_set():
                    try:
                        sock.recv(16)
                    except TimeoutError:
                        continue
                    except OSError:
                        return
                    dispatcher.wake()

        threading.Thread(target=listen, name="xcski-dispatcher-wake", daemon=True).start()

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
            # A stopping server takes no lock: the holder, stopping too, has just given its jobs
            # back, and a new dispatcher here would claim them only to give them back again.
            if self._stop.is_set() or self.stopping.is_set() or not self._try_acquire():
                return False
            try:
                dispatcher = Dispatcher(self.settings, self.factory, stopping=self.stopping)
                dispatcher.start()
            except BaseException:
                assert self._fd is not None
                os.close(self._fd)  # let another process (or the next retry) have it
                self._fd = None
                raise
            self.dispatcher = dispatcher
            try:
                self._listen_for_wakes(dispatcher)
            except OSError:  # no loopback socket: the others' jobs wait for the next poll
                log.exception("listening for wakes from the other web processes")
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
            return
        try:  # another process dispatches: ask it to poll now
            port = int(self.wake_path.read_text())
            with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
                sock.sendto(b"wake", ("127.0.0.1", port))
        except (OSError, ValueError):
            pass  # no holder yet (or it is starting): its first poll finds the job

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
