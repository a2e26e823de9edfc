"""Deleting domain objects: one policy for what goes, what stays, and when files are unlinked.

Used by the API routes, the CLI and the demo alike, so a delete means the same everywhere.

- **What goes:** the object and the rows the database cascades from it (athlete → sessions →
  recordings → comparisons; baseline → comparisons), and the team's jobs that read some of the
  recordings that go and *no* recording that stays (their results describe nothing that is left),
  with every result file of those jobs (one per attempt that wrote one).
  A session or an athlete also takes the jobs started for it (``Job.session_id`` /
  ``Job.athlete_id``), those that read no recording included (a reference-stroke simulation).
- **What stays:** a job that also read a recording that stays (a comparison across sessions, say)
  keeps its row and results; a job of no session or athlete without recordings (a self-test) stays;
  jobs that built or compared against a deleted baseline stay (their results are history).
- **When files go:** only after the commit that deleted the rows, so a failed delete leaves every
  file in place. Result files are unlinked first, then the stored recordings that no row references
  any more (under the storage lock, store.recordings.remove_unreferenced).

Each service commits: the rows' commit, then the storage lock's.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

from sqlalchemy import ColumnElement, select
from sqlalchemy.orm import Session, defer

from xcski.settings import Settings
from xcski.store.models import Athlete, Baseline, Comparison, Job, TrainingSession, Trial
from xcski.store.recordings import remove_unreferenced

__all__ = [
    "delete_athlete",
    "delete_baseline",
    "delete_job",
    "delete_recording",
    "delete_session",
    "delete_team_data",
    "jobs_only_about",
    "result_files",
]


def jobs_only_about(db: Session, team_id: int, trial_ids: set[int]) -> list[Job]:
    """The team's jobs that read some of `trial_ids` and no recording that will still exist."""
    if not trial_ids:
        return []
    jobs = db.scalars(select(Job).options(defer(Job.log)).where(Job.team_id == team_id))
    touched = [j for j in jobs if j.trial_ids and {int(t) for t in j.trial_ids} & trial_ids]
    others = {int(t) for j in touched for t in j.trial_ids} - trial_ids
    alive = set(db.scalars(select(Trial.id).where(Trial.id.in_(others)))) if others else set()
    return [j for j in touched if not ({int(t) for t in j.trial_ids} & alive)]


def result_files(settings: Settings, jobs: Iterable[Job]) -> list[Path]:
    """Every stored result file of these jobs (one per attempt that wrote one)."""
    paths: set[Path] = set()
    for job in jobs:
        if job.result_artifact:
            paths.add(settings.results_dir / job.result_artifact)
        paths.update(settings.results_dir.glob(f"{job.id}-*.npz"))
    return sorted(paths)


def _remove(
    db: Session,
    settings: Settings,
    rows: Iterable[object],
    *,
    team_id: int,
    trials: list[tuple[int, str]],
    jobs: Iterable[Job] = (),
) -> None:
    """Delete ``rows``, the jobs that only read ``trials`` (id, storage key) and ``jobs``; commit;
    then unlink the result files and the stored recordings nothing references any more."""
    doomed = {j.id: j for j in [*jobs, *jobs_only_about(db, team_id, {t for t, _ in trials})]}
    files = result_files(settings, doomed.values())
    for job in doomed.values():
        db.delete(job)
    for row in rows:
        db.delete(row)
    db.commit()
    for path in files:  # after the commit: a failed delete leaves every result in place
        path.unlink(missing_ok=True)
    remove_unreferenced(db, settings, [key for _, key in trials])
    db.commit()  # ends the storage lock


def _trials(db: Session, *where: ColumnElement[bool]) -> list[tuple[int, str]]:
    stmt = select(Trial.id, Trial.storage_key).join(TrainingSession).join(Athlete).where(*where)
    return [(int(i), str(k)) for i, k in db.execute(stmt)]


def delete_recording(db: Session, settings: Settings, trial: Trial, team_id: int) -> None:
    _remove(db, settings, [trial], team_id=team_id, trials=[(trial.id, trial.storage_key)])


def _jobs(db: Session, team_id: int, where: ColumnElement[bool]) -> list[Job]:
    return list(db.scalars(select(Job).options(defer(Job.log)).where(Job.team_id == team_id, where)))


def delete_session(db: Session, settings: Settings, session: TrainingSession, team_id: int) -> None:
    trials = _trials(db, Trial.session_id == session.id)
    jobs = _jobs(db, team_id, Job.session_id == session.id)
    _remove(db, settings, [session], team_id=team_id, trials=trials, jobs=jobs)


def delete_athlete(db: Session, settings: Settings, athlete: Athlete) -> None:
    trials = _trials(db, TrainingSession.athlete_id == athlete.id)
    jobs = _jobs(db, athlete.team_id, Job.athlete_id == athlete.id)
    _remove(db, settings, [athlete], team_id=athlete.team_id, trials=trials, jobs=jobs)


def delete_baseline(db: Session, settings: Settings, baseline: Baseline, team_id: int) -> None:
    _remove(db, settings, [baseline], team_id=team_id, trials=[])


def delete_job(db: Session, settings: Settings, job: Job) -> None:
    """The job, its result files and the comparisons it stored (they leave the evolution chart); a
    baseline it built stays (delete_baseline)."""
    comparisons = list(db.scalars(select(Comparison).where(Comparison.job_id == job.id)))
    _remove(db, settings, comparisons, team_id=job.team_id, trials=[], jobs=[job])


def delete_team_data(db: Session, settings: Settings, team_id: int) -> None:
    """Every athlete and job of a team (the demo's reset); the team and its coaches stay."""
    trials = _trials(db, Athlete.team_id == team_id)
    athletes = list(db.scalars(select(Athlete).where(Athlete.team_id == team_id)))
    jobs = list(db.scalars(select(Job).options(defer(Job.log)).where(Job.team_id == team_id)))
    _remove(db, settings, athletes, team_id=team_id, trials=trials, jobs=jobs)
