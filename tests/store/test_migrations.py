"""Alembic migrations on a real SQLite file (and, for the data migrations, on PostgreSQL under
scripts/with-postgres.sh): upgrade from empty, downgrade step by step, upgrade again."""

from __future__ import annotations

import datetime as dt
import os

import pytest
from sqlalchemy import column, inspect, select, table, text
from xcski.jobs import queue
from xcski.store import migrate
from xcski.store.db import get_engine, get_sessionmaker
from xcski.store.models import Base


def test_upgrade_downgrade_upgrade(tmp_path) -> None:
    url = f"sqlite:///{tmp_path / 'm.db'}"
    migrate.upgrade(url)
    engine = get_engine(url)
    tables = set(inspect(engine).get_table_names())
    assert set(Base.metadata.tables) <= tables
    assert migrate.current_revision(url) == migrate.head_revision(url)
    with engine.connect() as conn:
        assert conn.execute(text("PRAGMA journal_mode")).scalar() == "wal"
        assert conn.execute(text("PRAGMA foreign_keys")).scalar() == 1

    migrate.downgrade(url, "-1")
    assert migrate.current_revision(url) == "0005"
    assert not {"session_id", "athlete_id"} & {c["name"] for c in inspect(engine).get_columns("jobs")}
    assert _autoincrement_tables(engine) == set(Base.metadata.tables)

    migrate.downgrade(url, "-1")
    assert migrate.current_revision(url) == "0004"
    uniques = inspect(engine).get_unique_constraints("coaches")
    assert {tuple(u["column_names"]) for u in uniques} == {("email",)}

    migrate.downgrade(url, "-1")
    assert migrate.current_revision(url) == "0003"
    assert _autoincrement_tables(engine) == set()

    migrate.downgrade(url, "-1")
    inspector = inspect(engine)
    assert "run_number" not in {c["name"] for c in inspector.get_columns("jobs")}
    assert migrate.current_revision(url) == "0002"

    migrate.downgrade(url, "-1")
    inspector.clear_cache()
    assert "login_attempts" not in inspector.get_table_names()
    assert "jobs" in inspector.get_table_names()
    assert migrate.current_revision(url) == "0001"

    migrate.downgrade(url, "base")
    inspector.clear_cache()
    assert set(inspect(engine).get_table_names()) <= {"alembic_version"}
    migrate.upgrade(url)
    assert set(Base.metadata.tables) <= set(inspect(engine).get_table_names())
    assert _autoincrement_tables(engine) == set(Base.metadata.tables)


def _autoincrement_tables(engine) -> set[str]:  # type: ignore[no-untyped-def]
    with engine.connect() as conn:
        rows = conn.execute(text("SELECT name, sql FROM sqlite_master WHERE type = 'table'")).all()
    return {name for name, sql in rows if "AUTOINCREMENT" in sql.upper()}


def test_models_and_migrations_agree(tmp_path) -> None:
    """Autogenerate against the migrated schema finds nothing to change."""
    from alembic.autogenerate import compare_metadata
    from alembic.runtime.migration import MigrationContext

    url = f"sqlite:///{tmp_path / 'n.db'}"
    migrate.upgrade(url)
    with get_engine(url).connect() as conn:
        diff = compare_metadata(MigrationContext.configure(conn), Base.metadata)
    assert diff == []


def _empty_database(tmp_path) -> str:  # type: ignore[no-untyped-def]
    url = os.environ.get("XCSKI_TEST_DATABASE_URL")
    if not url:
        return f"sqlite:///{tmp_path / 'jobs.db'}"
    with get_engine(url).begin() as conn:  # a clean schema on the shared server database
        conn.execute(text("DROP SCHEMA public CASCADE"))
        conn.execute(text("CREATE SCHEMA public"))
    return url


def test_0003_numbers_the_runs_of_existing_jobs(tmp_path) -> None:
    """A database made at 0002 with jobs in it: each job's run number continues from its attempts
    (its result files so far are {job}-{attempt}.npz), so the next claim names a new file."""
    url = _empty_database(tmp_path)
    migrate.upgrade(url, "0002")
    engine = get_engine(url)
    # (status, attempts) as the code before 0003 left them
    rows = {
        "queued, never run": ("queued", 0),
        "re-queued after a crash": ("queued", 1),
        "running its second attempt": ("running", 2),
        "succeeded at the third": ("succeeded", 3),
    }
    with engine.begin() as conn:
        now = "2026-12-13 08:00:00"
        conn.execute(text("INSERT INTO teams (id, name, created_at) VALUES (1, 'T', :now)"), {"now": now})
        for job_id, (status, attempts) in enumerate(rows.values(), start=1):
            artifact = f"{job_id}-{attempts}.npz" if status == "succeeded" else None
            conn.execute(
                text(
                    "INSERT INTO jobs (id, team_id, kind, params, trial_ids, status, cancel_requested,"
                    " progress, stage, log, attempts, created_at, result_artifact) VALUES (:id, 1,"
                    " 'selftest', '{}', '[]', :status, false, 0, :status, '', :attempts, :now, :artifact)"
                ),
                {"id": job_id, "status": status, "attempts": attempts, "now": now, "artifact": artifact},
            )
    migrate.upgrade(url)
    with engine.connect() as conn:
        got = conn.execute(text("SELECT id, status, attempts, run_number FROM jobs ORDER BY id")).all()
    assert [tuple(r) for r in got] == [
        (job_id, status, attempts, attempts) for job_id, (status, attempts) in enumerate(rows.values(), 1)
    ]
    with get_sessionmaker(url)() as db:
        assert queue.claim(db, 2, "after-upgrade") == 2  # the re-queued job's second run
    # A row inserted without the column (code from before 0003 on another host) gets 0.
    with engine.begin() as conn:
        conn.execute(
            text(
                "INSERT INTO jobs (id, team_id, kind, params, trial_ids, status, cancel_requested,"
                " progress, stage, log, attempts, created_at) VALUES (9, 1, 'selftest', '{}', '[]',"
                " 'queued', false, 0, 'queued', '', 0, '2026-12-13 09:00:00')"
            )
        )
        assert conn.execute(text("SELECT run_number FROM jobs WHERE id = 9")).scalar() == 0

    migrate.downgrade(url, "0002")
    inspector = inspect(engine)
    assert "run_number" not in {c["name"] for c in inspector.get_columns("jobs")}
    with engine.connect() as conn:
        assert conn.execute(text("SELECT count(*) FROM jobs")).scalar() == len(rows) + 1
    migrate.upgrade(url)
    assert migrate.current_revision(url) == migrate.head_revision(url)


def test_0006_gives_existing_jobs_the_session_and_athlete_of_their_recordings(tmp_path) -> None:
    """A database at 0005: a job whose recordings are all of one session gets that session and its
    athlete; recordings of two sessions of one athlete give the athlete only; two athletes, or no
    recording, give neither."""
    url = _empty_database(tmp_path)
    migrate.upgrade(url, "0005")
    engine = get_engine(url)
    now = "2026-12-20 08:00:00"
    with engine.begin() as conn:
        conn.execute(text("INSERT INTO teams (id, name, created_at) VALUES (1, 'T', :now)"), {"now": now})
        for athlete in (1, 2):
            conn.execute(
                text(
                    "INSERT INTO athletes (id, team_id, name, notes, created_at)"
                    " VALUES (:a, 1, 'A', '', :now)"
                ),
                {"a": athlete, "now": now},
            )
        # sessions 10, 11 of athlete 1, session 20 of athlete 2; one recording each (id = session + 100)
        for session, athlete in ((10, 1), (11, 1), (20, 2)):
            conn.execute(
                text(
                    "INSERT INTO training_sessions (id, athlete_id, date, place, technique, notes,"
                    " created_at) VALUES (:s, :a, '2026-12-01', '', 'skating', '', :now)"
                ),
                {"s": session, "a": athlete, "now": now},
            )
            conn.execute(
                text(
                    "INSERT INTO trials (id, session_id, kind, original_name, sha256, size_bytes, meta,"
                    " storage_key, label, created_at)"
                    " VALUES (:t, :s, 'c3d', 'x.c3d', '', 1, '{}', :k, '', :now)"
                ),
                {"t": session + 100, "s": session, "k": f"k{session}", "now": now},
            )
        jobs = {1: "[110]", 2: "[110, 111]", 3: "[111, 120]", 4: "[]", 5: "[999]"}
        for job_id, trial_ids in jobs.items():
            conn.execute(
                text(
                    "INSERT INTO jobs (id, team_id, kind, params, trial_ids, status, cancel_requested,"
                    " progress, stage, log, attempts, run_number, created_at) VALUES (:id, 1, 'selftest',"
                    " '{}', :trials, 'succeeded', false, 1, 'done', '', 1, 1, :now)"
                ),
                {"id": job_id, "trials": trial_ids, "now": now},
            )
    migrate.upgrade(url)
    with engine.connect() as conn:
        got = conn.execute(text("SELECT id, session_id, athlete_id FROM jobs ORDER BY id")).all()
    assert [tuple(r) for r in got] == [
        (1, 10, 1),
        (2, None, 1),
        (3, None, None),
        (4, None, None),
        (5, None, None),
    ]


@pytest.mark.skipif(not os.environ.get("XCSKI_TEST_DATABASE_URL"), reason="PostgreSQL pass only")
def test_models_and_migrations_agree_on_postgresql(tmp_path) -> None:
    from alembic.autogenerate import compare_metadata
    from alembic.runtime.migration import MigrationContext

    url = _empty_database(tmp_path)
    migrate.upgrade(url)
    with get_engine(url).connect() as conn:
        diff = compare_metadata(MigrationContext.configure(conn), Base.metadata)
    assert diff == []


def test_0004_keeps_every_row_and_a_deleted_baseline_id_is_never_handed_out_again(tmp_path) -> None:
    """A database at 0003 with one row in every table, chained by foreign keys: rebuilding the
    tables for AUTOINCREMENT keeps them all (no cascade from dropping a parent). Afterwards the
    newest baseline, deleted, leaves its id unused: the next baseline, of another team, gets a new one
    (before 0004 SQLite handed it out again)."""
    from xcski.store.models import (
        ApiToken,
        Athlete,
        Baseline,
        Coach,
        Comparison,
        Job,
        LoginAttempt,
        Team,
        TrainingSession,
        Trial,
    )

    url = _empty_database(tmp_path)
    migrate.upgrade(url, "0003")
    with get_sessionmaker(url)() as db:
        team = Team(name="A")
        coach = Coach(team=team, email="a@example.org", name="A", password_hash="x")
        db.add_all([team, coach, ApiToken(coach=coach, token_hash="h", prefix="p")])
        db.flush()
        # the athletes and jobs tables as they were at 0003 (the model has later columns)
        now = dt.datetime(2026, 12, 1, 8)
        athletes_0003 = table(
            "athletes", column("id"), column("team_id"), column("name"), column("notes"), column("created_at")
        )
        athlete_id = db.execute(
            athletes_0003.insert()
            .values(team_id=team.id, name="Ebba", notes="", created_at=now)
            .returning(athletes_0003.c.id)
        ).scalar_one()
        session = TrainingSession(athlete_id=athlete_id, date=dt.date(2026, 12, 1))
        db.add(session)
        db.flush()
        trial = Trial(
            session_id=session.id,
            kind="imu",
            original_name="a.csv",
            sha256="0" * 64,
            size_bytes=1,
            storage_key="k",
        )
        jobs_0003 = Job.__table__
        job_id = db.execute(
            jobs_0003.insert().values(team_id=team.id, kind="selftest").returning(jobs_0003.c.id)
        ).scalar_one()
        db.add_all([trial, LoginAttempt(email="a@example.org", address="127.0.0.1")])
        db.flush()
        baseline = Baseline(athlete_id=athlete_id, signal="knee", job_id=job_id)
        db.add(baseline)
        db.flush()
        db.add(Comparison(trial_id=trial.id, baseline_id=baseline.id, distance=1.0, job_id=job_id))
        db.commit()
    before = _row_counts(url)
    assert set(before.values()) == {1}

    migrate.upgrade(url)
    assert _row_counts(url) == before
    with get_sessionmaker(url)() as db:
        newest = db.scalars(select(Baseline).order_by(Baseline.id.desc())).first()
        assert newest is not None
        deleted_id = newest.id
        db.delete(newest)
        db.commit()
        other = Team(name="B")
        db.add(other)
        db.flush()
        their_athlete = Athlete(team_id=other.id, name="Frida")
        db.add(their_athlete)
        db.flush()
        theirs = Baseline(athlete_id=their_athlete.id, signal="knee")
        db.add(theirs)
        db.commit()
        assert theirs.id > deleted_id


def _row_counts(url: str) -> dict[str, int]:
    with get_engine(url).connect() as conn:
        return {
            name: conn.execute(text(f"SELECT count(*) FROM {name}")).scalar_one()
            for name in Base.metadata.tables
        }
