"""Alembic migrations on a real SQLite file: upgrade from empty, downgrade one step, upgrade again."""

from __future__ import annotations

from sqlalchemy import inspect, text
from xcski.store import migrate
from xcski.store.db import get_engine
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
    inspector = inspect(engine)
    inspector.clear_cache()
    assert "login_attempts" not in inspector.get_table_names()
    assert "jobs" in inspector.get_table_names()
    assert migrate.current_revision(url) == "0001"

    migrate.downgrade(url, "base")
    inspector.clear_cache()
    assert set(inspect(engine).get_table_names()) <= {"alembic_version"}
    migrate.upgrade(url)
    assert set(Base.metadata.tables) <= set(inspect(engine).get_table_names())


def test_models_and_migrations_agree(tmp_path) -> None:
    """Autogenerate against the migrated schema finds nothing to change."""
    from alembic.autogenerate import compare_metadata
    from alembic.runtime.migration import MigrationContext

    url = f"sqlite:///{tmp_path / 'n.db'}"
    migrate.upgrade(url)
    with get_engine(url).connect() as conn:
        diff = compare_metadata(MigrationContext.configure(conn), Base.metadata)
    assert diff == []
