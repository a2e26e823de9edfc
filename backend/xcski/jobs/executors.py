"""The executor behind the queue: a local process pool by default, a Dask cluster when configured.

Both are `concurrent.futures.Executor`s running the same plain function `run_job`; the database job
table stays the source of truth either way.

Dask (``XCSKI_DASK_SCHEDULER=tcp://host:8786``) needs care the process pool does not:

* When the client loses the scheduler, Dask *cancels* every pending future. The dispatcher treats a
  failed future as "the worker died, re-queue the job", but ``Future.exception()`` of a cancelled
  future raises ``CancelledError`` instead of returning one, so a lost scheduler would drop the job
  until its heartbeat went stale. :class:`DaskExecutor` turns that cancellation into a
  :class:`DaskJobLost` exception, so the dispatcher's ``queue.requeue_or_fail`` path handles it like a
  ``KilledWorker`` (a task whose workers died ``distributed.scheduler.allowed-failures`` + 1 times)
  or a ``CommClosedError``.
* Dask forgets a task whose last client-side future is garbage-collected, so the executor holds every
  Dask future until it is done.
* The client is created on first use and re-created when it has closed (the scheduler was gone longer
  than the reconnect timeout); a scheduler that cannot be reached is a ``RuntimeError`` from
  ``submit``, which the dispatcher answers by rebuilding the executor and re-queueing the job.
* ``shutdown`` closes the client, so rebuilding the executor does not leak connections.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import threading
import time
from collections.abc import Callable, Iterator
from concurrent.futures import Executor, Future, ProcessPoolExecutor
from typing import Any

from xcski.settings import Settings

CONNECT_TIMEOUT_S = 20.0


class DaskJobLost(RuntimeError):
    """The Dask cluster lost a submitted job (scheduler connection lost, task cancelled)."""


# Niceness added to the local pool's worker processes. Jobs are batch work that runs for seconds to
# minutes while coaches click through pages: on a small machine (two cores: one web process, one
# job worker, the clients' own load) an interactive read must not queue behind a simulation for its
# CPU share. With +10 the kernel's CFS weight of a job worker is 110 against the server's 1024, so
# the server gets ~90 % of a contended core and a job still has all of an idle one.
JOB_NICENESS = 10


ORPHAN_CHECK_S = 1.0


def _exit_when_orphaned(parent: int) -> None:
    while True:
        time.sleep(ORPHAN_CHECK_S)
        if os.getppid() != parent:
            os._exit(0)


def lower_priority(parent: int, increment: int = JOB_NICENESS) -> None:
    """Worker initializer: yield the CPU to the web server, and never outlive it.

    A pool worker whose server died (SIGKILL, or a SIGTERM to the process group racing with a pool
    rebuild that spawned fresh workers) is re-parented and would wait for work forever, holding its
    memory; the job it ran is re-queued by the next server. So it exits once its parent is gone.
    `parent` is the pool owner's pid as the owner saw it: a worker whose owner died while it was
    still starting has already been re-parented when this runs, so its own getppid() would not do.
    """
    with contextlib.suppress(OSError):  # not permitted (some containers): run at normal priority
        os.nice(increment)
    if os.getppid() != parent:
        os._exit(0)
    threading.Thread(target=_exit_when_orphaned, args=(parent,), name="orphan-watch", daemon=True).start()


def make_local_pool(workers: int) -> ProcessPoolExecutor:
    # spawn, not fork: the server has threads (dispatcher, SQLAlchemy pools) that fork would copy
    # in an undefined state.
    return ProcessPoolExecutor(
        max_workers=max(1, workers),
        mp_context=multiprocessing.get_context("spawn"),
        initializer=lower_priority,
        initargs=(os.getpid(),),
    )


class DaskExecutor(Executor):
    """`concurrent.futures.Executor` over a `distributed.Client`, robust to a lost scheduler."""

    def __init__(self, address: str, connect_timeout_s: float = CONNECT_TIMEOUT_S) -> None:
        if not address.startswith(("tcp://", "tls://", "inproc://", "ucx://", "ws://", "wss://")):
            raise ValueError(
                f"XCSKI_DASK_SCHEDULER={address!r} is not a scheduler address like tcp://host:8786"
            )
        self.address = address
        self.connect_timeout_s = connect_timeout_s
        self._client: Any = None
        self._lock = threading.Lock()
        self._pending: set[Any] = set()  # Dask futures kept alive until done (see module docstring)
        self._shutdown = False

    def _connected_client(self) -> Any:
        from distributed import Client

        with self._lock:
            client = self._client
            if client is not None and client.status == "connecting":
                # The scheduler went away a moment ago and the client is reconnecting by itself.
                deadline = time.monotonic() + self.connect_timeout_s
                while client.status == "connecting" and time.monotonic() < deadline:
                    time.sleep(0.1)
            if client is not None and client.status != "running":
                self._close_client()
                client = None
            if client is None:
                try:
                    client = Client(self.address, set_as_default=False, timeout=f"{self.connect_timeout_s}s")
                except (OSError, TimeoutError) as exc:
                    raise RuntimeError(
                        f"the Dask scheduler at {self.address} cannot be reached: {exc}"
                    ) from exc
                self._client = client
            return client

    def _close_client(self) -> None:
        client, self._client = self._client, None
        if client is not None:
            # A client whose scheduler is gone may fail to close cleanly; it is dropped either way.
            with contextlib.suppress(Exception):
                client.close(timeout=5)

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future[Any]:
        if self._shutdown:
            raise RuntimeError("cannot submit to a Dask executor after shutdown")
        client = self._connected_client()
        task = client.submit(fn, *args, pure=False, **kwargs)
        outer: Future[Any] = Future()
        outer.set_running_or_notify_cancel()
        self._pending.add(task)

        def relay(done: Any) -> None:
            # Runs in a Dask callback thread once the task finished, erred or was cancelled.
            self._pending.discard(done)
            if outer.done():
                return
            status = done.status
            try:
                if status == "finished":
                    outer.set_result(done.result())
                elif status == "cancelled":
                    outer.set_exception(
                        DaskJobLost(
                            f"the Dask cluster at {self.address} lost the job (scheduler connection lost)"
                        )
                    )
                else:
                    outer.set_exception(done.exception())
            except BaseException as exc:  # noqa: BLE001 - fetching the outcome can itself fail (comm closed)
                if not outer.done():
                    outer.set_exception(exc)

        task.add_done_callback(relay)
        return outer

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        if self._shutdown:
            return
        self._shutdown = True
        with self._lock:
            pending = list(self._pending)
            if pending and self._client is not None:
                try:
                    if wait and not cancel_futures:
                        from distributed import wait as dask_wait

                        dask_wait(pending)
                    else:
                        self._client.cancel(pending)
                except Exception:  # noqa: BLE001 - a lost scheduler cannot cancel; the futures are gone anyway
                    pass
            self._pending.clear()
            self._close_client()


@contextlib.contextmanager
def fan_out_executor() -> Iterator[Executor | None]:
    """An executor for work a running job fans out (e.g. ``simulation.sweep(variants, executor=ex)``).

    On a Dask worker it is the cluster itself, through ``distributed.worker_client``: the job's task
    secedes from the worker's thread pool while it waits, so its sub-tasks may use this worker's slot
    too (with ``--nthreads 1`` a job that waited inside its slot would deadlock its own worker).
    Anywhere else (the local process pool, a notebook) it is None: run sequentially, because a pool
    job already is one of N parallel jobs on this machine.
    """
    try:
        from distributed import get_worker

        get_worker()
    except (ImportError, ValueError):  # no distributed, or not inside a Dask task
        yield None
        return
    from distributed import worker_client

    with worker_client(separate_thread=True) as client:
        yield client.get_executor(pure=False)


def make_executor(settings: Settings) -> Executor:
    if settings.dask_scheduler:
        return DaskExecutor(settings.dask_scheduler)
    return make_local_pool(settings.workers)
