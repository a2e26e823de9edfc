"""Two or more dispatchers racing on one job table never take the same job (issue 8).

Runs on SQLite (one write transaction per claim: the conditional UPDATE ... WHERE status='queued'
lets exactly one claimer win) and, under scripts/with-postgres.sh, on PostgreSQL (SELECT ... FOR
UPDATE SKIP LOCKED: a row locked by one claimer is skipped by the others, not waited on).
"""

from __future__ import annotations

import collections
import multiprocessing
import threading
import time
from concurrent.futures import ProcessPoolExecutor

from sqlalchemy import func, select, text
from xcski.jobs import queue
from xcski.store.db import get_engine, get_sessionmaker
from xcski.store.models import Job, Team

N_JOBS = 120


def _enqueue(url: str, n: int) -> list[int]:
    with get_sessionmaker(url)() as db:
        team = db.scalar(select(Team).order_by(Team.id))
        assert team is not None
        jobs = [Job(team_id=team.id, kind="selftest", params={"steps": 1}, trial_ids=[]) for _ in range(n)]
        db.add_all(jobs)
        db.commit()
        return [j.id for j in jobs]


def _drain(url: str, worker: str, start: float = 0.0) -> list[int]:
    """Claim until the queue is empty; an empty answer is re-checked (a lost race returns None)."""
    while time.time() < start:  # all claimers start together, so they really contend
        time.sleep(0.001)
    claimed: list[int] = []
    maker = get_sessionmaker(url)
    while True:
        with maker() as db:
            got = queue.claim_next(db, worker)
            if got is None:
                left = db.scalar(select(func.count()).select_from(Job).where(Job.status == "queued"))
                if not left:
                    return claimed
                continue
        job_id, run = got
        assert run == 1, (job_id, run)  # the claim's own run number, read while it held the row
        claimed.append(job_id)


def _check_each_claimed_once(url: str, expected: list[int], claims: dict[str, list[int]]) -> None:
    everything = [j for ids in claims.values() for j in ids]
    duplicates = [j for j, k in collections.Counter(everything).items() if k > 1]
    assert not duplicates, f"jobs taken twice: {duplicates}"
    assert sorted(everything) == sorted(expected)
    with get_sessionmaker(url)() as db:
        rows = db.execute(select(Job.id, Job.status, Job.attempts, Job.run_number, Job.worker)).all()
    owner = {j: w for w, ids in claims.items() for j in ids}
    for job_id, status, attempts, run, worker in rows:
        # One claim flips one queued row: attempt 1, run 1 and the worker that got it on the row.
        assert (status, attempts, run, worker) == ("running", 1, 1, owner[job_id]), job_id


def test_threads_racing_on_claim_next_never_share_a_job(settings) -> None:
    url = settings.database_url
    expected = _enqueue(url, N_JOBS)
    claims: dict[str, list[int]] = {}
    start = time.time() + 0.3

    def work(name: str) -> None:
        claims[name] = _drain(url, name, start)

    threads = [threading.Thread(target=work, args=(f"thread-{k}",)) for k in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(120)
    assert len(claims) == 8
    _check_each_claimed_once(url, expected, claims)
    # Contention was real: more than one claimer got work (a serialised run would give one all).
    assert sum(1 for ids in claims.values() if ids) >= 2


def test_processes_racing_on_claim_next_never_share_a_job(settings) -> None:
    url = settings.database_url
    expected = _enqueue(url, N_JOBS)
    get_engine(url).dispose()  # no pooled connection is shared with the children
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=3, mp_context=ctx) as pool:
        # Warm the children up first (imports), then let them start claiming at one instant.
        list(pool.map(time.sleep, [0.0] * 3))
        start = time.time() + 1.0
        futures = {f"process-{k}": pool.submit(_drain, url, f"process-{k}", start) for k in range(3)}
        claims = {name: f.result(timeout=120) for name, f in futures.items()}
    _check_each_claimed_once(url, expected, claims)


def _claim_in_thread(url: str, worker: str, wait_s: float) -> list[int | None]:
    result: list[int | None] = []

    def claim() -> None:
        with get_sessionmaker(url)() as db:
            got = queue.claim_next(db, worker)
            result.append(None if got is None else got[0])

    t = threading.Thread(target=claim, daemon=True)
    t.start()
    t.join(wait_s)
    return list(result)


def test_a_job_being_claimed_elsewhere_is_not_taken(settings) -> None:
    """While another claimer holds job A mid-claim, a second claimer gets job B (never A)."""
    url = settings.database_url
    first, second = _enqueue(url, 2)
    engine = get_engine(url)
    holder = engine.connect()
    result: list[int | None]
    try:
        if engine.dialect.name == "postgresql":
            # Another dispatcher between its SELECT ... FOR UPDATE and its commit.
            holder.execute(text("SELECT id FROM jobs WHERE id = :id FOR UPDATE"), {"id": first})
            result = _claim_in_thread(url, "second", wait_s=30)
            # SKIP LOCKED: the locked row is passed over instead of waited on (a plain FOR UPDATE
            # would block until the holder commits, leaving `result` empty here).
            assert result == [second]
        else:
            # SQLite has one writer: the other claimer's write transaction has already flipped A.
            holder.execute(text("BEGIN IMMEDIATE"))
            holder.execute(
                text("UPDATE jobs SET status='running', worker='first' WHERE id = :id"), {"id": first}
            )
            result = []
            t = threading.Thread(target=lambda: result.extend(_claim_in_thread(url, "second", wait_s=60)))
            t.start()
            time.sleep(0.5)
            assert not result, "a claim must wait for the open write transaction, not read around it"
            holder.execute(text("COMMIT"))
            t.join(60)
            assert result == [second]
    finally:
        holder.rollback()
        holder.close()
    with get_sessionmaker(url)() as db:
        assert db.get(Job, second).worker == "second"  # type: ignore[union-attr]
