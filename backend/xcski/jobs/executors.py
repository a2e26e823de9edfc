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
import signal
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


def one_blas_thread() -> None:
    """BLAS/LAPACK (OpenBLAS) on one thread in this process.

    The engines' linear algebra is small (a stroke's Fourier design matrix is ~700 × 21), where
    OpenBLAS's threads cost more than they give: `np.linalg.lstsq` of that size took 7.4 ms with its
    default 2 threads and 1.0 ms with one, on this 2-core machine under load, and the simulation's
    set-up makes ~1000 such fits. Parallelism comes from running jobs side by side instead.
    """
    from threadpoolctl import threadpool_limits

    # the variables for BLAS libraries loaded later (scipy's own OpenBLAS comes with its first
    # import); threadpoolctl for those already loaded
    for name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(name, "1")
    threadpool_limits(limits=1, user_api="blas")


def lower_priority(
    parent: int, increment: int = JOB_NICENESS, stopped_by_owner: bool = False, warm: bool = False
) -> None:
    """Worker initializer: yield the CPU to the web server, never outlive it, and (``warm``) load
    the engines before the first job (jobs.warmup).

    A pool worker whose server died (SIGKILL, or a SIGTERM to the process group racing with a pool
    rebuild that spawned fresh workers) is re-parented and would wait for work forever, holding its
    memory; the job it ran is re-queued by the next server. So it exits once its parent is gone.
    `parent` is the pool owner's pid as the owner saw it: a worker whose owner died while it was
    still starting has already been re-parented when this runs, so its own getppid() would not do.
    With `stopped_by_owner` the worker also leaves its stopping to the owner (_leave_stop_to_owner).
    """
    with contextlib.suppress(OSError):  # not permitted (some containers): run at normal priority
        os.nice(increment)
    one_blas_thread()
    if os.getppid() != parent:
        os._exit(0)
    if stopped_by_owner:
        _leave_stop_to_owner(parent)  # before starting any thread: threads inherit the signal mask
    threading.Thread(target=_exit_when_orphaned, args=(parent,), name="orphan-watch", daemon=True).start()
    if warm:
        from xcski.jobs.warmup import warm_up

        # beside the worker's task loop, not before it: a job that arrives at once (a restart with
        # jobs queued, a worker replaced after a crash) starts at once and shares the imports
        threading.Thread(target=warm_up, name="warm-up", daemon=True).start()


def _leave_stop_to_owner(owner: int) -> None:
    """A stop signal meant for the server does not end a job in one of its workers.

    Ctrl-C in the terminal of ``make run`` sends SIGINT to the whole foreground process group, and
    systemd (KillMode=control-group) or ``kill -- -PGID`` send SIGTERM to every process in it: the
    workers would die at the moment the server is told to stop, and its dispatcher could see a broken
    pool, which counts an attempt against the job, before the server has run its own signal handler.
    So a worker ignores SIGINT and takes SIGTERM only from its owner, whose concurrent.futures ends
    the workers of a broken pool with SIGTERM. The server, once told to stop, gives their jobs back
    uncounted and then ends them (Dispatcher, stop path). Python's own multiprocessing resource
    tracker ignores both signals for the same reason. A worker whose server is gone still exits by
    itself (_exit_when_orphaned), and SIGKILL ends it as ever.

    Where sigwaitinfo is missing (macOS) SIGTERM keeps its default: a group SIGTERM may then count
    an attempt now and then, a Ctrl-C does not.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if not hasattr(signal, "sigwaitinfo"):
        return
    # Blocked in this (the only) thread, so in every thread started later: SIGTERM then waits for
    # the thread below instead of killing the process, and that thread can see who sent it.
    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGTERM})
    threading.Thread(target=_take_sigterm_from, args=(owner,), name="sigterm-watch", daemon=True).start()


def _take_sigterm_from(owner: int) -> None:
    while True:
        info = signal.sigwaitinfo({signal.SIGTERM})
        if info.si_pid == owner:
            os._exit(128 + signal.SIGTERM)  # as a shell reports death by SIGTERM


def make_local_pool(workers: int, stopped_by_owner: bool = False, warm: bool = False) -> ProcessPoolExecutor:
    """A local process pool (spawn, workers at lower priority that never outlive their owner).

    ``stopped_by_owner``: for the server's pool, whose dispatcher ends the workers itself when the
    server stops (_leave_stop_to_owner); the demo loader's pool dies with a Ctrl-C as processes do.
    ``warm``: start every worker now and let each load the engines (jobs.warmup) while no one waits.
    """
    # spawn, not fork: the server has threads (dispatcher, SQLAlchemy pools) that fork would copy
    # in an undefined state.
    pool = ProcessPoolExecutor(
        max_workers=max(1, workers),
        mp_context=multiprocessing.get_context("spawn"),
        initializer=lower_priority,
        initargs=(os.getpid(), JOB_NICENESS, stopped_by_owner, warm),
    )
    if warm:
        # a spawn pool starts one worker per submit that finds none idle: one no-op per worker
        for _ in range(max(1, workers)):
            pool.submit(int)
    return pool


def end_executor(executor: Executor) -> None:
    """Stop an executor's work now, not once its running jobs end (the server is stopping, and
    their jobs have been given back already).

    A local pool's workers are killed: ``shutdown`` alone lets running jobs go on, and the
    interpreter's exit would wait for them (concurrent.futures joins its pool threads at exit), so a
    stopping server would hang until its longest job ended. A Dask client cancels its tasks; a task
    already running on a worker goes on there, and its writes are refused (runner, run ownership).
    """
    if not isinstance(executor, ProcessPoolExecutor):
        executor.shutdown(wait=False, cancel_futures=True)
        return
    # The pool's process table and manager thread are private (Python 3.14 adds kill_workers());
    # shutdown drops both, so they are taken first.
    processes = list((getattr(executor, "_processes", None) or {}).values())
    manager: threading.Thread | None = getattr(executor, "_executor_manager_thread", None)
    executor.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        with contextlib.suppress(OSError, ValueError):  # already gone, or closed
            process.kill()
    # The manager thread sees its workers gone, fails their futures and ends; joined (bounded), so
    # the interpreter's exit has nothing left to wait for.
    if manager is not None:
        manager.join(10)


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
    return make_local_pool(settings.workers, stopped_by_owner=True, warm=True)
