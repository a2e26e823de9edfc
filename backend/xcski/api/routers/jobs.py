"""Jobs: create (validated per kind, 202), follow (JSON or server-sent events), cancel, retry."""

from __future__ import annotations

import asyncio
import json
from collections.abc import AsyncIterator
from functools import lru_cache
from typing import Any

from fastapi import APIRouter, Query, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import FileResponse, PlainTextResponse, Response, StreamingResponse
from pydantic import ValidationError
from sqlalchemy import Select, bindparam, func, select
from sqlalchemy.orm import Session, defer

from xcski.api.cache import conditional, etag_of, json_bytes, model_response
from xcski.api.deps import (
    DbSession,
    JobDep,
    Principal,
    Reader,
    SettingsDep,
    UnitOfWorkRoute,
    Writer,
)
from xcski.api.errors import ApiError, not_found
from xcski.api.schemas import JobIn, JobOut, Page, RetryIn
from xcski.api.scoping import MAX_ID, MAX_OFFSET, athlete_of, job_of, session_of, trial_of
from xcski.jobs.queue import TERMINAL, request_cancel
from xcski.jobs.registry import available_kinds, get_kind
from xcski.store import removal
from xcski.store.db import get_sessionmaker
from xcski.store.models import Athlete, Job, TrainingSession, Trial
from xcski.store.ownership import OtherAthleteError, job_owners

router = APIRouter(prefix="/api/v1", tags=["jobs"], route_class=UnitOfWorkRoute)


def job_out(job: Job) -> JobOut:
    return JobOut.model_validate(job).model_copy(update={"has_artifact": bool(job.result_artifact)})


def _validation_message(exc: ValidationError) -> str:
    parts = []
    for err in exc.errors()[:5]:
        loc = ".".join(str(p) for p in err.get("loc", ()))
        parts.append(f"{loc}: {err.get('msg')}" if loc else str(err.get("msg")))
    return "; ".join(parts)


def _make_job(
    db: Session,
    principal: Principal,
    kind_name: str,
    params: dict[str, Any],
    trial_ids: list[int],
    retry_of: int | None = None,
    *,
    session_id: int | None = None,
    athlete_id: int | None = None,
) -> Job:
    kind = get_kind(kind_name)
    if kind is None:
        raise ApiError(422, f"unknown job kind '{kind_name}'; one of: {', '.join(_kinds_for(principal))}")
    if kind.admin_only and principal.role != "admin":
        raise ApiError(403, f"only a team admin can start a {kind.title.lower()}")
    try:
        clean = kind.validate_params(params)
    except ValidationError as exc:
        raise ApiError(422, f"invalid parameters for {kind_name}: {_validation_message(exc)}") from exc
    trials = [trial_of(db, principal, int(t)) for t in trial_ids]
    try:
        kind.check_inputs([t.kind for t in trials], clean)
    except ValueError as exc:
        raise ApiError(422, str(exc)) from exc
    session_id, athlete_id = _owners(db, principal, trials, session_id, athlete_id)
    job = Job(
        team_id=principal.team_id,
        created_by=principal.coach.id,
        kind=kind_name,
        params=clean,
        trial_ids=[t.id for t in trials],
        session_id=session_id,
        athlete_id=athlete_id,
        status="queued",
        stage="queued",
        retry_of=retry_of,
    )
    db.add(job)
    db.commit()  # the row exists before any work starts
    return job


def _owners(
    db: Session, principal: Principal, trials: list[Trial], session_id: int | None, athlete_id: int | None
) -> tuple[int | None, int | None]:
    """The session and athlete the job belongs to (store.ownership), the named ones checked first."""
    if session_id is not None:
        session_of(db, principal, session_id)  # 404 unless the caller's
    elif athlete_id is not None:
        athlete_of(db, principal, athlete_id)
    try:
        return job_owners(db, [t.id for t in trials], session_id, athlete_id)
    except OtherAthleteError as exc:
        raise ApiError(422, str(exc)) from exc


def _wake(request: Request) -> None:
    dispatcher = getattr(request.app.state, "dispatcher", None)
    if dispatcher is not None:
        dispatcher.wake()


def _kinds_for(principal: Principal) -> list[str]:
    return [k.name for k in available_kinds().values() if principal.role == "admin" or not k.admin_only]


@router.get(
    "/job-kinds", summary="Job kinds this server runs for me, with their parameter schemas and defaults"
)
def job_kinds(principal: Reader) -> list[dict[str, Any]]:
    kinds = available_kinds()
    return [
        {
            "kind": name,
            "title": kinds[name].title,
            "params_schema": kinds[name].params_schema(),
            "defaults": kinds[name].defaults(),
        }
        for name in _kinds_for(principal)
    ]


@router.post("/jobs", status_code=202, response_model=JobOut, summary="Start an analysis job")
def create_job(
    body: JobIn,
    request: Request,
    principal: Writer,
    db: DbSession,
) -> JobOut:
    job = _make_job(db, principal, body.kind, body.params, body.trial_ids, session_id=body.session_id)
    _wake(request)
    return job_out(job)


@lru_cache(maxsize=16)
def _job_list_statements(
    by_status: bool, by_kind: bool, by_session: bool = False, by_athlete: bool = False
) -> tuple[Select, Select, Select]:
    """(count, all rows, one page) per filter shape, built once with bound values (a statement built
    per request costs SQLAlchemy more to construct and key than to run).

    The log is never listed (it grows with every run); without a recording filter the page is cut in
    SQL, so a team with thousands of jobs does not load them all for the first 20.
    """
    where = [Job.team_id == bindparam("team")]
    if by_status:
        where.append(Job.status == bindparam("status"))
    if by_kind:
        where.append(Job.kind == bindparam("kind"))
    if by_session:
        where.append(Job.session_id == bindparam("session"))
    if by_athlete:
        where.append(Job.athlete_id == bindparam("athlete"))
    everything = select(Job).options(defer(Job.log)).where(*where).order_by(Job.id.desc())
    page = everything.limit(bindparam("limit")).offset(bindparam("offset"))
    return select(func.count()).select_from(Job).where(*where), everything, page


@router.get(
    "/jobs",
    response_model=Page[JobOut],
    summary="List jobs (filter by status, kind, session, athlete, recording), newest first",
)
def list_jobs(
    principal: Reader,
    db: DbSession,
    status: str | None = None,
    kind: str | None = None,
    session_id: int | None = Query(None, ge=1, le=MAX_ID, description="jobs started for this session"),
    athlete_id: int | None = Query(None, ge=1, le=MAX_ID, description="jobs of this athlete"),
    trial_id: int | None = Query(None, ge=1, le=MAX_ID, description="jobs that read this recording"),
    limit: int = Query(50, ge=1, le=500),
    offset: int = Query(0, ge=0, le=MAX_OFFSET),
) -> Response:
    params = {
        "team": principal.team_id,
        "status": status,
        "kind": kind,
        "session": session_id,
        "athlete": athlete_id,
        "limit": limit,
        "offset": offset,
    }
    count, everything, page = _job_list_statements(
        bool(status), bool(kind), session_id is not None, athlete_id is not None
    )
    if trial_id is None:
        total = db.scalar(count, params) or 0
        rows = list(db.scalars(page, params))
    else:  # trial_ids is a JSON list: filtered here, portably across SQLite and PostgreSQL
        jobs = db.scalars(everything, params)
        matching = [j for j in jobs if trial_id in [int(t) for t in j.trial_ids or []]]
        total, rows = len(matching), matching[offset : offset + limit]
    return model_response(
        Page[JobOut](items=[job_out(j) for j in rows], total=total, limit=limit, offset=offset)
    )


@router.get("/jobs/{job_id}", response_model=JobOut, summary="Status, progress and result summary of a job")
def get_job(
    job: JobDep,
    db: DbSession,
) -> Response:
    return model_response(job_out(job))


@router.get(
    "/jobs/{job_id}/log",
    response_class=PlainTextResponse,
    summary="The technical log of a job (for the scientist)",
)
def job_log(
    job: JobDep,
    db: DbSession,
) -> str:
    return job.log or ""


@router.get(
    "/jobs/{job_id}/events",
    summary="Server-sent events: progress until the job ends",
    response_class=StreamingResponse,
)
async def job_events(
    job_id: int,
    request: Request,
    principal: Reader,
    db: DbSession,
    settings: SettingsDep,
) -> StreamingResponse:
    await run_in_threadpool(job_of, db, principal, job_id)  # 404 before the stream starts
    db.close()
    url = settings.database_url
    stopping = request.app.state.stopping

    def snapshot() -> dict[str, Any] | None:
        with get_sessionmaker(url)() as s:
            job = s.get(Job, job_id)
            return None if job is None else job_out(job).model_dump(mode="json")

    async def stream() -> AsyncIterator[str]:
        last = None
        idle = 0
        while True:
            # A stopping server ends its streams: uvicorn waits for every open response before the
            # app's shutdown, and this one would last until the job ended. Clients reconnect
            # (api.js followJob) to the next server.
            if stopping.is_set() or await request.is_disconnected():
                return
            state = await asyncio.to_thread(snapshot)
            if state is None:
                yield "event: gone\ndata: {}\n\n"
                return
            key = (state["status"], state["progress"], state["stage"])
            if key != last:
                last, idle = key, 0
                yield f"event: progress\ndata: {json.dumps(state)}\n\n"
            else:
                idle += 1
                if idle % 40 == 0:
                    yield ": keep-alive\n\n"
            if state["status"] in TERMINAL:
                yield f"event: end\ndata: {json.dumps(state)}\n\n"
                return
            await asyncio.sleep(0.25)

    return StreamingResponse(
        stream(),
        media_type="text/event-stream",
        headers={"Cache-Control": "no-cache", "X-Accel-Buffering": "no"},
    )


@router.post("/jobs/{job_id}/cancel", response_model=JobOut, summary="Cancel a queued or running job")
def cancel_job(principal: Writer, job: JobDep, db: DbSession) -> JobOut:
    if job.status in TERMINAL:
        raise ApiError(409, f"the job has already {job.status}")
    request_cancel(db, job)
    db.commit()
    return job_out(job)


@router.post(
    "/jobs/{job_id}/retry",
    status_code=202,
    response_model=JobOut,
    summary="Run a job again (same or edited parameters) as a new job linked to the old one",
)
def retry_job(
    request: Request,
    principal: Writer,
    old: JobDep,
    db: DbSession,
    body: RetryIn | None = None,
) -> JobOut:
    if old.status not in TERMINAL:
        raise ApiError(409, "the job is still running; cancel it first")
    params = dict(old.params or {})
    if body is not None and body.params:
        params.update(body.params)
    job = _make_job(
        db,
        principal,
        old.kind,
        params,
        [int(t) for t in old.trial_ids],
        retry_of=old.id,
        session_id=old.session_id if old.session_id and db.get(TrainingSession, old.session_id) else None,
        athlete_id=old.athlete_id if old.athlete_id and db.get(Athlete, old.athlete_id) else None,
    )
    _wake(request)
    return job_out(job)


@router.delete(
    "/jobs/{job_id}",
    status_code=204,
    summary="Delete a finished job with its result files and the comparisons it stored",
)
def delete_job(settings: SettingsDep, principal: Writer, job: JobDep, db: DbSession) -> Response:
    if job.status not in TERMINAL:
        raise ApiError(409, "the job is still queued or running; cancel it first")
    removal.delete_job(db, settings, job)
    return Response(status_code=204)


@router.get("/jobs/{job_id}/artifact", summary="The job's result arrays as a NumPy .npz file")
def job_artifact(
    settings: SettingsDep,
    job: JobDep,
    db: DbSession,
) -> FileResponse:
    if job.status != "succeeded" or not job.result_artifact:
        raise ApiError(404, "this job has no result file (yet)")
    path = settings.results_dir / job.result_artifact
    if not path.is_file():  # removed by hand or lost with a disk: as the figures and tables say
        raise ApiError(410, "the result file of this job is missing; run the job again", code="file_missing")
    return FileResponse(path, filename=f"job-{job.id}-{job.kind}.npz", media_type="application/octet-stream")


_RESULT = select(Job.team_id, Job.status, Job.run_number, Job.finished_at, Job.result_summary).where(
    Job.id == bindparam("id")
)  # built once (see baselines._LATEST_BASELINE)


@router.get("/jobs/{job_id}/result", summary="The job's result summary (JSON)")
def job_result(
    job_id: int,
    request: Request,
    principal: Reader,
    db: DbSession,
) -> Response:
    if not 0 < job_id <= MAX_ID:
        raise not_found("job")
    row = db.execute(_RESULT, {"id": job_id}).first()
    if row is None or row.team_id != principal.team_id:
        raise not_found("job")
    if row.status != "succeeded":
        raise ApiError(404, f"the job has no result: it is {row.status}")
    # A succeeded run's result never changes (a re-run is a new job): the ETag names the run.
    etag = etag_of(("result", job_id, row.run_number, row.finished_at))
    return conditional(request, etag, lambda: json_bytes(row.result_summary or {}), "application/json")
