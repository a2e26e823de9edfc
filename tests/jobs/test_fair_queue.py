"""Fair scheduling across teams (jobs.queue.fair_order), on real job rows in the real database: a
team that queued many long jobs first does not make the other teams wait for all of them."""

from __future__ import annotations

from sqlalchemy import select, update
from xcski.jobs import queue
from xcski.store import accounts
from xcski.store.db import get_sessionmaker
from xcski.store.models import Job, utcnow


def _queue_jobs(url: str) -> dict[str, list[int]]:
    """Team A queues three self-tests, then B and C one each (ids in that order)."""
    with get_sessionmaker(url)() as db:
        teams = {name: accounts.create_team(db, f"team {name}") for name in "ABC"}
        ids: dict[str, list[int]] = {}
        for name, n in (("A", 3), ("B", 1), ("C", 1)):
            jobs = [Job(team_id=teams[name].id, kind="selftest", params={"seconds": 600}) for _ in range(n)]
            db.add_all(jobs)
            db.flush()
            ids[name] = [j.id for j in jobs]
        db.commit()
        return ids


def _claim(url: str) -> int:
    with get_sessionmaker(url)() as db:
        got = queue.claim_next(db, "test-worker")
        assert got is not None
        return got[0]


def _finish(url: str, job_id: int) -> None:
    with get_sessionmaker(url)() as db:
        db.execute(update(Job).where(Job.id == job_id).values(status="succeeded", finished_at=utcnow()))
        db.commit()


def test_one_worker_takes_the_teams_in_turn(settings) -> None:
    url = settings.database_url
    ids = _queue_jobs(url)
    order = []
    for _ in range(5):
        job_id = _claim(url)
        order.append(job_id)
        _finish(url, job_id)
    a, b, c = ids["A"], ids["B"], ids["C"]
    # Oldest first would have been A1 A2 A3 B1 C1: B and C waiting 1800 s behind A's self-tests.
    assert order == [a[0], b[0], c[0], a[1], a[2]]
    with get_sessionmaker(url)() as db:
        assert queue.claim_next(db, "test-worker") is None


def test_free_workers_go_first_to_the_teams_with_nothing_running(settings) -> None:
    url = settings.database_url
    ids = _queue_jobs(url)
    running = [_claim(url) for _ in range(3)]  # three workers, all three jobs still running
    assert running == [ids["A"][0], ids["B"][0], ids["C"][0]]
    # B's job ends; A has one running and C one: the next job is A's second, the only team waiting.
    _finish(url, ids["B"][0])
    assert _claim(url) == ids["A"][1]
    # A now has two running, C one, and only A is waiting.
    assert _claim(url) == ids["A"][2]


def test_a_team_queueing_later_goes_before_a_busy_team(settings) -> None:
    url = settings.database_url
    ids = _queue_jobs(url)
    first = _claim(url)
    assert first == ids["A"][0]
    with get_sessionmaker(url)() as db:
        team_d = accounts.create_team(db, "team D")
        late = Job(team_id=team_d.id, kind="selftest")
        db.add(late)
        db.commit()
        late_id = late.id
    # A has a job running; B, C and D none: B and C (waiting longer) and then D come before A's next.
    assert [_claim(url) for _ in range(3)] == [ids["B"][0], ids["C"][0], late_id]
    assert _claim(url) == ids["A"][1]
    with get_sessionmaker(url)() as db:
        statuses = dict(db.execute(select(Job.id, Job.status)).all())
    assert statuses[ids["A"][2]] == "queued"
