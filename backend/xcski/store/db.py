"""Engine and session factory; SQLite gets WAL and foreign keys (DESIGN.md, data model).

SQLite lets one connection write at a time. Left to SQLite's busy handler, writers of one process
queued inside ``flush()`` polling for the lock (sleeps of up to 100 ms each) while the connection
holding it waited for its own commit to be scheduled, and 20 concurrent writers answered "database
is locked" after the 30 s busy timeout (issue #16). So each process lets one connection write at a
time: the first write statement of a transaction takes this process's writer lock (a plain
``threading.Lock``, fair enough and without polling) and the connection's return to the pool, after its
commit or rollback, gives it back. Across processes (the second web process, job workers) the busy
handler still decides, but it then waits for at most one short transaction per process.
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from contextlib import contextmanager
from functools import lru_cache
from typing import Any, TypeVar

from sqlalchemy import Engine, create_engine, event, text
from sqlalchemy.exc import OperationalError
from sqlalchemy.orm import ORMExecuteState, Session, sessionmaker

T = TypeVar("T")

# How long a statement waits for this process's other writer before giving up with an error.
WRITE_LOCK_TIMEOUT_S = 30.0
_HOLDS = "xcski_holds_write_lock"
# Statements that start or are part of a write transaction in SQLite (pysqlite opens the transaction
# itself before INSERT/UPDATE/DELETE/REPLACE; reads outside one run in autocommit mode).
_WRITE_VERBS = ("INSERT", "UPDATE", "DELETE", "REPLACE", "CREATE", "DROP", "ALTER", "SAVEPOINT", "BEGIN")


class WriterBusy(OperationalError):
    """The process's writer lock was not free within WRITE_LOCK_TIMEOUT_S (the API answers 503)."""

    def __init__(self) -> None:
        super().__init__(
            "another write of this server process did not finish in time", None, Exception("writer busy")
        )


def _is_write(statement: str) -> bool:
    return statement.lstrip()[:9].upper().startswith(_WRITE_VERBS)


def _install_sqlite_writer_lock(engine: Engine) -> threading.Lock:
    lock = threading.Lock()
    engine.xcski_writer_lock = lock  # type: ignore[attr-defined]  # for tests and diagnostics

    @event.listens_for(engine, "before_cursor_execute")
    def _take(conn: Any, _cursor: Any, statement: str, *_args: Any) -> None:
        if conn.info.get(_HOLDS) or not _is_write(statement):
            return
        if not lock.acquire(timeout=WRITE_LOCK_TIMEOUT_S):
            raise WriterBusy()
        conn.info[_HOLDS] = True

    @event.listens_for(engine, "after_cursor_execute")
    def _ended(conn: Any, *_args: Any) -> None:
        # A transaction ended by a statement (COMMIT/ROLLBACK sent as SQL, or DDL that SQLite runs
        # outside a transaction) frees the lock at once, not only when the connection goes back.
        if conn.info.get(_HOLDS) and not conn.connection.dbapi_connection.in_transaction:
            conn.info.pop(_HOLDS)
            lock.release()

    def _give_back(_dbapi_conn: Any, record: Any, *_args: Any) -> None:
        # The pool's checkin comes after the commit or rollback (and resets an unfinished transaction
        # first), so the lock is free again only once the write is on disk or undone.
        if record is not None and record.info.pop(_HOLDS, False):
            lock.release()

    event.listen(engine, "checkin", _give_back)
    event.listen(engine, "close", _give_back)
    event.listen(engine, "invalidate", _give_back)
    return lock


def _sqlite_pragmas(dbapi_connection: Any, _record: Any) -> None:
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
        _install_sqlite_writer_lock(engine)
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


def write_lock(session: Session, key: int) -> None:
    """Serialise this transaction with every other one that takes the same lock, until it ends.

    SQLite: the database's write lock itself, taken before the transaction reads (``BEGIN
    IMMEDIATE``), so a check and the write it decides are one step for every process; a transaction
    that has already written holds it anyway. PostgreSQL: a transaction-scoped advisory lock on
    ``key`` (other keys do not wait).
    """
    if not _sqlite_write_lock(session):
        session.execute(text("SELECT pg_advisory_xact_lock(:key)"), {"key": key})


def _sqlite_write_lock(session: Session) -> bool:
    """On SQLite, take the database's write lock for this transaction now; False on PostgreSQL."""
    bind = session.connection()
    if bind.dialect.name != "sqlite":
        return False
    if not bind.connection.dbapi_connection.in_transaction:  # type: ignore[union-attr]  # sqlite3 has it
        session.execute(text("BEGIN IMMEDIATE"))
    return True


def get_for_update(session: Session, model: type[T], key: int) -> T | None:
    """The row, locked until the transaction ends, so a check on it and the write it decides are one
    step. PostgreSQL: a row lock (``FOR UPDATE``). SQLite has no row locks and the driver runs a
    plain read outside any transaction, so another process's commit between this read and the write
    would be overwritten (a run's progress write undoing a server stop's re-queue): the database's
    write lock is taken before the read (``BEGIN IMMEDIATE``)."""
    _sqlite_write_lock(session)
    return session.get(model, key, with_for_update=True)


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
