"""Results of succeeded jobs: figures (plotly JSON), tables (JSON or CSV), the what-if re-run."""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Callable
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
from fastapi import APIRouter, Query
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import JSONResponse, Response
from sqlalchemy.orm import Session

from xcski.api.deps import (
    DbSession,
    Principal,
    Reader,
    SessionDep,
    SettingsDep,
    UnitOfWorkRoute,
)
from xcski.api.errors import ApiError
from xcski.api.schemas import JSON_OR_CSV
from xcski.api.scoping import job_of
from xcski.api.security import policy_for_inline_scripts
from xcski.figures.labels import header_label
from xcski.jobs.kinds import JobKind
from xcski.jobs.registry import get_kind
from xcski.store.models import Job

router = APIRouter(prefix="/api/v1", tags=["results"], route_class=UnitOfWorkRoute)


@lru_cache(maxsize=8)  # artifacts can be large (an hour of 1 kHz pole data)
def _load_arrays(path: str, mtime: float) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as data:
        return {k: data[k] for k in data.files}


def job_arrays(results_dir: Path, job: Job) -> dict[str, np.ndarray]:
    if not job.result_artifact:
        return {}
    path = results_dir / job.result_artifact
    if not path.is_file():
        raise ApiError(410, "the result file of this job is missing; run the job again", code="file_missing")
    return _load_arrays(str(path), path.stat().st_mtime)


def _succeeded(db: Session, principal: Principal, job_id: int) -> Job:
    job = job_of(db, principal, job_id)
    if job.status != "succeeded":
        raise ApiError(404, f"the job has no results: it is {job.status}")
    return job


def _module(job: Job) -> JobKind:
    kind = get_kind(job.kind)
    if kind is None:
        raise ApiError(404, f"this server cannot show '{job.kind}' results")
    return kind.module()


def figure_specs(job: Job, arrays: dict[str, np.ndarray]) -> dict[str, tuple[str, Callable[[], Any]]]:
    return _module(job).figures(job.result_summary or {}, arrays)


def table_specs(job: Job, arrays: dict[str, np.ndarray]) -> dict[str, tuple[str, list[str], list[list]]]:
    """The kind's tables as a person and a spreadsheet read them: units in every column name, degrees,
    strokes from 1, plus the derived left/right symmetry table (figures.labels)."""
    from xcski.figures.labels import tidy_table

    module = _module(job)
    raw = module.tables(job.result_summary or {}, arrays)
    out: dict[str, tuple[str, list[str], list[list]]] = {}
    for name, (title, columns, rows) in raw.items():
        for n, t, c, r in tidy_table(job.kind, name, title, list(columns), rows, job.result_summary or {}):
            out[n] = (t, c, r)
    return out


def _previous_result(db: Session, job: Job, results_dir: Path) -> Any:
    """The same kind of result from the athlete's latest earlier session (for "change vs last session")."""
    from sqlalchemy import select

    from xcski.figures.headline import Previous
    from xcski.store.models import TrainingSession, Trial

    def session_of_job(j: Job) -> TrainingSession | None:
        if not j.trial_ids:
            return None
        trial = db.get(Trial, int(j.trial_ids[0]))
        return db.get(TrainingSession, trial.session_id) if trial is not None else None

    mine = session_of_job(job)
    if mine is None:
        return None
    sweep = bool((job.params or {}).get("sweep"))
    best: tuple[Any, Job, TrainingSession] | None = None
    candidates = db.scalars(
        select(Job)
        .where(Job.team_id == job.team_id, Job.kind == job.kind, Job.status == "succeeded", Job.id != job.id)
        .order_by(Job.id.desc())
        .limit(200)
    )
    for other in candidates:
        if bool((other.params or {}).get("sweep")) != sweep:
            continue
        s = session_of_job(other)
        if s is None or s.athlete_id != mine.athlete_id or s.date >= mine.date:
            continue
        if best is None or (s.date, other.id) > (best[2].date, best[1].id):
            best = (None, other, s)
    if best is None:
        return None
    try:
        arrays = job_arrays(results_dir, best[1])
    except ApiError:
        return None
    return Previous(best[1].result_summary or {}, arrays, f"the {best[2].date:%-d %b %Y} session")


def headline_of(db: Session, job: Job, results_dir: Path) -> dict[str, Any] | None:
    """The headline card of a succeeded job (figures.headline), None for kinds without one."""
    from xcski.figures.headline import headline_for
    from xcski.store.models import Trial

    arrays = job_arrays(results_dir, job)
    previous = _previous_result(db, job, results_dir) if job.kind in ("simulation", "pole_analysis") else None
    names = [t.original_name for t in (db.get(Trial, int(i)) for i in job.trial_ids or []) if t is not None]
    model_made = any("synthetic" in n.lower() for n in names) and job.kind == "simulation"
    return headline_for(job.kind, job.result_summary or {}, arrays, previous, forces_from_model=model_made)


def figure_json(fig: Any) -> dict[str, Any]:
    """A figure as plotly JSON; a builder may return that spec itself (figures.what_if does)."""
    if isinstance(fig, dict):
        return fig
    # plotly's own encoder turns numpy arrays into lists (or typed-array specs plotly.js reads).
    return json.loads(fig.to_json())


@router.get("/jobs/{job_id}/figures", summary="Figures of a job's result")
def list_figures(
    job_id: int,
    settings: SettingsDep,
    principal: Reader,
    db: DbSession,
) -> list[dict[str, str]]:
    job = _succeeded(db, principal, job_id)
    specs = figure_specs(job, job_arrays(settings.results_dir, job))
    return [{"name": name, "title": title} for name, (title, _) in specs.items()]


@router.get("/jobs/{job_id}/figures/{name}", summary="One figure as plotly JSON {data, layout, frames}")
async def get_figure(
    job_id: int,
    name: str,
    settings: SettingsDep,
    principal: Reader,
    db: DbSession,
) -> JSONResponse:
    results_dir = settings.results_dir

    def build() -> dict[str, Any]:
        # In the threadpool, database read and file load included: nothing waits on the event loop.
        job = _succeeded(db, principal, job_id)
        specs = figure_specs(job, job_arrays(results_dir, job))
        if name not in specs:
            raise ApiError(404, f"no figure '{name}' for this job; one of: {', '.join(specs)}")
        return figure_json(specs[name][1]())

    return JSONResponse(await run_in_threadpool(build))


@router.get("/jobs/{job_id}/tables", summary="Tables of a job's result")
def list_tables(
    job_id: int,
    settings: SettingsDep,
    principal: Reader,
    db: DbSession,
) -> list[dict[str, Any]]:
    job = _succeeded(db, principal, job_id)
    specs = table_specs(job, job_arrays(settings.results_dir, job))
    return [
        {"name": n, "title": t, "columns": cols, "labels": [header_label(c) for c in cols]}
        for n, (t, cols, _) in specs.items()
    ]


@router.get(
    "/jobs/{job_id}/headline",
    summary="The result's headline: 3–6 numbers in words with units, each with its change against the "
    "baseline or the previous session and whether outside ±2 SD, and one sentence of what changed",
)
def get_headline(job_id: int, settings: SettingsDep, principal: Reader, db: DbSession) -> JSONResponse:
    from xcski.jsonsafe import jsonsafe

    job = _succeeded(db, principal, job_id)
    head = headline_of(db, job, settings.results_dir)
    return JSONResponse(jsonsafe(head) if head is not None else None)


def rows_to_csv(columns: list[str], rows: list[list]) -> str:
    out = io.StringIO()
    writer = csv.writer(out)
    writer.writerow(columns)
    writer.writerows(rows)
    return out.getvalue()


@router.get(
    "/jobs/{job_id}/tables/{name}",
    summary="One table as JSON {columns, rows}, or ?format=csv",
    responses=JSON_OR_CSV,
)
def get_table(
    job_id: int,
    name: str,
    settings: SettingsDep,
    principal: Reader,
    db: DbSession,
    format: str = Query("json", pattern="^(json|csv)$"),
) -> Response:
    job = _succeeded(db, principal, job_id)
    specs = table_specs(job, job_arrays(settings.results_dir, job))
    if name not in specs:
        raise ApiError(404, f"no table '{name}' for this job; one of: {', '.join(specs)}")
    title, columns, rows = specs[name]
    if format == "csv":
        return Response(
            rows_to_csv(columns, rows),
            media_type="text/csv",
            headers={"Content-Disposition": f'attachment; filename="job-{job.id}-{name}.csv"'},
        )
    return JSONResponse(
        {
            "name": name,
            "title": title,
            "columns": columns,
            "labels": [header_label(c) for c in columns],
            "rows": rows,
        }
    )


@router.post(
    "/jobs/{job_id}/what-if",
    summary="Re-run a simulation with changed μ, cd·A, mass, slope or "
    "skating angle (reuses the stored run; answered in well under a second)",
)
async def what_if(
    job_id: int,
    body: dict[str, float],
    settings: SettingsDep,
    principal: Reader,
    db: DbSession,
) -> JSONResponse:
    job = _succeeded(db, principal, job_id)
    what_if = _module(job).what_if
    if what_if is None:
        raise ApiError(422, "what-if re-runs exist for simulation results only")
    arrays = job_arrays(settings.results_dir, job)
    from xcski.jobs.runner import _load_context

    try:
        inputs = _load_context(settings.database_url, settings.data_dir, job.id, lambda f, s: None).trials
    except Exception as exc:  # noqa: BLE001 - a deleted recording: say so instead of a 500
        raise ApiError(409, f"the recordings of this simulation are no longer available ({exc})") from exc
    try:
        fig, summary = await run_in_threadpool(what_if, job, inputs, body, arrays)
    except ValueError as exc:
        raise ApiError(422, str(exc)) from exc
    return JSONResponse({"figure": figure_json(fig), "summary": summary})


@router.get(
    "/sessions/{session_id}/report",
    summary="The session as one self-contained HTML report (offline, printable)",
    response_class=Response,
)
def session_report(settings: SettingsDep, principal: Reader, session: SessionDep, db: DbSession) -> Response:
    import datetime as dt

    from sqlalchemy import select

    from xcski.figures.report import ReportSection, plotly_packed, render_session_report
    from xcski.store.models import Athlete, Team, Trial

    athlete = db.get(Athlete, session.athlete_id)
    team = db.get(Team, principal.team_id)
    trials = list(db.scalars(select(Trial).where(Trial.session_id == session.id).order_by(Trial.id)))
    trial_ids = {t.id for t in trials}
    results_dir = settings.results_dir
    sections = []
    jobs = db.scalars(
        select(Job).where(Job.team_id == principal.team_id, Job.status == "succeeded").order_by(Job.id)
    )
    for job in jobs:
        if not trial_ids.intersection(int(t) for t in job.trial_ids or []):
            continue
        kind = get_kind(job.kind)
        title = f"{kind.title if kind else job.kind} (job {job.id})"
        try:
            arrays = job_arrays(results_dir, job)
            specs = figure_specs(job, arrays)
            if job.kind == "dtw_compare":
                # only this session's recordings, and the charts a coach reads (the rest is in the app)
                ours = {
                    k
                    for k, t in enumerate((job.result_summary or {}).get("trials") or [])
                    if int(t.get("trial_id", -1)) in trial_ids
                }
                specs = {
                    n: v
                    for n, v in specs.items()
                    if n.rsplit("_", 1)[0] in ("envelope", "amplitude")
                    and n.rsplit("_", 1)[-1].isdigit()
                    and int(n.rsplit("_", 1)[-1]) in ours
                }
            figs = [(t, figure_json(build())) for t, build in specs.values()]
            tabs = list(table_specs(job, arrays).values())
        except ApiError as exc:
            sections.append(ReportSection(title=title, status=job.status, note=exc.detail))
            continue
        try:
            head = headline_of(db, job, results_dir)
        except Exception:  # noqa: BLE001 - a headline that cannot be built leaves the rest of the report
            head = None
        sections.append(
            ReportSection(title=title, status=job.status, figures=figs, tables=tabs, headline=head)
        )
    report = render_session_report(
        team=team.name if team else "",
        athlete={"name": athlete.name, "height_m": athlete.height_m, "mass_kg": athlete.mass_kg}
        if athlete
        else {},
        session={
            "date": session.date.isoformat(),
            "place": session.place,
            "technique": session.technique,
            "snow_temperature_c": session.snow_temperature_c,
            "air_temperature_c": session.air_temperature_c,
            "notes": session.notes,
        },
        recordings=[{"original_name": t.original_name, "kind": t.kind, "meta": t.meta or {}} for t in trials],
        sections=sections,
        generated_at=dt.datetime.now(dt.UTC).strftime("%Y-%m-%d %H:%M UTC"),
    )
    filename = f"xcski-report-{session.date.isoformat()}-session-{session.id}.html"
    return Response(
        report.html,
        media_type="text/html; charset=utf-8",
        headers={
            "Content-Disposition": f'attachment; filename="{filename}"',
            # Its plotly.js and drawing code are inline (the file works offline once saved): those
            # scripts, by hash (with the plotly.js bundle it unpacks), and nothing else may run when
            # it is opened from the server.
            "Content-Security-Policy": policy_for_inline_scripts(
                report.html, plotly_packed(report.bundle)[1]
            ),
        },
    )
