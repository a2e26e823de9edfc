"""Technique baselines, comparisons with them, and an athlete's technique evolution (thesis ch. 4)."""

from __future__ import annotations

import datetime as dt
from dataclasses import dataclass
from typing import Any

from fastapi import APIRouter, Query, Request, Response
from fastapi.responses import JSONResponse
from pydantic import BaseModel, Field
from sqlalchemy import bindparam, func, select
from sqlalchemy.orm import Session

from xcski.api.cache import AnswerCache, conditional, etag_of, json_bytes
from xcski.api.deps import (
    AthleteDep,
    BaselineDep,
    DbSession,
    SettingsDep,
    UnitOfWorkRoute,
    Writer,
)
from xcski.api.errors import ApiError
from xcski.api.routers.jobs import _make_job, _wake, job_out
from xcski.api.routers.results import figure_json, rows_to_csv
from xcski.api.schemas import JSON_OR_CSV, JobOut
from xcski.api.scoping import MAX_ID, athlete_of
from xcski.jsonsafe import jsonsafe
from xcski.store import removal
from xcski.store.models import Baseline, Comparison, TrainingSession, Trial

router = APIRouter(prefix="/api/v1", tags=["baselines"], route_class=UnitOfWorkRoute)


class BaselineIn(BaseModel):
    athlete_id: int = Field(..., ge=1)
    signal: str = Field(..., min_length=1, max_length=100, description="e.g. RKneeAngles.x")
    trial_ids: list[int] = Field(..., min_length=1, max_length=200)
    name: str = Field("", max_length=200)
    params: dict[str, Any] = Field(default_factory=dict, description="other baseline_build parameters")


class CompareIn(BaseModel):
    trial_ids: list[int] = Field(..., min_length=1, max_length=500)
    params: dict[str, Any] = Field(default_factory=dict)


def _baseline_out(row: Baseline, with_figure: bool = False) -> dict[str, Any]:
    out = {
        "id": row.id,
        "athlete_id": row.athlete_id,
        "name": row.name,
        "signal": row.signal,
        "member_trial_ids": row.member_trial_ids,
        "job_id": row.job_id,
        "created_at": row.created_at.isoformat(),
        "n_cycles": len((row.data or {}).get("member_ids", [])),
        "unit": (row.data or {}).get("unit", ""),
    }
    if with_figure and row.data:
        from xcski.engines.technique import Baseline as EngineBaseline
        from xcski.figures.dtw import baseline_envelope_figure
        from xcski.jobs.signals import display_baseline

        out["figure"] = figure_json(
            baseline_envelope_figure(display_baseline(EngineBaseline.from_dict(row.data)))
        )
    return out


@router.get("/athletes/{athlete_id}/baselines", summary="An athlete's baselines")
def list_baselines(
    athlete: AthleteDep,
    db: DbSession,
) -> list[dict[str, Any]]:
    rows = db.scalars(select(Baseline).where(Baseline.athlete_id == athlete.id).order_by(Baseline.id.desc()))
    return [_baseline_out(r) for r in rows]


@router.post(
    "/baselines",
    status_code=202,
    response_model=JobOut,
    summary="Build a baseline from reference recordings (starts a baseline_build job)",
)
def create_baseline(
    body: BaselineIn,
    request: Request,
    principal: Writer,
    db: DbSession,
) -> JobOut:
    athlete = athlete_of(db, principal, body.athlete_id)
    for trial_id in body.trial_ids:
        trial = db.get(Trial, trial_id) if 0 < trial_id <= MAX_ID else None
        session = db.get(TrainingSession, trial.session_id) if trial else None
        if session is None or session.athlete_id != athlete.id:
            raise ApiError(422, f"recording {trial_id} is not one of {athlete.name}'s recordings")
    params = {**body.params, "signal": body.signal, "name": body.name}
    job = _make_job(db, principal, "baseline_build", params, body.trial_ids, athlete_id=athlete.id)
    _wake(request)
    return job_out(job)


@router.get("/baselines/{baseline_id}", summary="A baseline with its envelope figure (plotly JSON)")
def get_baseline(
    baseline: BaselineDep,
    db: DbSession,
) -> JSONResponse:
    return JSONResponse(_baseline_out(baseline, with_figure=True))


@router.delete("/baselines/{baseline_id}", status_code=204, summary="Delete a baseline and its comparisons")
def delete_baseline(
    settings: SettingsDep, principal: Writer, baseline: BaselineDep, db: DbSession
) -> Response:
    removal.delete_baseline(db, settings, baseline, principal.team_id)
    return Response(status_code=204)


@router.post(
    "/baselines/{baseline_id}/compare",
    status_code=202,
    response_model=JobOut,
    summary="Compare recordings with this baseline (starts a dtw_compare job)",
)
def compare_with_baseline(
    body: CompareIn,
    request: Request,
    principal: Writer,
    baseline: BaselineDep,
    db: DbSession,
) -> JobOut:
    params = {**body.params, "baseline_id": baseline.id}
    job = _make_job(db, principal, "dtw_compare", params, body.trial_ids, athlete_id=baseline.athlete_id)
    _wake(request)
    return job_out(job)


@router.get("/athletes/{athlete_id}/signals", summary="Signals that have baselines or comparisons")
def athlete_signals(
    athlete: AthleteDep,
    db: DbSession,
) -> list[str]:
    return sorted(set(db.scalars(select(Baseline.signal).where(Baseline.athlete_id == athlete.id))))


# Finished comparisons and baselines are never edited (a re-run adds rows), so an evolution answer
# only changes when the set of comparisons, their recordings' sessions or those sessions' dates change.
_evolution_cache = AnswerCache(maxsize=256)


@dataclass(frozen=True)
class _Evolution:
    baseline_id: int | None
    unit: str
    points: list[dict[str, Any]]
    json: bytes


# Built once: a statement built per request costs more to construct and to key for SQLAlchemy's
# compiled cache than to run (measured ~0.7 ms build + cache key vs ~0.2 ms execute on SQLite).
_EVOLUTION_ROWS = (
    select(Comparison.id, Trial.id, TrainingSession.id, TrainingSession.date)
    .join(Trial, Trial.id == Comparison.trial_id)
    .join(TrainingSession, TrainingSession.id == Trial.session_id)
    .where(Comparison.baseline_id == bindparam("baseline"))
    .order_by(TrainingSession.date, Comparison.id)
)


_BASELINES_OF_SIGNAL = (
    select(Baseline.id, Baseline.name, func.count(Comparison.id))
    .outerjoin(Comparison, Comparison.baseline_id == Baseline.id)
    .where(Baseline.athlete_id == bindparam("athlete"), Baseline.signal == bindparam("signal"))
    .group_by(Baseline.id, Baseline.name)
    .order_by(Baseline.id.desc())
)


def _evolution_key(db: Session, athlete_id: int, signal: str, baseline_id: int | None) -> tuple | None:
    """What the answer is computed from, as ids and dates only (no JSON columns parsed).

    Without a baseline_id the newest baseline that has comparisons is shown (a baseline built
    yesterday and compared with nothing yet must not hide the season's trend), else the newest.
    """
    choices = tuple(
        tuple(r) for r in db.execute(_BASELINES_OF_SIGNAL, {"athlete": athlete_id, "signal": signal})
    )
    if baseline_id is None:
        compared = [b for b in choices if b[2]]
        found = (compared or list(choices) or [(None,)])[0][0]
    else:
        found = baseline_id if any(b[0] == baseline_id for b in choices) else None
    if found is None:
        return None
    rows = db.execute(_EVOLUTION_ROWS, {"baseline": found}).all()
    return ("evolution", athlete_id, signal, found, tuple(tuple(r) for r in rows), choices)


def _evolution_points(
    db: Session, baseline: Baseline
) -> tuple[list[dict[str, Any]], list[tuple[dt.date, Any]]]:
    from xcski.engines.technique import Comparison as EngineComparison
    from xcski.engines.technique import pool_comparisons

    rows = db.execute(
        select(Comparison, Trial, TrainingSession)
        .join(Trial, Trial.id == Comparison.trial_id)
        .join(TrainingSession, TrainingSession.id == Trial.session_id)
        .where(Comparison.baseline_id == baseline.id)
        .order_by(TrainingSession.date, Comparison.id)
    ).all()
    latest: dict[int, tuple[Comparison, Trial, TrainingSession]] = {}
    for comp, trial, session in rows:  # the newest comparison of each recording counts
        latest[trial.id] = (comp, trial, session)
    by_session: dict[int, list[tuple[Comparison, Trial, TrainingSession]]] = {}
    for item in latest.values():
        by_session.setdefault(item[2].id, []).append(item)
    points, engine_items = [], []
    for session_id, items in sorted(by_session.items(), key=lambda kv: kv[1][0][2].date):
        session = items[0][2]
        comps = [EngineComparison.from_dict(c.data) for c, _, _ in items]
        # One session may hold several recordings: pool their cycles into one comparison per session.
        merged = pool_comparisons(comps)
        engine_items.append((session.date, merged))
        points.append(
            {
                "session_id": session_id,
                "date": session.date.isoformat(),
                "trial_ids": [t.id for _, t, _ in items],
                "distance": merged.distance_mean,
                "distance_z": merged.distance_z,
                "features": merged.feature_mean,
                "feature_z": merged.feature_z,
            }
        )
    return points, engine_items


def _build_evolution(db: Session, signal: str, baseline_id: int | None, choices: tuple = ()) -> _Evolution:
    baseline = db.get(Baseline, baseline_id) if baseline_id is not None else None
    points: list[dict[str, Any]] = []
    figure = None
    if baseline is not None:
        points, items = _evolution_points(db, baseline)
        points = jsonsafe(points)
        if items:
            from xcski.engines.technique import evolution
            from xcski.figures.dtw import evolution_figure

            name = baseline.name or f"baseline {baseline.id}"
            figure = figure_json(evolution_figure(evolution(items), ("distance",), baseline_name=name))
    unit = (baseline.data or {}).get("unit", "") if baseline else ""
    body = {
        "signal": signal,
        "baseline_id": baseline.id if baseline else None,
        "baseline_name": (baseline.name or f"baseline {baseline.id}") if baseline else None,
        # every baseline of this signal, newest first, for the page's picker
        "baselines": [{"id": b[0], "name": b[1] or f"baseline {b[0]}", "comparisons": b[2]} for b in choices],
        "unit": unit,
        "points": points,
        "figure": figure,
    }
    return _Evolution(baseline.id if baseline else None, unit, points, json_bytes(body))


@router.get(
    "/athletes/{athlete_id}/evolution",
    summary="Distance to the baseline and key features per session (JSON with figure, or ?format=csv)",
    responses=JSON_OR_CSV,
)
def athlete_evolution(
    request: Request,
    athlete: AthleteDep,
    db: DbSession,
    signal: str = Query(..., min_length=1, max_length=100),
    baseline_id: int | None = Query(None, ge=1, le=MAX_ID),
    format: str = Query("json", pattern="^(json|csv)$"),
) -> Response:
    key = _evolution_key(db, athlete.id, signal, baseline_id)
    if key is None:
        view = _build_evolution(db, signal, None)
    else:
        # Pooling the comparisons and building the figure cost ~30 ms; the key query well under 1 ms.
        view = _evolution_cache.get_or_build(key, lambda: _build_evolution(db, signal, key[3], key[5]))
    if format == "csv":
        from xcski.figures.labels import evolution_csv

        # degrees and units in the headers, as the page shows them (radians stay inside the engine)
        columns, rows = evolution_csv(view.points, view.unit)
        return Response(
            rows_to_csv(columns, rows),
            media_type="text/csv",
            headers={"Content-Disposition": f'attachment; filename="evolution-{athlete.id}.csv"'},
        )
    return conditional(
        request, etag_of(key or ("evolution", athlete.id, signal)), lambda: view.json, "application/json"
    )
