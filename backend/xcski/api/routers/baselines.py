"""Technique baselines, comparisons with them, and an athlete's technique evolution (thesis ch. 4)."""

from __future__ import annotations

import datetime as dt
from dataclasses import dataclass
from typing import Any

from fastapi import APIRouter, Depends, Query, Request, Response
from fastapi.responses import JSONResponse
from pydantic import BaseModel, Field
from sqlalchemy import bindparam, select
from sqlalchemy.orm import Session

from xcski.api.cache import AnswerCache, conditional, etag_of, json_bytes
from xcski.api.deps import Principal, UnitOfWorkRoute, current_principal, get_db, writer
from xcski.api.errors import ApiError
from xcski.api.routers.jobs import _make_job, _wake, job_out
from xcski.api.routers.results import figure_json, rows_to_csv
from xcski.api.schemas import JSON_OR_CSV, JobOut
from xcski.api.scoping import athlete_of, baseline_of
from xcski.jsonsafe import jsonsafe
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
        from xcski.engines.dtw import Baseline as EngineBaseline
        from xcski.figures.dtw import baseline_envelope_figure
        from xcski.jobs.signals import display_baseline

        out["figure"] = figure_json(
            baseline_envelope_figure(display_baseline(EngineBaseline.from_dict(row.data)))
        )
    return out


@router.get("/athletes/{athlete_id}/baselines", summary="An athlete's baselines")
def list_baselines(
    athlete_id: int,
    principal: Principal = Depends(current_principal),
    db: Session = Depends(get_db, scope="function"),
) -> list[dict[str, Any]]:
    athlete = athlete_of(db, principal, athlete_id)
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
    principal: Principal = Depends(writer),
    db: Session = Depends(get_db, scope="function"),
) -> JobOut:
    athlete = athlete_of(db, principal, body.athlete_id)
    for trial_id in body.trial_ids:
        trial = db.get(Trial, trial_id) if 0 < trial_id < 2**63 else None
        session = db.get(TrainingSession, trial.session_id) if trial else None
        if session is None or session.athlete_id != athlete.id:
            raise ApiError(422, f"recording {trial_id} is not one of {athlete.name}'s recordings")
    params = {**body.params, "signal": body.signal, "name": body.name}
    job = _make_job(db, principal, "baseline_build", params, body.trial_ids)
    _wake(request)
    return job_out(job)


@router.get("/baselines/{baseline_id}", summary="A baseline with its envelope figure (plotly JSON)")
def get_baseline(
    baseline_id: int,
    principal: Principal = Depends(current_principal),
    db: Session = Depends(get_db, scope="function"),
) -> JSONResponse:
    return JSONResponse(_baseline_out(baseline_of(db, principal, baseline_id), with_figure=True))


@router.delete("/baselines/{baseline_id}", status_code=204, summary="Delete a baseline and its comparisons")
def delete_baseline(
    baseline_id: int, principal: Principal = Depends(writer), db: Session = Depends(get_db, scope="function")
) -> Response:
    db.delete(baseline_of(db, principal, baseline_id))
    return Response(status_code=204)


@router.post(
    "/baselines/{baseline_id}/compare",
    status_code=202,
    response_model=JobOut,
    summary="Compare recordings with this baseline (starts a dtw_compare job)",
)
def compare_with_baseline(
    baseline_id: int,
    body: CompareIn,
    request: Request,
    principal: Principal = Depends(writer),
    db: Session = Depends(get_db, scope="function"),
) -> JobOut:
    baseline = baseline_of(db, principal, baseline_id)
    job = _make_job(db, principal, "dtw_compare", {**body.params, "baseline_id": baseline.id}, body.trial_ids)
    _wake(request)
    return job_out(job)


@router.get("/athletes/{athlete_id}/signals", summary="Signals that have baselines or comparisons")
def athlete_signals(
    athlete_id: int,
    principal: Principal = Depends(current_principal),
    db: Session = Depends(get_db, scope="function"),
) -> list[str]:
    athlete = athlete_of(db, principal, athlete_id)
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
_LATEST_BASELINE = (
    select(Baseline.id)
    .where(Baseline.athlete_id == bindparam("athlete"), Baseline.signal == bindparam("signal"))
    .order_by(Baseline.id.desc())
    .limit(1)
)
_ONE_BASELINE = _LATEST_BASELINE.where(Baseline.id == bindparam("baseline"))
_EVOLUTION_ROWS = (
    select(Comparison.id, Trial.id, TrainingSession.id, TrainingSession.date)
    .join(Trial, Trial.id == Comparison.trial_id)
    .join(TrainingSession, TrainingSession.id == Trial.session_id)
    .where(Comparison.baseline_id == bindparam("baseline"))
    .order_by(TrainingSession.date, Comparison.id)
)


def _evolution_key(db: Session, athlete_id: int, signal: str, baseline_id: int | None) -> tuple | None:
    """What the answer is computed from, as ids and dates only (no JSON columns parsed)."""
    if baseline_id is None:
        found = db.scalar(_LATEST_BASELINE, {"athlete": athlete_id, "signal": signal})
    else:
        found = db.scalar(_ONE_BASELINE, {"athlete": athlete_id, "signal": signal, "baseline": baseline_id})
    if found is None:
        return None
    rows = db.execute(_EVOLUTION_ROWS, {"baseline": found}).all()
    return ("evolution", athlete_id, signal, found, tuple(tuple(r) for r in rows))


def _evolution_points(
    db: Session, baseline: Baseline
) -> tuple[list[dict[str, Any]], list[tuple[dt.date, Any]]]:
    from xcski.engines.dtw import Comparison as EngineComparison
    from xcski.engines.dtw import pool_comparisons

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


def _build_evolution(db: Session, signal: str, baseline_id: int | None) -> _Evolution:
    baseline = db.get(Baseline, baseline_id) if baseline_id is not None else None
    points: list[dict[str, Any]] = []
    figure = None
    if baseline is not None:
        points, items = _evolution_points(db, baseline)
        points = jsonsafe(points)
        if items:
            from xcski.engines.dtw import evolution
            from xcski.figures.dtw import evolution_figure

            figure = figure_json(evolution_figure(evolution(items), ("distance",)))
    unit = (baseline.data or {}).get("unit", "") if baseline else ""
    body = {
        "signal": signal,
        "baseline_id": baseline.id if baseline else None,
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
    athlete_id: int,
    request: Request,
    signal: str = Query(..., min_length=1, max_length=100),
    baseline_id: int | None = Query(None, ge=1, le=2**63 - 1),
    format: str = Query("json", pattern="^(json|csv)$"),
    principal: Principal = Depends(current_principal),
    db: Session = Depends(get_db, scope="function"),
) -> Response:
    athlete = athlete_of(db, principal, athlete_id)
    key = _evolution_key(db, athlete.id, signal, baseline_id)
    if key is None:
        view = _build_evolution(db, signal, None)
    else:
        # Pooling the comparisons and building the figure cost ~30 ms; the key query well under 1 ms.
        view = _evolution_cache.get_or_build(key, lambda: _build_evolution(db, signal, key[3]))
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
