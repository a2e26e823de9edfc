"""run_job writes only while the job row carries its run number (run ownership): a job given back
while its run was still going (a server stop, a Dask worker that lost its scheduler) is claimed
again under a new number, and the older run must leave the newer one alone. The attempt count cannot
tell them apart: giving a run back uncounted brings it down to what the older run saw."""

from __future__ import annotations

import datetime as dt
import threading
import time

import pytest
from sqlalchemy import select
from xcski.jobs import queue, runner
from xcski.jobs.runner import run_job
from xcski.store.db import session_scope
from xcski.store.models import Job, Team

from ..support import job_row


def _job(url: str, params: dict) -> int:
    with session_scope(url) as db:
        team = db.scalar(select(Team))
        assert team is not None
        job = Job(team_id=team.id, kind="selftest", params=params, trial_ids=[])
        db.add(job)
        db.flush()
        return job.id


def _hand_over(url: str, job_id: int) -> int:
    """The old server's stop gives the job back, a new dispatcher claims it: the new run's number."""
    with session_scope(url) as db:
        assert queue.requeue_interrupted(db, job_id, "old-worker", "the server was stopped") == "queued"
    with session_scope(url) as db:
        run = queue.claim(db, job_id, "new-worker")
    assert run is not None
    return run


def test_a_superseded_run_leaves_the_newer_run_alone(settings) -> None:
    url = settings.database_url
    job_id = _job(url, {"steps": 20, "seconds": 2.0, "fail": False})
    with session_scope(url) as db:
        assert queue.claim(db, job_id, "old-worker") == 1
    result: list[str] = []
    old = threading.Thread(target=lambda: result.append(run_job(job_id, url, str(settings.data_dir), 1)))
    old.start()
    time.sleep(0.5)
    assert _hand_over(url, job_id) == 2
    handed = job_row(url, job_id)
    # The same attempt count the old run started with: only the run number tells the runs apart.
    assert (handed.attempts, handed.run_number) == (1, 2)
    old.join(30)
    assert result == ["superseded"]
    job = job_row(url, job_id)
    assert (job.status, job.worker, job.stage) == ("running", "new-worker", "waiting for a worker")
    assert job.progress == 0
    assert job.result_summary is None and job.result_artifact is None
    assert not list((settings.data_dir / "results").glob(f"{job_id}-*.npz"))


def test_a_superseded_run_stops_beating_for_the_newer_one(settings, monkeypatch: pytest.MonkeyPatch) -> None:
    """A newer run whose worker died silently must look silent to requeue_stale, even while an older
    run of the job is still going somewhere."""
    monkeypatch.setattr(runner, "HEARTBEAT_S", 0.05)
    url = settings.database_url
    job_id = _job(url, {"steps": 1, "seconds": 2.0})  # one long step: only the heartbeat writes
    with session_scope(url) as db:
        assert queue.claim(db, job_id, "old-worker") == 1
    result: list[str] = []
    old = threading.Thread(target=lambda: result.append(run_job(job_id, url, str(settings.data_dir), 1)))
    old.start()
    time.sleep(0.5)
    _hand_over(url, job_id)
    silent = dt.datetime(2000, 1, 1)
    with session_scope(url) as db:
        db.get(Job, job_id).heartbeat_at = silent  # type: ignore[union-attr]
    time.sleep(0.5)  # ten heartbeat periods of the old run
    assert job_row(url, job_id).heartbeat_at == silent
    old.join(30)
    assert result == ["superseded"]


def test_a_run_that_starts_after_its_job_was_claimed_again_does_nothing(settings) -> None:
    """A task that waited in the executor's queue (Dask) while its job was given back and claimed
    again must not adopt the new claim's run number."""
    url = settings.database_url
    job_id = _job(url, {"steps": 2})
    with session_scope(url) as db:
        assert queue.claim(db, job_id, "old-worker") == 1
    _hand_over(url, job_id)
    assert run_job(job_id, url, str(settings.data_dir), 1) == "superseded"
    job = job_row(url, job_id)
    assert (job.status, job.stage, job.run_number) == ("running", "waiting for a worker", 2)
    # The new claim's own run is the one that finishes it.
    assert run_job(job_id, url, str(settings.data_dir), 2) == "succeeded"
    assert job_row(url, job_id).result_artifact == f"{job_id}-2.npz"


def test_the_technical_log_is_written_while_the_job_runs(settings) -> None:
    """Issue 19 item 7: stages with their times since the run started, written as they happen."""
    url = settings.database_url
    job_id = _job(url, {"steps": 4, "seconds": 2.0})
    with session_scope(url) as db:
        run = queue.claim(db, job_id, "test-worker")
    seen: list[str] = []
    done = threading.Event()

    def watch() -> None:
        while not done.is_set():
            seen.append(job_row(url, job_id).log or "")
            time.sleep(0.05)

    watcher = threading.Thread(target=watch)
    watcher.start()
    try:
        assert run_job(job_id, url, str(settings.data_dir), run) == "succeeded"
    finally:
        done.set()
        watcher.join()
    log = job_row(url, job_id).log
    lines = [line for line in log.splitlines() if line.strip()]
    assert lines[0].split("s  ", 1)[1].startswith("started in ")
    assert lines[1].split("s  ", 1)[1].startswith("run 1 of selftest on 0 recording(s)")
    assert lines[-1].endswith("succeeded")
    times = [float(line.split(" s  ", 1)[0]) for line in lines]
    assert times == sorted(times) and times[-1] >= 2.0  # the run slept 2 s in 4 steps
    stages = [line for line in lines if " s  stage: " in line]
    assert len(stages) >= 4
    # while it ran, a reader already saw some of its stages (not only the final text)
    partial = [text for text in seen if "stage:" in text and not text.rstrip().endswith("succeeded")]
    assert partial, "the log appeared only at the end"
