"""The job table is the queue: claim, re-queue and finish jobs with conditional updates.

Claiming takes the oldest free queued job of the team whose turn it is (``fair_teams``), ``FOR UPDATE SKIP
LOCKED`` (PostgreSQL: two dispatchers never wait for or take the same row), and flips its status with
``UPDATE ... WHERE status='queued'`` — on SQLite that update is one write transaction, so a second
dispatcher sees rowcount 0 and moves on.

Two numbers on a job row, for two purposes:

* ``run_number`` goes up by one at every claim and is never given back. A run owns the row while the
  row carries its number (runner, run ownership); a run that outlived its dispatcher, or that its
  server gave back while stopping, finds a newer number, or the job no longer running, and writes nothing.
* ``attempts`` counts the runs held against the job: one more at every claim, one less when a run is
  given back unfinished through no fault of the job (the executor refused the submit: ``unclaim``;
  the server was stopped: ``requeue_interrupted``). So it is the present run plus every earlier run that
  died (worker killed, out of memory, heartbeat silent), and ``requeue_or_fail`` fails the job once
  MAX_ATTEMPTS runs have died, however often the server was restarted in between.
"""

from __future__ import annotations

import datetime as dt
import os
import socket

from sqlalchemy import func, select, update
from sqlalchemy.orm import Session

from xcski.store.db import get_for_update
from xcski.store.models import Job, utcnow

MAX_ATTEMPTS = 3
TERMINAL = ("succeeded", "failed", "cancelled")
STALE_HEARTBEAT_S = 90.0


def worker_name() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def claim_next(db: Session, worker: str) -> tuple[int, int] | None:
    """Claim the next job, fairly across teams: its id and the number of the run this claim starts.

    Teams take turns (``fair_teams``); within a team the oldest queued job that no other dispatcher
    holds is taken (PostgreSQL: ``FOR UPDATE SKIP LOCKED`` passes over a row another dispatcher is
    claiming, so its next job is taken instead of the team being skipped). A job claimed by another
    dispatcher in between is passed over and the queue looked at again.
    """
    for _ in range(5):
        for team_id in fair_teams(db):
            oldest_free = (
                select(Job.id)
                .where(Job.team_id == team_id, Job.status == "queued")
                .order_by(Job.id)
                .limit(1)
                .with_for_update(skip_locked=True)
            )
            job_id = db.scalar(oldest_free)
            if job_id is None:
                continue
            run = claim(db, job_id, worker)
            if run is not None:
                return job_id, run
            break  # claimed by another dispatcher meanwhile: look at the queue again
        else:
            db.commit()
            return None
    return None


def fair_order(db: Session) -> list[int]:
    """The oldest queued job of each team that has one, in the order they should run (``fair_teams``)."""
    oldest = select(Job.team_id, func.min(Job.id)).where(Job.status == "queued").group_by(Job.team_id)
    heads = dict(db.execute(oldest).tuples().all())
    return [heads[team] for team in fair_teams(db, heads)]


def fair_teams(db: Session, heads: dict[int, int] | None = None) -> list[int]:
    """The teams with a queued job, in the order they should be served.

    First the team with the fewest jobs running, then the one served longest ago (whose latest job
    started first; a team never served comes first), then the team whose job has waited longest.
    Oldest-job-first alone let one team that queued three 600 s self-tests hold every worker while
    the other teams waited; with this order each team's next job takes its turn (round robin),
    and within a team jobs still run in the order they were queued.
    """
    if heads is None:
        oldest = select(Job.team_id, func.min(Job.id)).where(Job.status == "queued").group_by(Job.team_id)
        heads = dict(db.execute(oldest).tuples().all())
    if not heads:
        return []
    teams = list(heads)
    running = dict(
        db.execute(
            select(Job.team_id, func.count())
            .where(Job.status == "running", Job.team_id.in_(teams))
            .group_by(Job.team_id)
        )
        .tuples()
        .all()
    )
    served = dict(
        db.execute(
            select(Job.team_id, func.max(Job.started_at))
            .where(Job.team_id.in_(teams), Job.started_at.is_not(None))
            .group_by(Job.team_id)
        )
        .tuples()
        .all()
    )
    never = dt.datetime.min
    return sorted(teams, key=lambda t: (running.get(t, 0), served.get(t) or never, heads[t]))


def claim(db: Session, job_id: int, worker: str) -> int | None:
    """Claim one given job (the demo loader runs its own jobs, not whatever else is queued).

    Returns the number of the run this claim starts (pass it to runner.run_job), or None when the
    job was not queued any more (another dispatcher got it first).
    """
    now = utcnow()
    result = db.execute(
        update(Job)
        .where(Job.id == job_id, Job.status == "queued")
        .values(
            status="running",
            attempts=Job.attempts + 1,
            run_number=Job.run_number + 1,
            worker=worker,
            started_at=now,
            heartbeat_at=now,
            stage="waiting for a worker",
            progress=0.0,
        )
    )
    if result.rowcount != 1:  # type: ignore[attr-defined]  # an UPDATE returns a CursorResult; the stub says Result
        db.commit()
        return None
    # Read inside the claiming transaction, which holds the row (PostgreSQL's row lock, SQLite's
    # write lock): the number is this claim's, whatever happens to the row afterwards.
    run = db.scalar(select(Job.run_number).where(Job.id == job_id))
    db.commit()
    return run


def unclaim(db: Session, job_id: int, worker: str, reason: str) -> str:
    """Give back a job this worker claimed but could not hand to its executor (pool broken, Dask
    scheduler unreachable): queued again with the attempt not counted, since nothing ran."""
    return _give_back(db, job_id, worker, f"waiting: {reason}", None)


def requeue_interrupted(db: Session, job_id: int, worker: str, reason: str) -> str:
    """Give back a job whose run this worker's own server is ending (a graceful stop: SIGTERM or
    Ctrl-C of ``xcski serve``): queued again, the attempt not counted, since the job did nothing
    wrong. The run number stays, so the interrupted run cannot write once the job is claimed again."""
    return _give_back(
        db, job_id, worker, f"re-queued: {reason}", f"re-queued: {reason} (not counted as an attempt)"
    )


def _give_back(db: Session, job_id: int, worker: str, stage: str, log_line: str | None) -> str:
    # FOR UPDATE (PostgreSQL): a run finishing at this moment either commits before this reads the
    # row (the job stays succeeded) or waits and then finds it queued (and writes nothing).
    job = get_for_update(db, Job, job_id)
    if job is None or job.status != "running" or job.worker != worker:
        db.commit()  # finished, or re-queued and claimed by another dispatcher meanwhile: not ours
        return job.status if job else "missing"
    if job.cancel_requested:
        job.status, job.stage, job.finished_at = "cancelled", "cancelled", utcnow()
    else:
        job.status, job.worker, job.started_at, job.heartbeat_at = "queued", None, None, None
        job.attempts = max(0, job.attempts - 1)
        job.stage = stage[:200]
        if log_line:
            job.log = (job.log or "") + f"\n{log_line}"
    db.commit()
    return job.status


def requeue_or_fail(db: Session, job_id: int, reason: str) -> str:
    """A job whose worker died: back to the queue, or failed after MAX_ATTEMPTS (the run that died
    was counted when it was claimed)."""
    job = get_for_update(db, Job, job_id)
    if job is None or job.status != "running":
        return job.status if job else "missing"
    if job.cancel_requested:
        job.status, job.stage, job.finished_at = "cancelled", "cancelled", utcnow()
    elif job.attempts >= MAX_ATTEMPTS:
        job.status, job.finished_at = "failed", utcnow()
        job.error = (
            f"The analysis stopped {job.attempts} times without finishing ({reason}). "
            "Try again later or with a shorter recording."
        )
        job.log = (job.log or "") + f"\ngave up after {job.attempts} attempts: {reason}"
    else:
        job.status, job.stage, job.worker = "queued", f"re-queued ({reason})", None
        job.log = (job.log or "") + f"\nre-queued after attempt {job.attempts}: {reason}"
    db.commit()
    return job.status


def requeue_stale(db: Session, older_than_s: float = STALE_HEARTBEAT_S) -> list[int]:
    """Running jobs whose heartbeat went silent (a Dask worker or a whole host died)."""
    q = select(Job.id).where(
        Job.status == "running", Job.heartbeat_at < utcnow() - dt.timedelta(seconds=older_than_s)
    )
    ids = list(db.scalars(q))
    for job_id in ids:
        requeue_or_fail(db, job_id, "the worker process stopped")
    return ids


def requeue_orphaned(db: Session) -> list[int]:
    """At a dispatcher's start: jobs left running by a dispatcher of this host that is gone, and
    jobs whose heartbeat went silent.

    Not every running job: with several hosts on one PostgreSQL database, another host's dispatcher
    may be running its jobs right now, and re-queueing them would run each twice (the first run's
    writes are refused by run ownership, so its work is lost). Such jobs are re-queued only once
    their heartbeat is STALE_HEARTBEAT_S old.

    Each of them counts as a run that died: a server that stopped gracefully gave its running jobs
    back first (``requeue_interrupted``), so a job still running under a dead process of this host
    was left by a crash (SIGKILL, out of memory, power cut).
    """
    rows = db.execute(select(Job.id, Job.worker, Job.started_at).where(Job.status == "running")).all()
    orphans = [job_id for job_id, worker, started in rows if _gone_from_this_host(worker, started)]
    for job_id in orphans:
        requeue_or_fail(db, job_id, "the worker process stopped")
    return orphans + requeue_stale(db)  # the orphans are queued now, so not counted twice


def _gone_from_this_host(worker: str | None, claimed_at: dt.datetime | None) -> bool:
    """Whether ``worker`` (a worker_name()) was a process of this host that no longer runs.

    A process with that pid which started after the job was claimed is another process (a restarted
    container hands out the same pids again), so the claimer is gone too. So is a zombie: a web
    process killed a moment ago stays one until its supervisor reaps it (within 0.5 s), and the
    process taking over its dispatcher lock may look in between, since the kernel drops the lock at
    the death itself. Taken for alive, its jobs waited for their heartbeat to go stale (90 s and more).
    """
    host, _, pid_text = (worker or "").rpartition(":")
    if host != socket.gethostname():
        return not host  # no owner recorded: nobody can be running it
    try:
        pid = int(pid_text)
        os.kill(pid, 0)  # signal 0 only asks whether the process exists
    except (ValueError, ProcessLookupError):
        return True
    except PermissionError:  # it exists, under another user
        pass
    stat = _process_stat(pid)
    if stat is None:
        return False
    state, started = stat
    if state in ("Z", "X"):  # dead, not yet reaped by its parent
        return True
    if claimed_at is None:
        return False
    return started > claimed_at.replace(tzinfo=dt.UTC).timestamp() + 1.0


def _process_stat(pid: int) -> tuple[str, float] | None:
    """Process ``pid``'s state letter and start time (Unix time), from Linux's /proc; None elsewhere."""
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii", errors="replace") as f:
            # Fields after the parenthesised command name: the state is field 3 of proc(5), so the
            # 1st of these; the start time in clock ticks after boot is field 22, the 20th.
            fields = f.read().rsplit(")", 1)[1].split()
        state, ticks = fields[0], int(fields[19])
        with open("/proc/stat", encoding="ascii") as f:
            boot = next(int(line.split()[1]) for line in f if line.startswith("btime "))
    except (OSError, ValueError, IndexError, StopIteration):
        return None
    return state, boot + ticks / os.sysconf("SC_CLK_TCK")


def _process_start(pid: int) -> float | None:
    """When process ``pid`` started (Unix time), from Linux's /proc; None elsewhere."""
    stat = _process_stat(pid)
    return None if stat is None else stat[1]


def request_cancel(db: Session, job: Job) -> None:
    if job.status == "queued":
        job.status, job.stage, job.finished_at = "cancelled", "cancelled before it started", utcnow()
    elif job.status == "running":
        job.cancel_requested = True
        job.stage = "cancelling"
