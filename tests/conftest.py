"""Shared pytest fixtures: where the repo and the real external recordings live."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
# ../shared sits beside the checkout (for developers and CI, never shipped to users).
SHARED = REPO.parent / "shared"
EXTERNAL = SHARED / "data" / "external"
THESIS = SHARED / "seed" / "thesis.txt"


def pytest_configure(config: pytest.Config) -> None:
    """Under pytest-xdist each worker process gets its own PostgreSQL database.

    The tests of a PostgreSQL pass each start from a clean schema of one shared database; two workers
    on one database would drop each other's tables. So worker gw1 uses `xcski_test_gw1`, created on
    the same throw-away cluster (scripts/with-postgres.sh) the first time it is needed.
    """
    worker = os.environ.get("PYTEST_XDIST_WORKER")
    url = os.environ.get("XCSKI_TEST_DATABASE_URL")
    if worker and url:
        os.environ["XCSKI_TEST_DATABASE_URL"] = _worker_database(url, worker)


def _worker_database(url: str, worker: str) -> str:
    from sqlalchemy import create_engine, make_url, text

    base = make_url(url)
    name = f"{base.database}_{worker}"
    engine = create_engine(base, isolation_level="AUTOCOMMIT")
    try:
        with engine.connect() as conn:
            exists = conn.scalar(text("SELECT 1 FROM pg_database WHERE datname = :n"), {"n": name})
            if not exists:
                conn.execute(text(f'CREATE DATABASE "{name}"'))
    finally:
        engine.dispose()
    return base.set(database=name).render_as_string(hide_password=False)


@pytest.fixture(scope="session")
def external_dir() -> Path:
    """Folder of real third-party recordings (each subfolder has a SOURCE.md)."""
    if not EXTERNAL.is_dir():
        pytest.fail(f"real recordings expected at {EXTERNAL} (../shared beside the checkout)")
    return EXTERNAL


@pytest.fixture()
def settings(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):  # type: ignore[no-untyped-def]
    """Settings for a fresh data folder with a real SQLite file (or XCSKI_TEST_DATABASE_URL)."""
    import os

    from xcski.settings import load_settings
    from xcski.store.bootstrap import ensure_database, ensure_first_admin

    from .support import ADMIN_EMAIL, ADMIN_PASSWORD, reset_database

    monkeypatch.setenv("XCSKI_DATA_DIR", str(tmp_path / "data"))
    monkeypatch.setenv("XCSKI_ADMIN_EMAIL", ADMIN_EMAIL)
    monkeypatch.setenv("XCSKI_ADMIN_PASSWORD", ADMIN_PASSWORD)
    monkeypatch.setenv("XCSKI_WORKERS", "1")
    if os.environ.get("XCSKI_TEST_DATABASE_URL"):
        monkeypatch.setenv("XCSKI_DATABASE_URL", os.environ["XCSKI_TEST_DATABASE_URL"])
        reset_database(os.environ["XCSKI_TEST_DATABASE_URL"])
    else:
        monkeypatch.delenv("XCSKI_DATABASE_URL", raising=False)
    s = load_settings()
    ensure_database(s)
    ensure_first_admin(s)
    return s


@pytest.fixture()
def client(settings):  # type: ignore[no-untyped-def]
    from fastapi.testclient import TestClient
    from xcski.api.app import create_app

    with TestClient(create_app(settings)) as c:
        yield c


@pytest.fixture()
def admin_headers(client) -> dict[str, str]:  # type: ignore[no-untyped-def]
    from .support import login

    return login(client)
