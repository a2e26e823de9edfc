"""Team-scoped look-ups: another team's object is indistinguishable from a missing one (404)."""

from __future__ import annotations

from sqlalchemy import select
from sqlalchemy.orm import Session

from xcski.api.deps import Principal
from xcski.api.errors import not_found
from xcski.store.models import Athlete, Baseline, Job, TrainingSession, Trial

MAX_ID = 2**63 - 1  # database integer range; anything outside cannot exist


def _valid(object_id: int, what: str) -> None:
    if not 0 < object_id <= MAX_ID:
        raise not_found(what)


def athlete_of(db: Session, principal: Principal, athlete_id: int) -> Athlete:
    _valid(athlete_id, "athlete")
    athlete = db.get(Athlete, athlete_id)
    if athlete is None or athlete.team_id != principal.team_id:
        raise not_found("athlete")
    return athlete


def session_of(db: Session, principal: Principal, session_id: int) -> TrainingSession:
    _valid(session_id, "session")
    row = db.execute(
        select(TrainingSession)
        .join(Athlete, Athlete.id == TrainingSession.athlete_id)
        .where(TrainingSession.id == session_id, Athlete.team_id == principal.team_id)
    ).scalar_one_or_none()
    if row is None:
        raise not_found("session")
    return row


def trial_of(db: Session, principal: Principal, trial_id: int) -> Trial:
    _valid(trial_id, "recording")
    row = db.execute(
        select(Trial)
        .join(TrainingSession, TrainingSession.id == Trial.session_id)
        .join(Athlete, Athlete.id == TrainingSession.athlete_id)
        .where(Trial.id == trial_id, Athlete.team_id == principal.team_id)
    ).scalar_one_or_none()
    if row is None:
        raise not_found("recording")
    return row


def job_of(db: Session, principal: Principal, job_id: int) -> Job:
    _valid(job_id, "job")
    job = db.get(Job, job_id)
    if job is None or job.team_id != principal.team_id:
        raise not_found("job")
    return job


def baseline_of(db: Session, principal: Principal, baseline_id: int) -> Baseline:
    _valid(baseline_id, "baseline")
    row = db.execute(
        select(Baseline)
        .join(Athlete, Athlete.id == Baseline.athlete_id)
        .where(Baseline.id == baseline_id, Athlete.team_id == principal.team_id)
    ).scalar_one_or_none()
    if row is None:
        raise not_found("baseline")
    return row
