"""Which session and athlete a job belongs to (``Job.session_id`` / ``Job.athlete_id``).

A job started on a session page belongs to that session, recordings or not (a reference-stroke
simulation reads none); otherwise to the one session all its recordings share, if they share one.
Its athlete is the session's, else the one athlete all its recordings belong to (a baseline built
from several sessions). The API, the demo and migration 0006 follow this one rule.
"""

from __future__ import annotations

from collections.abc import Iterable

from sqlalchemy import select
from sqlalchemy.orm import Session

from xcski.store.models import TrainingSession, Trial

__all__ = ["OtherAthleteError", "job_owners"]


class OtherAthleteError(ValueError):
    """A recording of another athlete than the session or athlete the job was started for."""


def job_owners(
    db: Session,
    trial_ids: Iterable[int],
    session_id: int | None = None,
    athlete_id: int | None = None,
) -> tuple[int | None, int | None]:
    """(session id, athlete id) of a job reading ``trial_ids``, started for ``session_id`` or
    ``athlete_id`` when given (already checked to be the caller's). Raises OtherAthleteError."""
    ids = [int(t) for t in trial_ids]
    rows = (
        db.execute(
            select(Trial.original_name, Trial.session_id, TrainingSession.athlete_id)
            .join(TrainingSession, TrainingSession.id == Trial.session_id)
            .where(Trial.id.in_(ids))
        )
        .tuples()
        .all()
        if ids
        else []
    )
    if session_id is not None:
        athlete_id = db.scalar(select(TrainingSession.athlete_id).where(TrainingSession.id == session_id))
    sessions = {s for _, s, _ in rows}
    if session_id is None and len(sessions) == 1:
        session_id = next(iter(sessions))
    if athlete_id is None:
        athletes = {a for _, _, a in rows}
        return session_id, next(iter(athletes)) if len(athletes) == 1 else None
    others = [name for name, _, a in rows if a != athlete_id]
    if others:
        raise OtherAthleteError(f"{others[0]} is a recording of another athlete")
    return session_id, athlete_id
