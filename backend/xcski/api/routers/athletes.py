"""Athletes: roster, profile, delete (sessions have their own router)."""

from __future__ import annotations

from functools import lru_cache

from fastapi import APIRouter, Query, Response
from sqlalchemy import Select, bindparam, func, select
from sqlalchemy.orm import Session

from xcski.api.cache import model_response
from xcski.api.deps import (
    AthleteDep,
    DbSession,
    Reader,
    SettingsDep,
    UnitOfWorkRoute,
    Writer,
)
from xcski.api.errors import ApiError
from xcski.api.schemas import (
    AthleteIn,
    AthleteOut,
    AthletePatch,
    Page,
)
from xcski.api.scoping import MAX_OFFSET
from xcski.store import removal
from xcski.store.models import Athlete, TrainingSession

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


@lru_cache(maxsize=4)
def _roster_statements(by_name: bool, archived: bool = False) -> tuple[Select, Select]:
    """(count, page) for the roster, built once per filter shape with bound values.

    A statement built per request costs SQLAlchemy more to construct and to key for its compiled
    cache than to run (measured ~0.7 ms vs ~0.2 ms on SQLite).
    """
    where = [Athlete.team_id == bindparam("team"), Athlete.archived.is_(archived)]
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


@router.get(
    "/athletes", response_model=Page[AthleteOut], summary="List athletes (search by name; the archive apart)"
)
def list_athletes(
    principal: Reader,
    db: DbSession,
    q: str | None = Query(None, max_length=200, description="name contains"),
    archived: bool = Query(False, description="the archived athletes instead of the roster"),
    limit: int = Query(50, ge=1, le=500),
    offset: int = Query(0, ge=0, le=MAX_OFFSET),
) -> Response:
    params = {"team": principal.team_id, "pattern": f"%{q}%", "limit": limit, "offset": offset}
    count, page = _roster_statements(bool(q), archived)
    total = db.scalar(count, params) or 0
    rows = db.execute(page, params).all()
    items = [
        AthleteOut.model_validate(a).model_copy(update={"last_session_date": last, "session_count": n or 0})
        for a, last, n in rows
    ]
    return model_response(Page[AthleteOut](items=items, total=total, limit=limit, offset=offset))


@router.post("/athletes", response_model=AthleteOut, status_code=201, summary="Add an athlete")
def create_athlete(body: AthleteIn, principal: Writer, db: DbSession) -> AthleteOut:
    athlete = Athlete(team_id=principal.team_id, **body.model_dump())
    db.add(athlete)
    db.flush()
    return _athlete_out(db, athlete)


@router.get("/athletes/{athlete_id}", response_model=AthleteOut, summary="One athlete")
def get_athlete(athlete: AthleteDep, db: DbSession) -> AthleteOut:
    return _athlete_out(db, athlete)


@router.patch("/athletes/{athlete_id}", response_model=AthleteOut, summary="Edit an athlete")
def update_athlete(body: AthletePatch, principal: Writer, athlete: AthleteDep, db: DbSession) -> AthleteOut:
    for key, value in body.model_dump(exclude_unset=True).items():
        setattr(athlete, key, value)
    return _athlete_out(db, athlete)


@router.delete(
    "/athletes/{athlete_id}",
    status_code=204,
    summary="Delete an athlete with all sessions, recordings and results (needs ?confirm=true)",
)
def delete_athlete(
    settings: SettingsDep,
    principal: Writer,
    athlete: AthleteDep,
    db: DbSession,
    confirm: bool = Query(False),
) -> Response:
    if not confirm:
        raise ApiError(
            409,
            f"deleting {athlete.name} removes every session, recording and result; repeat with ?confirm=true",
            code="confirmation_required",
        )
    removal.delete_athlete(db, settings, athlete)
    return Response(status_code=204)
