"""Athletes and their training sessions."""

from __future__ import annotations

import datetime as dt
from functools import lru_cache

from fastapi import APIRouter, Depends, Query, Request, Response
from sqlalchemy import Select, bindparam, func, or_, select
from sqlalchemy.orm import Session

from xcski.api.cache import model_response
from xcski.api.deps import Principal, UnitOfWorkRoute, current_principal, get_db, writer
from xcski.api.errors import ApiError
from xcski.api.schemas import (
    AthleteIn,
    AthleteOut,
    AthletePatch,
    Page,
    SessionIn,
    SessionOut,
    SessionPatch,
)
from xcski.api.scoping import MAX_ID, athlete_of, session_of
from xcski.store import removal
from xcski.store.models import Athlete, TrainingSession, Trial

router = APIRouter(prefix="/api/v1", tags=["athletes"], route_class=UnitOfWorkRoute)


def _athlete_out(db: Session, athlete: Athlete) -> AthleteOut:
    last, count = db.execute(
        select(func.max(TrainingSession.date), func.count(TrainingSession.id)).where(
            TrainingSession.athlete_id == athlete.id
        )
    ).one()
    return AthleteOut.model_validate(athlete).model_copy(
        update={"last_session_date": last, "session_count": count}
    )


@lru_cache(maxsize=2)
def _roster_statements(by_name: bool) -> tuple[Select, Select]:
    """(count, page) for the roster, built once per filter shape with bound values.

    A statement built per request costs SQLAlchemy more to construct and to key for its compiled
    cache than to run (measured ~0.7 ms vs ~0.2 ms on SQLite).
    """
    where = [Athlete.team_id == bindparam("team")]
    if by_name:
        where.append(Athlete.name.ilike(bindparam("pattern")))
    # One grouped query for the page instead of one session count per athlete (N+1), over this
    # team's sessions only: SQLite does not push the outer team filter into a grouped subquery of an
    # outer join, so a 3-athlete team's roster grouped every team's sessions (74 ms beside another
    # team's 100 000 sessions, measured; 0.3 ms with the filter inside).
    stats = (
        select(
            TrainingSession.athlete_id.label("athlete_id"),
            func.max(TrainingSession.date).label("last"),
            func.count(TrainingSession.id).label("n"),
        )
        .join(Athlete, Athlete.id == TrainingSession.athlete_id)
        .where(Athlete.team_id == bindparam("team"))
        .group_by(TrainingSession.athlete_id)
        .subquery()
    )
    page = (
        select(Athlete, stats.c.last, stats.c.n)
        .outerjoin(stats, stats.c.athlete_id == Athlete.id)
        .where(*where)
        .order_by(Athlete.name, Athlete.id)
        .limit(bindparam("limit"))
        .offset(bindparam("offset"))
    )
    return select(func.count()).select_from(Athlete).where(*where), page


@router.get("/athletes", response_model=Page[AthleteOut], summary="List athletes (search by name)")
def list_athletes(
    q: str | None = Query(None, max_length=200, description="name contains"),
    limit: int = Query(50, ge=1, le=500),
    offset: int = Query(0, ge=0, le=MAX_ID),
    principal: Principal = Depends(current_principal),
    db: Session = Depends(get_db, scope="function"),
) -> Response:
    params = {"team": principal.team_id, "pattern": f"%{q}%", "limit": limit, "offset": offset}
    count, page = _roster_statements(bool(q))
    total = db.scalar(count, params) or 0
    rows = db.execute(page, params).all()
    items = [
        AthleteOut.model_validate(a).model_copy(update={"last_session_date": last, "session_count": n or 0})
        for a, last, n in rows
    ]
    return model_response(Page[AthleteOut](items=items, total=total, limit=limit, offset=offset))


@router.post("/athletes", response_model=AthleteOut, status_code=201, summary="Add an athlete")
def create_athlete(
    body: AthleteIn, principal: Principal = Depends(writer), db: Session = Depends(get_db, scope="function")
) -> AthleteOut:
    athlete = Athlete(team_id=principal.team_id, **body.model_dump())
    db.add(athlete)
    db.flush()
    return _athlete_out(db, athlete)


@router.get("/athletes/{athlete_id}", response_model=AthleteOut, summary="One athlete")
def get_athlete(
    athlete_id: int,
    principal: Principal = Depends(current_principal),
    db: Session = Depends(get_db, scope="function"),
) -> AthleteOut:
    return _athlete_out(db, athlete_of(db, principal, athlete_id))


@router.patch("/athletes/{athlete_id}", response_model=AthleteOut, summary="Edit an athlete")
def update_athlete(
    athlete_id: int,
    body: AthletePatch,
    principal: Principal = Depends(writer),
    db: Session = Depends(get_db, scope="function"),
) -> AthleteOut:
    athlete = athlete_of(db, principal, athlete_id)
    for key, value in body.model_dump(exclude_unset=True).items():
        setattr(athlete, key, value)
    return _athlete_out(db, athlete)


@router.delete(
    "/athletes/{athlete_id}",
    status_code=204,
    summary="Delete an athlete with all sessions, recordings and results (needs ?confirm=true)",
)
def delete_athlete(
    athlete_id: int,
    request: Request,
    confirm: bool = Query(False),
    principal: Principal = Depends(writer),
    db: Session = Depends(get_db, scope="function"),
) -> Response:
    athlete = athlete_of(db, principal, athlete_id)
    if not confirm:
        raise ApiError(
            409,
            f"deleting {athlete.name} removes every session, recording and result; repeat with ?confirm=true",
            code="confirmation_required",
        )
    removal.delete_athlete(db, request.app.state.settings, athlete)
    return Response(status_code=204)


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
        pattern = bindparam("pattern")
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
    tags=["sessions"],
    summary="List training sessions, filtered by athlete and date range",
)
def list_sessions(
    athlete_id: int | None = Query(None, ge=1, le=MAX_ID),
    date_from: dt.date | None = None,
    date_to: dt.date | None = None,
    q: str | None = Query(None, max_length=200),
    limit: int = Query(50, ge=1, le=500),
    offset: int = Query(0, ge=0, le=MAX_ID),
    principal: Principal = Depends(current_principal),
    db: Session = Depends(get_db, scope="function"),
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
    tags=["sessions"],
    summary="Create a training session for an athlete",
)
def create_session(
    body: SessionIn, principal: Principal = Depends(writer), db: Session = Depends(get_db, scope="function")
) -> SessionOut:
    athlete_of(db, principal, body.athlete_id)
    session = TrainingSession(**body.model_dump())
    db.add(session)
    db.flush()
    return _session_out(db, session)


@router.get("/sessions/{session_id}", response_model=SessionOut, tags=["sessions"], summary="One session")
def get_session(
    session_id: int,
    principal: Principal = Depends(current_principal),
    db: Session = Depends(get_db, scope="function"),
) -> SessionOut:
    return _session_out(db, session_of(db, principal, session_id))


@router.patch(
    "/sessions/{session_id}", response_model=SessionOut, tags=["sessions"], summary="Edit a session"
)
def update_session(
    session_id: int,
    body: SessionPatch,
    principal: Principal = Depends(writer),
    db: Session = Depends(get_db, scope="function"),
) -> SessionOut:
    session = session_of(db, principal, session_id)
    for key, value in body.model_dump(exclude_unset=True).items():
        setattr(session, key, value)
    return _session_out(db, session)


@router.delete(
    "/sessions/{session_id}",
    status_code=204,
    tags=["sessions"],
    summary="Delete a session, its recordings and the jobs that only read them (with their results)",
)
def delete_session(
    session_id: int,
    request: Request,
    principal: Principal = Depends(writer),
    db: Session = Depends(get_db, scope="function"),
) -> Response:
    removal.delete_session(
        db, request.app.state.settings, session_of(db, principal, session_id), principal.team_id
    )
    return Response(status_code=204)
