"""Regression found by benchmarks/api_load.py: the once-a-minute `last_used_at` touch of a bearer
token must not leave the request holding a write lock (SQLite) or row lock (PostgreSQL) while its
handler runs. It did: 50 clients sharing one token queued behind each other's handlers at every minute
mark until SQLAlchemy's 30 s pool timeout turned them into 500s."""

from __future__ import annotations

import datetime as dt

from sqlalchemy import func, select, text
from xcski.store import accounts
from xcski.store.db import get_engine, get_sessionmaker, session_scope
from xcski.store.models import ApiToken, Coach, utcnow


def test_token_touch_is_written_once_and_leaves_no_lock_behind(settings) -> None:
    url = settings.database_url
    stale = utcnow() - dt.timedelta(minutes=5)
    with session_scope(url) as db:
        coach = db.scalar(select(Coach))
        assert coach is not None
        token, secret = accounts.issue_token(db, coach, "personal", "load", None)
        token.last_used_at = stale
        db.flush()
        token_id = token.id
    request_db = get_sessionmaker(url)()
    try:
        assert accounts.resolve_token(request_db, secret) is not None
        # The request goes on reading (this would autoflush a pending touch and take the lock) ...
        assert request_db.scalar(select(func.count()).select_from(Coach)) == 1
        # ... while another writer must get the token row at once, without waiting for the request.
        with get_engine(url).connect() as other:
            if other.dialect.name == "sqlite":
                other.execute(text("PRAGMA busy_timeout=0"))  # fail at once instead of waiting
                other.execute(text("BEGIN IMMEDIATE"))
            else:
                other.execute(text("SET lock_timeout = '1s'"))
            other.execute(
                text("UPDATE api_tokens SET name = 'other writer' WHERE id = :id"), {"id": token_id}
            )
            other.rollback()
        # A second request with the same token within the minute writes nothing.
        assert accounts.resolve_token(request_db, secret) is not None
        assert not request_db.dirty
    finally:
        request_db.close()
    with session_scope(url) as db:
        touched = db.get(ApiToken, token_id)
        assert touched is not None and touched.last_used_at is not None and touched.last_used_at > stale
