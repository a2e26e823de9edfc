"""Team-scoped look-ups: another team's object is indistinguishable from a missing one (404)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from sqlalchemy import bindparam, select
from sqlalchemy.orm import Session, defer

from xcski.api.errors import not_found
from xcski.store.models import Athlete, Baseline, Job, TrainingSession, Trial

if TYPE_CHECKING:  # deps builds its loaders on these functions
    from xcski.api.deps import Principal

# The id columns are INTEGER: PostgreSQL's is 32-bit (a larger bound parameter is an error there, a
# 500, where SQLite just finds nothing), so ids outside 1 … 2³¹ − 1 cannot exist on either database.
MAX_ID = 2**31 - 1
MAX_OFFSET = 2**63 - 1  # OFFSET is a 64-bit integer on both databases

# Built once (a per-request statement costs more to build and key than to run). Measured per call on
# SQLite: Session.get 0.46 ms (0.92 ms with load options), these 0.33 ms. The job's log, which grows
# with every attempt, loads only when a handler reads it.
_JOB = select(Job).options(defer(Job.log)).where(Job.id == bindparam("id"))
_ATHLETE = select(Athlete).where(Athlete.id == bindparam("id"))


def _valid(object_id: int, what: str) -> None:
    if not 0 < object_id <= MAX_ID:
        raise not_found(what)


def athlete_of(db: Session, principal: Principal, athlete_id: int) -> Athlete:
    _valid(athlete_id, "athlete")
    athlete = db.execute(_ATHLETE, {"id": athlete_id}).scalar_one_or_none()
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
    job = db.execute(_JOB, {"id": job_id}).scalar_one_or_none()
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
