"""Engine and session factory; SQLite gets WAL and foreign keys (DESIGN.md, data model)."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from functools import lru_cache

from sqlalchemy import Engine, create_engine, event
from sqlalchemy.orm import ORMExecuteState, Session, sessionmaker


def _sqlite_pragmas(dbapi_connection, _record) -> None:  # type: ignore[no-untyped-def]
    cursor = dbapi_connection.cursor()
    cursor.execute("PRAGMA journal_mode=WAL")
    cursor.execute("PRAGMA foreign_keys=ON")
    # Readers and the job workers share the file: wait for a lock instead of failing at once.
    cursor.execute("PRAGMA busy_timeout=30000")
    cursor.execute("PRAGMA synchronous=NORMAL")
    cursor.close()


@lru_cache(maxsize=8)
def get_engine(url: str) -> Engine:
    if url.startswith("sqlite"):
        # Pool sized for the server's request threads (40) plus the dispatcher; SQLite connections are cheap.
        engine = create_engine(
            url, connect_args={"check_same_thread": False, "timeout": 30}, pool_size=20, max_overflow=30
        )
        event.listen(engine, "connect", _sqlite_pragmas)
    else:
        engine = create_engine(url, pool_pre_ping=True, pool_size=10, max_overflow=20)
    return engine


@lru_cache(maxsize=8)
def get_sessionmaker(url: str) -> sessionmaker[Session]:
    factory = sessionmaker(bind=get_engine(url), expire_on_commit=False)
    # session.info["wrote"]: whether the open transaction changed anything (see has_writes).
    event.listen(factory, "after_flush", _flushed)
    event.listen(factory, "do_orm_execute", _executed)
    event.listen(factory, "after_commit", _ended)
    event.listen(factory, "after_rollback", _ended)
    return factory


def _flushed(session: Session, _ctx: object) -> None:
    session.info["wrote"] = True


def _executed(state: ORMExecuteState) -> None:
    if not state.is_select:  # DML, DDL or text(): counted as a write
        state.session.info["wrote"] = True


def _ended(session: Session) -> None:
    session.info["wrote"] = False


def has_writes(session: Session) -> bool:
    """True when the session has pending changes or its transaction wrote (a commit may then wait
    for SQLite's write lock or PostgreSQL's WAL flush); False for a read-only unit of work."""
    return bool(session.info.get("wrote") or session.new or session.dirty or session.deleted)


@contextmanager
def session_scope(url: str) -> Iterator[Session]:
    """A unit of work: commit on success, roll back on any error."""
    session = get_sessionmaker(url)()
    try:
        yield session
        session.commit()
    except BaseException:
        session.rollback()
        raise
    finally:
        session.close()
