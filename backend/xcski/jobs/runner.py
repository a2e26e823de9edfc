"""`run_job(job_id, ...)`: the plain function every executor (process pool, Dask worker) runs.

It reads its inputs from the database, reports progress to it, and writes the result atomically: the
artifact file first (temp + rename), then one transaction that stores the summary, any result rows and
the `succeeded` status. A process that dies half-way leaves the row `running`, which the dispatcher
re-queues.

Run ownership: a run reads the job's ``run_number`` when it starts and writes (progress, heartbeat,
result, failure) only while the row is still ``running`` with that number. A job given back while its
run was still going (the server stopped, a Dask worker lost its scheduler, a heartbeat went silent)
is claimed again under a new number, so the older run cannot overwrite the newer one's row or result
file (``{job_id}-{run_number}.npz``). The attempt count plays no part in this: it goes down again when
a run is given back without counting, and would then name an older run and a newer one alike.
"""

from __future__ import annotations

import threading
import time
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import TypeGuard

from sqlalchemy import select

from xcski.jobs.context import AthleteInput, JobCancelled, JobContext, JobError, TrialInput
from xcski.jobs.queue import worker_name
from xcski.jobs.registry import get_kind
from xcski.store.db import get_for_update, get_sessionmaker, session_scope
from xcski.store.files import write_npz_atomic
from xcski.store.models import Athlete, Job, TrainingSession, Trial, utcnow

PROGRESS_MIN_INTERVAL_S = 0.2
HEARTBEAT_S = 5.0


def _load_context(
    database_url: str, data_dir: Path, job_id: int, reporter: Callable[[float, str], None]
) -> JobContext:
    with session_scope(database_url) as db:
        job = db.get(Job, job_id)
        if job is None:
            raise LookupError(f"job {job_id} does not exist")
        trials: list[TrialInput] = []
        first: AthleteInput | None = None
        for trial_id in job.trial_ids:
            row = db.execute(
                select(Trial, TrainingSession, Athlete)
                .join(TrainingSession, TrainingSession.id == Trial.session_id)
                .join(Athlete, Athlete.id == TrainingSession.athlete_id)
                .where(Trial.id == int(trial_id), Athlete.team_id == job.team_id)
            ).first()
            if row is None:
                raise JobError(f"recording {trial_id} was deleted before the analysis started")
            trial, session, athlete = row
            if first is None:
                first = AthleteInput(
                    id=athlete.id, height_m=athlete.height_m, mass_kg=athlete.mass_kg, sex=athlete.sex
                )
            trials.append(
                TrialInput(
                    id=trial.id,
                    kind=trial.kind,
                    original_name=trial.original_name,
                    path=data_dir / "uploads" / trial.storage_key,
                    meta=dict(trial.meta or {}),
                    session_id=session.id,
                    session_date=session.date.isoformat(),
                    athlete_id=athlete.id,
                )
            )
        if first is None and job.athlete_id is not None:
            # no recording (a reference-stroke simulation started on a session page): the athlete
            # the job was started for
            athlete = db.scalar(
                select(Athlete).where(Athlete.id == job.athlete_id, Athlete.team_id == job.team_id)
            )
            if athlete is not None:
                first = AthleteInput(
                    id=athlete.id, height_m=athlete.height_m, mass_kg=athlete.mass_kg, sex=athlete.sex
                )
        return JobContext(
            job_id=job.id,
            team_id=job.team_id,
            params=dict(job.params or {}),
            trials=trials,
            report=reporter,
            data_dir=data_dir,
            database_url=database_url,
            athlete=first,
        )


class _Superseded(Exception):
    """This run no longer owns the job (given back, claimed again, or deleted)."""


class _Reporter:
    """Writes progress to the job row (throttled) and turns a cancel request into JobCancelled.

    It also keeps the job's technical log, live: every new stage and every line a kind logs
    (ctx.log: strokes segmented, cycles rejected and why, calibration values, warnings) is written
    with its time since the run started, at the next progress write, so a scientist reading the log
    of a running job sees where it is and what the engine reported so far.
    """

    def __init__(self, database_url: str, job_id: int, run: int) -> None:
        self.database_url, self.job_id, self.run = database_url, job_id, run
        self._last = 0.0
        self._last_stage = ""
        self._t0 = time.monotonic()
        self._pending: list[str] = []

    def note(self, line: str) -> None:
        self._pending.append(f"{time.monotonic() - self._t0:8.3f} s  {line}")

    def drain(self) -> str:
        """The log lines not yet written, as text to append to the job's log."""
        text = "".join(f"\n{line}" for line in self._pending)
        self._pending.clear()
        return text

    def __call__(self, fraction: float, stage: str) -> None:
        now = time.monotonic()
        if stage == self._last_stage and now - self._last < PROGRESS_MIN_INTERVAL_S and fraction < 1.0:
            return
        if stage != self._last_stage:
            self.note(f"stage: {stage}")
        self._last, self._last_stage = now, stage
        with session_scope(self.database_url) as db:
            job = get_for_update(db, Job, self.job_id)
            if not _owns(job, self.run):
                raise _Superseded()
            if job.cancel_requested:
                raise JobCancelled()
            job.progress, job.stage, job.heartbeat_at = fraction, stage[:200], utcnow()
            if self._pending:
                job.log = (job.log or "") + self.drain()


def _owns(job: Job | None, run: int) -> TypeGuard[Job]:
    """Whether run number ``run`` still owns the job row (run ownership, module docstring)."""
    return job is not None and job.status == "running" and job.run_number == run


def _heartbeat(database_url: str, job_id: int, run: int, stop: threading.Event) -> None:
    while not stop.wait(HEARTBEAT_S):
        try:
            with session_scope(database_url) as db:
                job = get_for_update(db, Job, job_id)
                if not _owns(job, run):
                    # Given back or claimed again: beating on would keep a newer run that died
                    # looking alive to requeue_stale.
                    return
                job.heartbeat_at = utcnow()
        except Exception:  # noqa: BLE001 - a missed heartbeat is retried at the next tick
            continue


def run_job(job_id: int, database_url: str, data_dir: str, run: int | None = None) -> str:
    """Run one claimed job to its end; returns the final status (or "superseded").

    ``run`` is the run number the claim returned (queue.claim). A task may start long after it was
    submitted (waiting in a Dask cluster's queue), when the job has been given back and claimed again
    meanwhile: it must not adopt the newer claim's number. None (the demo loader, which claims and
    runs in one place): the number the row carries now.
    """
    data_path = Path(data_dir)
    with session_scope(database_url) as db:
        job = get_for_update(db, Job, job_id)
        if job is None or job.status != "running":
            return job.status if job else "missing"
        if run is not None and job.run_number != run:
            return "superseded"
        if job.cancel_requested:
            job.status, job.stage, job.finished_at = "cancelled", "cancelled", utcnow()
            return "cancelled"
        job.stage = "starting"
        kind_name = job.kind
        # This run may still be going when the job has been given back and claimed again (a Dask
        # worker that lost its scheduler, a server stop); every write below checks that the row
        # still carries this run's number (run ownership, module docstring).
        run = job.run_number  # the number passed in, when one was (checked above)
    stop = threading.Event()
    beat = threading.Thread(target=_heartbeat, args=(database_url, job_id, run, stop), daemon=True)
    beat.start()
    reporter = _Reporter(database_url, job_id, run)
    reporter.note(f"started in {worker_name()}")  # what follows shows the kind's import time too
    ctx: JobContext | None = None
    try:
        kind = get_kind(kind_name)
        if kind is None:
            raise JobError(f"this server cannot run '{kind_name}' analyses")
        ctx = _load_context(database_url, data_path, job_id, reporter)
        ctx.note = reporter.note
        reporter.note(
            f"run {run} of {kind_name} on {len(ctx.trials)} recording(s): "
            + (", ".join(f"{t.original_name} ({t.kind})" for t in ctx.trials) or "none")
        )
        output = kind.module().run(ctx)
        artifact = None
        if output.arrays:
            artifact = f"{job_id}-{run}.npz"  # a superseded run cannot overwrite the newer one's
            write_npz_atomic(data_path / "results" / artifact, output.arrays)
        session = get_sessionmaker(database_url)()
        try:
            job = get_for_update(session, Job, job_id)
            if not _owns(job, run):
                return "superseded"  # given back, or a newer run owns the job
            if job.cancel_requested:
                raise JobCancelled()
            if output.store is not None:
                output.store(session, job_id)
            job.status, job.progress, job.stage = "succeeded", 1.0, "done"
            job.result_summary, job.result_artifact = output.summary, artifact
            job.finished_at = utcnow()
            reporter.note("succeeded")
            job.log = (job.log or "") + "".join(f"\n{line}" for line in ctx.log_lines) + reporter.drain()
            session.commit()
        except BaseException:
            session.rollback()
            raise
        finally:
            session.close()
        return "succeeded"
    except _Superseded:
        return "superseded"
    except JobCancelled:
        reporter.note("cancelled")
        return _finish(database_url, job_id, run, "cancelled", None, "", ctx, reporter)
    except JobError as exc:
        reporter.note(f"failed: {exc.message}")
        return _finish(database_url, job_id, run, "failed", exc.message, exc.detail, ctx, reporter)
    except Exception as exc:  # noqa: BLE001 - any engine error becomes a failed job, never a dead worker
        stage = reporter._last_stage or "start-up"
        message = f"The analysis failed while '{stage}': {exc}"
        reporter.note(f"failed: {message}")
        return _finish(database_url, job_id, run, "failed", message, traceback.format_exc(), ctx, reporter)
    finally:
        stop.set()


def _finish(
    database_url: str,
    job_id: int,
    run: int,
    status: str,
    error: str | None,
    detail: str,
    ctx: JobContext | None,
    reporter: _Reporter | None = None,
) -> str:
    with session_scope(database_url) as db:
        job = get_for_update(db, Job, job_id)
        if job is None:
            return "missing"
        if not _owns(job, run):
            return "superseded"  # given back, or a newer run owns the job
        job.status, job.finished_at = status, utcnow()
        job.stage = "cancelled" if status == "cancelled" else job.stage
        job.error = error
        lines = (ctx.log_lines if ctx else []) + ([detail] if detail else [])
        live = reporter.drain() if reporter else ""
        job.log = (job.log or "") + live + "".join(f"\n{line}" for line in lines)
    return status
