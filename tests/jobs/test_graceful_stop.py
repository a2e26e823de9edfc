"""A server stopped on purpose (SIGTERM, Ctrl-C) gives its running jobs back without counting an
attempt; a run that died (its worker killed) still counts, and MAX_ATTEMPTS of those fail the job.

Before, both went through the same counter: a coach who stopped `make run` while a long job ran saw it
fail with "The analysis stopped 3 times" after a few restarts (one group SIGTERM could even cost two
attempts: the pool worker died first, and the dispatcher re-queued and re-claimed the job before the
server noticed its own signal). Runs on SQLite and, under scripts/with-postgres.sh, on PostgreSQL.
"""

from __future__ import annotations

import os
import signal
import threading
import time
from collections.abc import Callable

import httpx
import psutil
from sqlalchemy import select
from xcski.jobs.dispatcher import Dispatcher
from xcski.jobs.executors import make_executor
from xcski.jobs.queue import MAX_ATTEMPTS
from xcski.store.db import session_scope
from xcski.store.models import Job, Team

from ..support import LiveServer, job_pool_pids, job_row, live_server, login, wait_job

STOPPED = "re-queued: the server was stopped"


def _until(what: Callable[[], bool], timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while not what():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.05)


def _running_in_a_worker(url: str, job_id: int, run: int) -> Callable[[], bool]:
    """The given run reported progress: its worker really runs the job (not only claimed)."""

    def check() -> bool:
        job = job_row(url, job_id)
        assert job.status in ("queued", "running"), (job.status, job.error)
        return job.status == "running" and job.run_number == run and job.progress > 0

    return check


def _gone(pids: list[int]) -> bool:
    alive = []
    for pid in pids:
        try:
            alive.append(psutil.Process(pid).status() != psutil.STATUS_ZOMBIE)
        except psutil.NoSuchProcess:
            alive.append(False)
    return not any(alive)


def _follow_events(server: LiveServer, headers: dict[str, str], job_id: int) -> threading.Thread:
    """A browser watching the job page: an open event stream, which held uvicorn's shutdown until
    the job ended."""

    def follow() -> None:
        try:
            with httpx.stream(
                "GET", f"{server.url}/api/v1/jobs/{job_id}/events", headers=headers, timeout=60
            ) as r:
                for _ in r.iter_lines():
                    pass
        except httpx.HTTPError:
            pass

    thread = threading.Thread(target=follow, daemon=True)
    thread.start()
    return thread


def _group_sigterm(server: LiveServer) -> None:  # systemd (KillMode=control-group), kill -- -PGID
    assert server.proc is not None
    os.killpg(server.proc.pid, signal.SIGTERM)


def _ctrl_c(server: LiveServer) -> None:  # the terminal sends SIGINT to the whole foreground group
    assert server.proc is not None
    os.killpg(server.proc.pid, signal.SIGINT)


def _sigterm_to_serve_only(server: LiveServer) -> None:  # docker stop, kill PID: the workers hear nothing
    assert server.proc is not None
    os.kill(server.proc.pid, signal.SIGTERM)


def test_server_stops_requeue_the_running_job_without_counting_an_attempt(settings) -> None:
    """Stopped MAX_ATTEMPTS times mid-run, three ways, then started once more: the job finishes
    with one attempt. About 30 s: four real server starts, each with a pool worker to spawn."""
    url, data = settings.database_url, settings.data_dir
    job_id = 0
    stops = [
        # (how, web processes): one web process starts in 3 s; two (the supervisor path, what
        # `make run` uses on a multi-core laptop) take three times as long, so only Ctrl-C uses it.
        (_group_sigterm, "1"),
        (_ctrl_c, "2"),
        (_sigterm_to_serve_only, "1"),
    ]
    assert len(stops) >= MAX_ATTEMPTS
    for run, (stop, web) in enumerate(stops, start=1):
        env = {"XCSKI_WORKERS": "1", "XCSKI_WEB_WORKERS": web}
        with live_server(data, **env) as server, httpx.Client(base_url=server.url, timeout=60) as c:
            h = login(c)
            if not job_id:
                body = {"kind": "selftest", "params": {"steps": 20, "seconds": 3}}
                job_id = c.post("/api/v1/jobs", json=body, headers=h).json()["id"]
            _until(_running_in_a_worker(url, job_id, run))
            pool = job_pool_pids(data)
            assert pool
            stream = _follow_events(server, h, job_id) if stop is _group_sigterm else None
            time.sleep(0.3)  # the stream is open
            started = time.monotonic()
            stop(server)
            assert server.proc is not None
            server.proc.wait(12)  # LiveServer.stop would SIGKILL after 15 s: a crash, counted
            took = time.monotonic() - started
        assert took < 5, f"{stop.__name__}: the server took {took:.1f} s to stop"
        if stream is not None:
            stream.join(5)
            assert not stream.is_alive(), "the event stream outlived the server"
        # Given back before the server exited: nothing is left for the next start to count.
        job = job_row(url, job_id)
        assert (job.status, job.attempts, job.run_number, job.stage) == ("queued", 0, run, STOPPED), (
            stop.__name__
        )
        # ... and the server ended its worker itself, though the worker ignored the signal.
        _until(lambda pool=pool: _gone(pool), timeout=5)
    env = {"XCSKI_WORKERS": "1", "XCSKI_WEB_WORKERS": "1"}
    with live_server(data, **env) as server, httpx.Client(base_url=server.url, timeout=60) as c:
        h = login(c)
        done = wait_job(c, h, job_id, timeout=60)
        log = c.get(f"/api/v1/jobs/{job_id}/log", headers=h).text
    assert done["status"] == "succeeded" and done["attempts"] == 1, done
    assert log.count(f"{STOPPED} (not counted as an attempt)") == len(stops)
    finished = job_row(url, job_id)
    assert finished.run_number == len(stops) + 1
    assert finished.result_artifact == f"{job_id}-{len(stops) + 1}.npz"


def _long_selftest_job(url: str) -> int:
    """A queued selftest job of 100 steps over 60 s (it runs until stopped), in the first team."""
    with session_scope(url) as db:
        team = db.scalar(select(Team))
        assert team is not None
        job = Job(team_id=team.id, kind="selftest", params={"steps": 100, "seconds": 60}, trial_ids=[])
        db.add(job)
        db.flush()
        return job.id


def _pool_workers() -> list[psutil.Process]:
    """This test process's live pool workers (not multiprocessing's resource tracker, nor a killed
    worker its pool has not reaped yet)."""
    workers = []
    for p in psutil.Process().children():
        try:
            if p.status() != psutil.STATUS_ZOMBIE and "spawn_main" in " ".join(p.cmdline()):
                workers.append(p)
        except psutil.Error:  # gone, or a zombie, since children() listed it
            continue
    return workers


def _kill_the_worker() -> None:
    workers = _pool_workers()
    assert len(workers) == 1, workers
    workers[0].kill()  # SIGKILL, as the kernel's OOM killer sends


def test_worker_deaths_count_and_stops_in_between_do_not(settings) -> None:
    """Crash, crash, graceful stop, crash: failed after MAX_ATTEMPTS deaths with the clear message;
    the stop neither counted nor wiped the deaths before it."""
    assert MAX_ATTEMPTS == 3
    url = settings.database_url
    job_id = _long_selftest_job(url)

    def dispatcher() -> Dispatcher:
        d = Dispatcher(settings, lambda: make_executor(settings), slots=1, poll_s=0.05)
        d.start()
        return d

    first = dispatcher()
    try:
        for run in (1, 2):
            _until(_running_in_a_worker(url, job_id, run))
            _kill_the_worker()
        _until(_running_in_a_worker(url, job_id, 3))
    finally:
        first.stop()
    job = job_row(url, job_id)
    assert (job.status, job.attempts, job.run_number, job.stage) == ("queued", 2, 3, STOPPED)
    _until(lambda: not _pool_workers(), timeout=5)  # the stop ended the worker

    second = dispatcher()
    try:
        _until(_running_in_a_worker(url, job_id, 4))
        _kill_the_worker()
        _until(lambda: job_row(url, job_id).status == "failed")
    finally:
        second.stop()
    job = job_row(url, job_id)
    assert (job.attempts, job.run_number) == (3, 4)
    assert job.error is not None and job.error.startswith(
        "The analysis stopped 3 times without finishing (the worker process stopped)"
    )
    assert job.log.count("re-queued after attempt") == 2
    assert job.log.count(STOPPED) == 1 and "gave up after 3 attempts" in job.log


# Run in a process of its own: uvicorn needs the main thread without an event loop, and a test
# before this one in the same pytest process may have left one running there (Playwright's sync API).
_STOPPED_DURING_START_UP = """
import signal, sys, time

import psutil
from xcski.api.app import create_app
from xcski.commands.server import _stop_aware_server, run_to_the_end
from xcski.store.db import session_scope
from xcski.store.models import Job

job_id = int(sys.argv[1])
app = create_app()
server = _stop_aware_server(app, host="127.0.0.1", port=0)
start = server.startup


def running_in_a_worker():
    with session_scope(app.state.settings.database_url) as db:
        job = db.get(Job, job_id)
        return job.status == "running" and job.progress > 0


async def startup_stopped_once_the_job_runs(sockets=None):
    await start(sockets=sockets)
    deadline = time.monotonic() + 60
    while not running_in_a_worker():
        assert time.monotonic() < deadline, "the job never ran"
        time.sleep(0.05)
    server.handle_exit(signal.SIGINT, None)  # what a Ctrl-C's handler does, before the main loop


server.startup = startup_stopped_once_the_job_runs
run_to_the_end(server, app)
left = [p for p in psutil.Process().children() if "spawn_main" in " ".join(p.cmdline())]
left = [p for p in left if p.is_running() and p.status() != psutil.STATUS_ZOMBIE]
print("workers left", len(left))
"""


def test_a_stop_heard_while_the_server_starts_still_gives_the_running_job_back(settings) -> None:
    """uvicorn skips the app's shutdown when its stop signal comes during its start-up, after the
    dispatcher started (it checks ``should_exit`` once the lifespan has started and returns), and
    re-raises the signal under the default handler. A Ctrl-C at that moment ended a web process with
    its job still "running" (CI, two web processes under load). The serve command now stops the
    dispatcher after ``run`` whatever way it ended: here a server is told to stop during its
    start-up, once its dispatcher runs the job in a worker."""
    import fcntl
    import subprocess
    import sys

    from ..support import REPO

    url = settings.database_url
    job_id = _long_selftest_job(url)
    run = subprocess.run(
        [sys.executable, "-c", _STOPPED_DURING_START_UP, str(job_id)],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=180,
    )
    # before the fix: killed by the re-raised SIGINT (a KeyboardInterrupt), the job left running
    assert run.returncode == 0, run.stderr[-3000:]
    job = job_row(url, job_id)
    assert (job.status, job.attempts, job.stage) == ("queued", 0, STOPPED)
    # The dispatcher was stopped, not left to a daemon thread: its lock is free, its worker ended.
    assert run.stdout.strip().endswith("workers left 0"), run.stdout
    fd = os.open(settings.data_dir / "dispatcher.lock", os.O_RDWR)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    finally:
        os.close(fd)
