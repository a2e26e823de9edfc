"""While the executor cannot take jobs (Dask scheduler down, pool broken at submit), queued jobs keep
their attempts and wait; they run once it is back."""

from __future__ import annotations

import threading
import time
from concurrent.futures import Executor, Future, ThreadPoolExecutor
from typing import Any

from sqlalchemy import select
from xcski.jobs.dispatcher import Dispatcher
from xcski.jobs.queue import MAX_ATTEMPTS
from xcski.store.db import session_scope
from xcski.store.models import Job, Team

from ..support import job_row


class FlakyExecutor(Executor):
    """Refuses work like a DaskExecutor whose scheduler is unreachable, until `up` is set."""

    up = threading.Event()
    refused = 0

    def __init__(self) -> None:
        self.pool = ThreadPoolExecutor(1)

    def submit(self, fn: Any, /, *args: Any, **kwargs: Any) -> Future[Any]:
        if not self.up.is_set():
            FlakyExecutor.refused += 1
            raise RuntimeError("the Dask scheduler at tcp://127.0.0.1:1 cannot be reached")
        return self.pool.submit(fn, *args, **kwargs)

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        self.pool.shutdown(wait=wait, cancel_futures=cancel_futures)


def test_an_unavailable_executor_costs_no_attempt(settings) -> None:
    url = settings.database_url
    with session_scope(url) as db:
        team = db.scalar(select(Team))
        job = Job(team_id=team.id, kind="selftest", params={"steps": 2, "seconds": 0.2}, trial_ids=[])
        db.add(job)
        db.flush()
        job_id = job.id
    FlakyExecutor.up.clear()
    FlakyExecutor.refused = 0
    dispatcher = Dispatcher(settings, FlakyExecutor, slots=1, poll_s=0.02, unavailable_backoff_s=(0.1, 0.4))
    dispatcher.start()
    try:
        time.sleep(2.0)  # at 0.02 s polls, ~100 claims without the back-off; with it 0.1+0.2+0.4+0.4+...
        down = job_row(url, job_id)
        assert down.status == "queued" and down.attempts == 0, (down.status, down.attempts)
        assert "executor is unavailable" in down.stage and "cannot be reached" in down.stage
        assert 3 <= FlakyExecutor.refused <= 8, FlakyExecutor.refused
        assert FlakyExecutor.refused > MAX_ATTEMPTS  # it used to fail the job after MAX_ATTEMPTS refusals
        FlakyExecutor.up.set()
        deadline = time.monotonic() + 60
        while job_row(url, job_id).status != "succeeded":
            assert time.monotonic() < deadline, job_row(url, job_id).status
            time.sleep(0.05)
        assert job_row(url, job_id).attempts == 1
    finally:
        dispatcher.stop()
