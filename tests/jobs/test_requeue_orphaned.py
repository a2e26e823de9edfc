"""A dispatcher's start re-queues only the running jobs nobody runs any more (issue 8, scale-out).

With several hosts on one database, a dispatcher starting on one host must leave the jobs another
host is running alone, or each would run twice. Runs on SQLite and, under scripts/with-postgres.sh,
on PostgreSQL.
"""

from __future__ import annotations

import datetime as dt
import os
import signal
import socket
import subprocess
import sys
import time

from sqlalchemy import select
from xcski.jobs import queue
from xcski.store.db import get_sessionmaker
from xcski.store.models import Job, Team, utcnow


def _dead_pid() -> int:
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    return child.pid


def _zombie() -> subprocess.Popen[bytes]:
    """A child killed and not yet reaped, as a SIGKILLed web process is until its supervisor's next
    look (the process taking over the dispatcher lock may start in between)."""
    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    os.kill(child.pid, signal.SIGKILL)
    deadline = time.monotonic() + 10
    while (queue._process_stat(child.pid) or ("?", 0.0))[0] != "Z":  # the kernel has not ended it yet
        assert time.monotonic() < deadline
        time.sleep(0.01)
    return child


def test_a_dispatcher_start_requeues_only_the_jobs_nobody_runs(settings) -> None:
    here = socket.gethostname()
    zombie = _zombie()
    now = utcnow()
    started_here = dt.datetime.fromtimestamp(queue._process_start(os.getpid()) or 0, dt.UTC).replace(
        tzinfo=None
    )
    rows = {
        # worker, claimed at, last heartbeat, expected status after the start
        "dead dispatcher of this host": (f"{here}:{_dead_pid()}", now, now, "queued"),
        "killed dispatcher, not reaped yet": (f"{here}:{zombie.pid}", now, now, "queued"),
        "this very process": (f"{here}:{os.getpid()}", now, now, "running"),
        "pid reused since the claim": (
            f"{here}:{os.getpid()}",
            started_here - dt.timedelta(hours=1),
            now,
            "queued",
        ),
        "another host, beating": ("other-host.invalid:4242", now, now, "running"),
        "another host, silent": (
            "other-host.invalid:4243",
            now - dt.timedelta(hours=1),
            now - dt.timedelta(seconds=queue.STALE_HEARTBEAT_S + 30),
            "queued",
        ),
    }
    maker = get_sessionmaker(settings.database_url)
    with maker() as db:
        team = db.scalar(select(Team).order_by(Team.id))
        assert team is not None
        ids = {}
        for name, (worker, claimed, beat, _) in rows.items():
            job = Job(team_id=team.id, kind="selftest", params={"steps": 1}, trial_ids=[])
            job.status, job.worker, job.attempts = "running", worker, 1
            job.started_at, job.heartbeat_at = claimed, beat
            db.add(job)
            db.flush()
            ids[name] = job.id
        db.commit()
    with maker() as db:
        requeued = queue.requeue_orphaned(db)
    zombie.wait()
    with maker() as db:
        status = {name: db.get(Job, job_id).status for name, job_id in ids.items()}  # type: ignore[union-attr]
    assert status == {name: row[3] for name, row in rows.items()}
    assert sorted(requeued) == sorted(ids[n] for n, row in rows.items() if row[3] == "queued")
