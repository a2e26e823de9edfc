"""Training sessions of an athlete: list, create, edit, delete."""

from __future__ import annotations

import datetime as dt
from functools import lru_cache

from fastapi import APIRouter, Query, Response
from sqlalchemy import Select, String, bindparam, func, or_, select
from sqlalchemy.orm import Session

from xcski.api.cache import model_response
from xcski.api.deps import (
    DbSession,
    Reader,
    SessionDep,
    SettingsDep,
    UnitOfWorkRoute,
    Writer,
)
from xcski.api.schemas import (
    Page,
    SessionIn,
    SessionOut,
    SessionPatch,
)
from xcski.api.scoping import MAX_ID, MAX_OFFSET, athlete_of
from xcski.store import removal
from xcski.store.models import Athlete, TrainingSession, Trial

router = APIRouter(prefix="/api/v1", tags=["sessions"], route_class=UnitOfWorkRoute)


def _session_out(db: Session, s: TrainingSession) -> SessionOut:
    count = db.scalar(select(func.count()).select_from(Trial).where(Trial.session_id == s.id)) or 0
    return SessionOut.model_validate(s).model_copy(update={"trial_count": count})


@lru_cache(maxsize=16)
def _session_statements(by_athlete: bool, since: bool, until: bool, by_text: bool) -> tuple[Select, Select]:
    """(count, page) for the session list, built once per filter shape (see _roster_statements)."""
    where = [Athlete.team_id == bindparam("team")]
    if by_athlete:
        where.append(TrainingSession.athlete_id == bindparam("athlete"))
    if since:
        where.append(TrainingSession.date >= bindparam("date_from"))
    if until:
        where.append(TrainingSession.date <= bindparam("date_to"))
    if by_text:
        pattern = bindparam("pattern", type_=String)
        where.append(or_(TrainingSession.place.ilike(pattern), TrainingSession.notes.ilike(pattern)))
    base = select(TrainingSession).join(Athlete, Athlete.id == TrainingSession.athlete_id).where(*where)
    # The recording count rides along as a correlated subquery instead of one query per session.
    n_trials = select(func.count(Trial.id)).where(Trial.session_id == TrainingSession.id).scalar_subquery()
    page = (
        base.add_columns(n_trials)
        .order_by(TrainingSession.date.desc(), TrainingSession.id.desc())
        .limit(bindparam("limit"))
        .offset(bindparam("offset"))
    )
    return select(func.count()).select_from(base.subquery()), page


@router.get(
    "/sessions",
    response_model=Page[SessionOut],
    summary="List training sessions, filtered by athlete and date range",
)
def list_sessions(
    principal: Reader,
    db: DbSession,
    athlete_id: int | None = Query(None, ge=1, le=MAX_ID),
    date_from: dt.date | None = None,
    date_to: dt.date | None = None,
    q: str | None = Query(None, max_length=200),
    limit: int = Query(50, ge=1, le=500),
    offset: int = Query(0, ge=0, le=MAX_OFFSET),
) -> Response:
    params = {
        "team": principal.team_id,
        "athlete": athlete_id,
        "date_from": date_from,
        "date_to": date_to,
        "pattern": f"%{q}%",
        "limit": limit,
        "offset": offset,
    }
    shape = (athlete_id is not None, date_from is not None, date_to is not None, bool(q))
    count, page = _session_statements(*shape)
    total = db.scalar(count, params) or 0
    rows = db.execute(page, params).all()
    items = [SessionOut.model_validate(s).model_copy(update={"trial_count": n}) for s, n in rows]
    return model_response(Page[SessionOut](items=items, total=total, limit=limit, offset=offset))


@router.post(
    "/sessions",
    response_model=SessionOut,
    status_code=201,
    summary="Create a training session for an athlete",
)
def create_session(body: SessionIn, principal: Writer, db: DbSession) -> SessionOut:
    athlete_of(db, principal, body.athlete_id)
    session = TrainingSession(**body.model_dump())
    db.add(session)
    db.flush()
    return _session_out(db, session)


@router.get("/sessions/{session_id}", response_model=SessionOut, summary="One session")
def get_session(session: SessionDep, db: DbSession) -> SessionOut:
    return _session_out(db, session)


@router.patch("/sessions/{session_id}", response_model=SessionOut, summary="Edit a session")
def update_session(body: SessionPatch, principal: Writer, session: SessionDep, db: DbSession) -> SessionOut:
    for key, value in body.model_dump(exclude_unset=True).items():
        setattr(session, key, value)
    return _session_out(db, session)


@router.delete(
    "/sessions/{session_id}",
    status_code=204,
    summary="Delete a session, its recordings, the jobs started for it and those that only read its "
    "recordings (with their results)",
)
def delete_session(settings: SettingsDep, principal: Writer, session: SessionDep, db: DbSession) -> Response:
    removal.delete_session(db, settings, session, principal.team_id)
    return Response(status_code=204)
