"""The fast read path (benchmarks/api_load.py): cached principals that still honour every revocation,
read-only units of work, SQL-side paging of jobs, ETag revalidation of results, and job workers
that yield the CPU to the web server."""

from __future__ import annotations

import datetime as dt
import os
import subprocess
import sys
import threading
import time

import psutil
from sqlalchemy import select, update
from xcski.api.cache import AnswerCache
from xcski.jobs.executors import JOB_NICENESS, ORPHAN_CHECK_S, make_local_pool
from xcski.shared_counters import SharedCounters
from xcski.store import accounts
from xcski.store.db import get_sessionmaker, has_writes, session_scope
from xcski.store.models import Athlete, Job, Team

from ..support import login


def _coach(client, admin_headers, email: str, role: str) -> dict:  # type: ignore[no-untyped-def]
    r = client.post(
        "/api/v1/coaches",
        json={"email": email, "name": email, "password": "a coach password", "role": role},
        headers=admin_headers,
    )
    assert r.status_code == 201, r.text
    return r.json()


def test_deactivation_and_demotion_apply_to_the_next_request(client, admin_headers) -> None:
    coach = _coach(client, admin_headers, "c@example.org", "coach")
    h = login(client, "c@example.org", "a coach password")
    assert client.get("/api/v1/athletes", headers=h).status_code == 200  # principal now cached
    assert client.post("/api/v1/athletes", json={"name": "A"}, headers=h).status_code == 201
    r = client.patch(f"/api/v1/coaches/{coach['id']}", json={"role": "viewer"}, headers=admin_headers)
    assert r.status_code == 200
    assert client.post("/api/v1/athletes", json={"name": "B"}, headers=h).status_code == 403
    client.patch(f"/api/v1/coaches/{coach['id']}", json={"active": False}, headers=admin_headers)
    assert client.get("/api/v1/athletes", headers=h).status_code == 401
    assert client.get("/api/v1/auth/me", headers=admin_headers).status_code == 200


def test_a_cached_principal_is_refused_once_its_token_expires(settings) -> None:
    with session_scope(settings.database_url) as db:
        coach = db.scalar(select(accounts.Coach))
        _, secret = accounts.issue_token(db, coach, "personal", "short", dt.timedelta(seconds=0.6))
    with session_scope(settings.database_url) as db:
        found = accounts.resolve_token(db, secret)
    assert found is not None
    accounts.remember_principal(secret, found, accounts.principal_epoch())
    assert accounts.cached_principal(secret) == found
    time.sleep(0.8)  # still within PRINCIPAL_TTL_S of the look-up, but past the token's expiry
    assert accounts.PRINCIPAL_TTL_S > 0.8
    assert accounts.cached_principal(secret) is None
    with session_scope(settings.database_url) as db:
        assert accounts.resolve_token(db, secret) is None


def test_a_principal_resolved_across_an_auth_change_is_not_trusted(settings, tmp_path) -> None:
    """Another process commits a logout while this one resolves the token: what this one read may
    predate the change, so remembering it under the epoch read before the look-up makes it a miss."""
    epoch_file = tmp_path / "shared" / "principals.epoch"
    accounts.share_principal_changes(epoch_file)
    with session_scope(settings.database_url) as db:
        coach = db.scalar(select(accounts.Coach))
        _, secret = accounts.issue_token(db, coach, "personal", "racy", None)
    before = accounts.principal_epoch()
    with session_scope(settings.database_url) as db:
        found = accounts.resolve_token(db, secret)
    assert found is not None
    SharedCounters(epoch_file, 1).increment(0)  # the other process's commit, through its own mapping
    assert accounts.principal_epoch() == before + 1
    accounts.remember_principal(secret, found, before)
    assert accounts.cached_principal(secret) is None
    accounts.remember_principal(secret, found, accounts.principal_epoch())
    assert accounts.cached_principal(secret) == found


def test_has_writes_tells_a_read_only_unit_of_work(settings) -> None:
    db = get_sessionmaker(settings.database_url)()
    try:
        db.scalar(select(Team.id))
        assert not has_writes(db)
        team = db.scalar(select(Team))
        athlete = Athlete(team_id=team.id, name="W")
        db.add(athlete)
        assert has_writes(db)  # pending
        db.flush()
        assert has_writes(db)  # flushed, not committed
        db.commit()
        assert not has_writes(db)
        db.execute(update(Athlete).where(Athlete.id == athlete.id).values(notes="core"))
        assert has_writes(db)  # a Core UPDATE counts too
        db.rollback()
        assert not has_writes(db)
    finally:
        db.close()


def test_job_list_pages_in_sql_and_filters_by_recording(client, admin_headers, settings) -> None:
    with session_scope(settings.database_url) as db:
        team = db.scalar(select(Team))
        for k in range(7):
            db.add(
                Job(
                    team_id=team.id,
                    kind="selftest",
                    status="succeeded",
                    trial_ids=[k % 3 + 100],
                    log="x" * 1000,
                    result_summary={"k": k},
                )
            )
    page = client.get("/api/v1/jobs?limit=3&offset=2", headers=admin_headers).json()
    assert page["total"] == 7 and page["limit"] == 3 and page["offset"] == 2
    assert [j["result_summary"]["k"] for j in page["items"]] == [4, 3, 2]  # newest first
    assert all("log" not in j for j in page["items"])
    by_trial = client.get("/api/v1/jobs?trial_id=101&limit=2", headers=admin_headers).json()
    assert by_trial["total"] == 2 and [j["result_summary"]["k"] for j in by_trial["items"]] == [4, 1]


def test_job_result_is_revalidated_by_etag(client, admin_headers, settings) -> None:
    with session_scope(settings.database_url) as db:
        team = db.scalar(select(Team))
        job = Job(
            team_id=team.id,
            kind="selftest",
            status="succeeded",
            attempts=1,
            finished_at=dt.datetime(2026, 1, 5, 10, 0),
            result_summary={"max_error": 1e-5, "name": "Åsa"},
        )
        db.add(job)
        db.flush()
        job_id = job.id
    r = client.get(f"/api/v1/jobs/{job_id}/result", headers=admin_headers)
    assert r.status_code == 200 and r.json() == {"max_error": 1e-5, "name": "Åsa"}
    etag = r.headers["etag"]
    again = client.get(f"/api/v1/jobs/{job_id}/result", headers={**admin_headers, "If-None-Match": etag})
    assert again.status_code == 304 and again.content == b""
    # Another team's coach gets a 404 whatever ETag it sends, never a 304 that confirms the job.
    with session_scope(settings.database_url) as db:
        other = accounts.create_team(db, "Other team")
        accounts.create_coach(db, other, "o@example.org", "O", "other password", "admin")
    h_other = login(client, "o@example.org", "other password")
    stranger = client.get(f"/api/v1/jobs/{job_id}/result", headers={**h_other, "If-None-Match": etag})
    assert stranger.status_code == 404


def test_local_pool_workers_run_at_lower_priority() -> None:
    pool = make_local_pool(1)
    try:
        worker_nice = pool.submit(os.nice, 0).result(timeout=60)
    finally:
        pool.shutdown()
    assert worker_nice == min(19, os.nice(0) + JOB_NICENESS)


def test_a_pool_worker_exits_when_its_server_dies() -> None:
    # The parent dies without shutting its pool down (SIGKILL, or a pool rebuilt during shutdown).
    script = (
        "import os\n"
        "from xcski.jobs.executors import make_local_pool\n"
        "pool = make_local_pool(1)\n"
        "print(pool.submit(os.getpid).result(timeout=60), flush=True)\n"
        "os._exit(0)\n"
    )
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    worker = int(out.stdout.split()[0])

    def alive() -> bool:
        try:
            return psutil.Process(worker).status() != psutil.STATUS_ZOMBIE
        except psutil.NoSuchProcess:
            return False

    deadline = time.monotonic() + 10 * ORPHAN_CHECK_S
    while alive() and time.monotonic() < deadline:
        time.sleep(0.1)
    still = alive()
    if still:
        psutil.Process(worker).kill()
    assert not still, "the orphaned pool worker kept running"


def test_a_cold_answer_is_built_once_however_many_threads_ask() -> None:
    cache = AnswerCache(maxsize=4)
    builds: list[int] = []

    def build() -> bytes:
        builds.append(1)
        time.sleep(0.2)
        return b"answer"

    got: list[bytes] = []
    threads = [threading.Thread(target=lambda: got.append(cache.get_or_build("k", build))) for _ in range(8)]
    for t in threads:
        t.start()
    t0 = time.monotonic()
    assert cache.get_or_build("other", lambda: b"fast") == b"fast"  # another key does not wait
    assert time.monotonic() - t0 < 0.15
    for t in threads:
        t.join()
    assert got == [b"answer"] * 8 and len(builds) == 1
    for k in range(5):  # bounded: the oldest key is evicted
        cache.get_or_build(("n", k), lambda: b"")
    assert cache.get_or_build("k", lambda: b"rebuilt") == b"rebuilt"


def test_server_start_up_freezes_its_heap_for_the_collector(settings) -> None:
    import gc

    from fastapi.testclient import TestClient
    from xcski.api.app import GC_THRESHOLDS, create_app

    before = gc.get_threshold()
    try:
        with TestClient(create_app(settings, start_dispatcher=False)):
            assert gc.get_freeze_count() > 100_000  # numpy, SQLAlchemy, plotly, ... out of full collections
            assert gc.get_threshold() == GC_THRESHOLDS
    finally:
        gc.unfreeze()
        gc.set_threshold(*before)
