"""Request dependencies: database session, the authenticated principal, role checks, settings, and
team-scoped loaders of the objects a path names.

Handlers declare what they need with the ``Annotated`` aliases at the end of this module (``db:
DbSession``, ``principal: Writer``, ``athlete: AthleteDep``) instead of repeating ``Depends(...)``.
"""

from __future__ import annotations

import asyncio
import functools
import inspect
from collections.abc import AsyncIterator, Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Annotated, Any, TypeVar

from fastapi import Depends, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.routing import APIRoute
from sqlalchemy.orm import Session

from xcski.api import scoping
from xcski.api.errors import ApiError
from xcski.settings import Settings
from xcski.store.accounts import (
    CoachInfo,
    TokenInfo,
    cached_principal,
    principal_epoch,
    remember_principal,
    resolve_token,
)
from xcski.store.db import get_sessionmaker, has_writes
from xcski.store.models import Athlete, Baseline, Job, TrainingSession, Trial

T = TypeVar("T")


async def get_settings(request: Request) -> Settings:
    # async: it does no I/O, and a sync dependency would cost a threadpool round trip per request
    settings: Settings = request.app.state.settings
    return settings


def _commit_close(db: Session) -> None:
    try:
        db.commit()
    except BaseException:
        db.rollback()
        raise
    finally:
        db.close()


# Commits and rollbacks of request sessions run on threads of their own, not on the request threadpool.
# On SQLite a session that wrote holds its process's writer lock (store.db) until it commits; when the
# commit had to queue behind request threads that were themselves waiting for that lock, every thread
# of the pool waited for ever (measured: 20 writers, all four threads in flush()).
_ENDINGS = ThreadPoolExecutor(max_workers=4, thread_name_prefix="xcski-commit")


async def _end(finish: Callable[[Session], None], db: Session) -> None:
    await asyncio.get_running_loop().run_in_executor(_ENDINGS, finish, db)


async def get_db(request: Request) -> AsyncIterator[Session]:
    """The request's unit of work, committed before the response is sent (``scope="function"``).

    An async dependency so that a read costs no extra threadpool round trips (each ~0.2 ms of
    event-loop and thread hand-over, measured): creating the session does no I/O, and a session
    that wrote nothing is closed on the loop (returning its connection ends a read transaction,
    which never waits for a lock). A session with writes commits on a commit thread (``_ENDINGS``),
    because a commit may wait for another process's write lock or PostgreSQL's fsync.
    """
    db = get_sessionmaker(request.app.state.settings.database_url)()
    try:
        yield db
    except BaseException:
        if has_writes(db):
            await _end(_rollback_close, db)
        else:
            db.close()
        raise
    if has_writes(db):
        await _end(_commit_close, db)
    else:
        db.close()


def _rollback_close(db: Session) -> None:
    try:
        db.rollback()
    finally:
        db.close()


def _ends_its_writes(endpoint: Callable[..., Any]) -> Callable[..., Any]:
    """A sync handler that ends its sessions' transactions in its own thread: commit, or roll back
    the writes when it raised."""

    @functools.wraps(endpoint)
    def handler(*args: Any, **kwargs: Any) -> Any:
        sessions = [v for v in (*args, *kwargs.values()) if isinstance(v, Session)]
        try:
            result = endpoint(*args, **kwargs)
        except BaseException:
            for db in sessions:
                if has_writes(db):
                    db.rollback()
            raise
        for db in sessions:
            # Reads end here too: their connection goes back to the pool before the response waits
            # for its serialisation hop. On PostgreSQL, 35 requests per process each holding a
            # connection while queued for that hop emptied the pool (30) and stalled for its 30 s
            # timeout (benchmarks/api_load.py --writers 20). expire_on_commit=False keeps what was read.
            db.commit()
        return result

    # FastAPI reads the handler's signature for its parameters and response model; resolve the
    # string annotations here, against the handler's own module (the wrapper lives in this one).
    handler.__signature__ = inspect.signature(endpoint, eval_str=True)  # type: ignore[attr-defined]  # read by inspect
    return handler


class UnitOfWorkRoute(APIRoute):
    """Routes whose sync handlers end their transaction before the handler's thread is given back.

    FastAPI validates a sync handler's response on another threadpool hop, and the dependency's commit
    comes after that. On SQLite a session that has written holds its process's writer lock
    (store.db) until it commits; with every request thread waiting for that lock, the hop never got a
    thread and 20 concurrent writers stalled for the 30 s busy timeout (issue #16). Committing at the
    end of the handler keeps a write transaction within one thread's run, so a waiting thread always
    waits for a thread that is running.
    """

    def __init__(self, path: str, endpoint: Callable[..., Any], **kwargs: Any) -> None:
        if not inspect.iscoroutinefunction(endpoint):
            endpoint = _ends_its_writes(endpoint)
        super().__init__(path, endpoint, **kwargs)


@dataclass(frozen=True)
class Principal:
    coach: CoachInfo
    token: TokenInfo

    @property
    def team_id(self) -> int:
        return self.coach.team_id

    @property
    def role(self) -> str:
        return self.coach.role

    @property
    def can_write(self) -> bool:
        return self.coach.role in ("admin", "coach")


def _bearer(request: Request) -> str:
    header = request.headers.get("authorization", "")
    scheme, _, secret = header.partition(" ")
    if scheme.lower() != "bearer" or not secret.strip():
        raise ApiError(
            401, "sign in first: send 'Authorization: Bearer <token>'", headers={"WWW-Authenticate": "Bearer"}
        )
    return secret.strip()


def _resolve_and_end(db: Session, secret: str) -> tuple[TokenInfo, CoachInfo] | None:
    """Resolve the token and end that read at once, so the connection goes back to the pool while the
    request waits for a thread for its handler. Left open, PostgreSQL showed 40 connections "idle in
    transaction" after this SELECT whenever many requests missed the principal cache together; the
    pool (30 per process) ran dry and the request threads waited 30 s for connections held by
    requests that were waiting for those threads (benchmarks/api_load.py --writers 20)."""
    try:
        return resolve_token(db, secret)
    finally:
        db.commit()


async def current_principal(request: Request, db: Session = Depends(get_db, scope="function")) -> Principal:
    secret = _bearer(request)
    # Async with a short-lived cache (store.accounts.PRINCIPAL_TTL_S): a hit costs neither a query nor
    # a threadpool round trip; a miss resolves the token in the threadpool like any database call.
    found = cached_principal(secret)
    if found is None:
        epoch = principal_epoch()
        found = await run_in_threadpool(_resolve_and_end, db, secret)
        if found is not None:
            remember_principal(secret, found, epoch)
    if found is None:
        raise ApiError(
            401,
            "the token is unknown, expired or revoked; sign in again",
            headers={"WWW-Authenticate": "Bearer"},
        )
    token, coach = found
    request.state.coach_id = coach.id
    return Principal(coach=coach, token=token)


async def writer(principal: Principal = Depends(current_principal)) -> Principal:
    if not principal.can_write:
        raise ApiError(403, "viewer accounts can look but not change anything")
    return principal


async def admin(principal: Principal = Depends(current_principal)) -> Principal:
    if principal.role != "admin":
        raise ApiError(403, "only a team admin can manage coaches")
    return principal


# --- Annotated aliases: what a handler needs, declared once ---------------------------------------

DbSession = Annotated[Session, Depends(get_db, scope="function")]
Reader = Annotated[Principal, Depends(current_principal)]
Writer = Annotated[Principal, Depends(writer)]
Admin = Annotated[Principal, Depends(admin)]
SettingsDep = Annotated[Settings, Depends(get_settings)]


# --- Scoped loaders: the object a path names, if the caller's team owns it (404 otherwise) -------
#
# Each loader ends its read before the handler runs: the session's connection goes back to the pool
# while the request waits for a thread for its handler (a read transaction held across that wait
# emptied PostgreSQL's pool under load, see _resolve_and_end). expire_on_commit=False keeps what was
# loaded; a handler that changes the object writes in its own transaction, committed by
# UnitOfWorkRoute. On SQLite, reads run outside a transaction anyway, so nothing changes there.


def _loaded(db: Session, row: T) -> T:
    if not has_writes(db):
        db.commit()
    return row


def _athlete(athlete_id: int, principal: Reader, db: DbSession) -> Athlete:
    return _loaded(db, scoping.athlete_of(db, principal, athlete_id))


def _session(session_id: int, principal: Reader, db: DbSession) -> TrainingSession:
    return _loaded(db, scoping.session_of(db, principal, session_id))


def _recording(trial_id: int, principal: Reader, db: DbSession) -> Trial:
    return _loaded(db, scoping.trial_of(db, principal, trial_id))


def _job(job_id: int, principal: Reader, db: DbSession) -> Job:
    return _loaded(db, scoping.job_of(db, principal, job_id))


def _baseline(baseline_id: int, principal: Reader, db: DbSession) -> Baseline:
    return _loaded(db, scoping.baseline_of(db, principal, baseline_id))


AthleteDep = Annotated[Athlete, Depends(_athlete)]
SessionDep = Annotated[TrainingSession, Depends(_session)]
RecordingDep = Annotated[Trial, Depends(_recording)]
JobDep = Annotated[Job, Depends(_job)]
BaselineDep = Annotated[Baseline, Depends(_baseline)]
