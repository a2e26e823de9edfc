"""run_job writes only while its attempt owns the job row (a re-queued job may still be running
elsewhere when a Dask worker lost its scheduler)."""

from __future__ import annotations

import threading
import time

from sqlalchemy import select
from xcski.jobs import queue
from xcski.jobs.runner import run_job
from xcski.store.db import session_scope
from xcski.store.models import Job, Team


def test_a_superseded_run_leaves_the_newer_attempt_alone(settings) -> None:
    url = settings.database_url
    with session_scope(url) as db:
        team = db.scalar(select(Team))
        job = Job(
            team_id=team.id,
            kind="selftest",
            params={"steps": 20, "seconds": 2.0, "fail": False},
            trial_ids=[],
        )
        db.add(job)
        db.flush()
        job_id = job.id
    with session_scope(url) as db:
        assert queue.claim(db, job_id, "old-worker")
    result: list[str] = []
    old = threading.Thread(target=lambda: result.append(run_job(job_id, url, str(settings.data_dir))))
    old.start()
    time.sleep(0.5)
    with session_scope(url) as db:  # the dispatcher re-queued the job and another worker claimed it
        job = db.get(Job, job_id)
        job.attempts, job.worker, job.stage, job.progress = 2, "new-worker", "new attempt", 0.05
    old.join(30)
    assert result == ["superseded"]
    with session_scope(url) as db:
        job = db.get(Job, job_id)
        assert (job.status, job.worker, job.stage) == ("running", "new-worker", "new attempt")
        assert job.result_summary is None and job.result_artifact is None
    assert not list((settings.data_dir / "results").glob(f"{job_id}-2.npz"))
