"""Job `dtw_compare`: recordings against a stored baseline (distance, aligned curves, feature z-scores)."""

from __future__ import annotations

import json
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, Field
from sqlalchemy.orm import Session

from xcski.engines import dtw as dtw_engine
from xcski.jobs.baseline import MOTION_KINDS
from xcski.jobs.context import JobContext, JobError, JobOutput
from xcski.jobs.signals import cycles_of, display_baseline, display_comparison
from xcski.store.db import session_scope


class Params(BaseModel):
    baseline_id: int = Field(..., ge=1, description="the baseline to compare with")
    cycle_source: Literal["auto", "events", "peaks", "whole"] = "auto"
    min_cycle_s: float = Field(0.4, gt=0.05, le=10, description="shortest plausible cycle (s)")
    lowpass_hz: float | None = Field(12.0, gt=0, le=200, description="low-pass cut-off (Hz)")


def check_inputs(trial_kinds: list[str]) -> None:
    if not trial_kinds:
        raise ValueError("choose the recordings to compare with the baseline")
    wrong = [k for k in trial_kinds if k not in MOTION_KINDS]
    if wrong:
        raise ValueError(f"only motion recordings can be compared with a baseline, not {wrong[0]}")


def _load_baseline(ctx: JobContext, baseline_id: int) -> dtw_engine.Baseline:
    from xcski.store.models import Athlete
    from xcski.store.models import Baseline as BaselineRow

    with session_scope(ctx.database_url) as db:
        row = db.get(BaselineRow, baseline_id)
        athlete = db.get(Athlete, row.athlete_id) if row is not None else None
        if row is None or athlete is None or athlete.team_id != ctx.team_id:
            raise JobError("the baseline was deleted; build a new one")
        return dtw_engine.Baseline.from_dict(row.data)


def run(ctx: JobContext) -> JobOutput:
    p = Params.model_validate(ctx.params)
    baseline = _load_baseline(ctx, p.baseline_id)
    per_trial: list[dict[str, Any]] = []
    stored: list[tuple[int, dict[str, Any], float, dict[str, Any]]] = []
    all_aligned = []
    for k, trial in enumerate(ctx.trials):
        ctx.progress(k / len(ctx.trials), f"comparing {trial.original_name}")
        sc = cycles_of(
            trial,
            baseline.signal,
            cycle_source=p.cycle_source,
            min_cycle_s=p.min_cycle_s,
            lowpass_hz=p.lowpass_hz,
        )
        cycles = (
            sc.cycles
            if abs(sc.fs - baseline.fs) < 1e-9
            else [dtw_engine.resample(c, sc.fs, baseline.fs) for c in sc.cycles]
        )
        try:
            comp = dtw_engine.compare_to_baseline(cycles, baseline)
        except ValueError as exc:
            raise JobError(f"{trial.original_name} could not be compared: {exc}") from exc
        d = comp.to_dict()
        stored.append((trial.id, d, comp.distance_mean, dict(comp.feature_delta)))
        all_aligned.append(comp.aligned)
        per_trial.append(
            {
                "trial_id": trial.id,
                "name": trial.original_name,
                "session_date": trial.session_date,
                "n_cycles": comp.n_cycles,
                "distance_mean": comp.distance_mean,
                "distance_z": comp.distance_z,
                "feature_delta": comp.feature_delta,
                "feature_z": comp.feature_z,
                "cycle_source": sc.source,
            }
        )
        ctx.log(f"trial {trial.id}: {comp.n_cycles} cycles, distance {comp.distance_mean:.4g}")
    ctx.progress(1.0, "storing comparisons")

    def store(db: Session, job_id: int) -> None:
        from xcski.store.models import Comparison as ComparisonRow

        for trial_id, data, distance, deltas in stored:
            db.add(
                ComparisonRow(
                    trial_id=trial_id,
                    baseline_id=p.baseline_id,
                    distance=distance,
                    aligned={"aligned": data["aligned"]},
                    feature_deltas=deltas,
                    data=data,
                    job_id=job_id,
                )
            )

    summary = {
        "baseline_id": p.baseline_id,
        "signal": baseline.signal,
        "unit": baseline.unit,
        "trials": per_trial,
    }
    arrays = {
        "baseline_json": np.array(json.dumps(baseline.to_dict())),
        "comparisons_json": np.array(json.dumps([d for _, d, _, _ in stored])),
    }
    return JobOutput(summary=summary, arrays=arrays, store=store)


def _stored(arrays: dict[str, np.ndarray]) -> tuple[dtw_engine.Baseline, list[dtw_engine.Comparison]]:
    baseline = dtw_engine.Baseline.from_dict(json.loads(str(arrays["baseline_json"])))
    comps = [dtw_engine.Comparison.from_dict(d) for d in json.loads(str(arrays["comparisons_json"]))]
    return baseline, comps


def figures(summary: dict[str, Any], arrays: dict[str, np.ndarray]) -> dict[str, tuple[str, Any]]:
    from xcski.figures.dtw import baseline_envelope_figure, local_deviation_figure

    baseline, comps = _stored(arrays)
    shown = display_baseline(baseline)
    out: dict[str, tuple[str, Any]] = {}
    for k, (trial, comp) in enumerate(zip(summary.get("trials", []), comps, strict=False)):
        c = display_comparison(comp, baseline.unit)
        out[f"envelope_{k}"] = (
            f"{trial['name']}: over the baseline envelope",
            lambda c=c: baseline_envelope_figure(shown, c),
        )
        out[f"deviation_{k}"] = (
            f"{trial['name']}: where in the cycle it differs",
            lambda c=c: local_deviation_figure(c, shown),
        )
    return out


def tables(
    summary: dict[str, Any], arrays: dict[str, np.ndarray]
) -> dict[str, tuple[str, list[str], list[list]]]:
    baseline, comps = _stored(arrays)
    shown = display_baseline(baseline)
    rows = []
    for trial, comp in zip(summary.get("trials", []), comps, strict=False):
        c = display_comparison(comp, baseline.unit)
        for feature in dtw_engine.FEATURES:
            members = shown.member_features[feature]
            rows.append(
                [
                    trial["name"],
                    feature,
                    c.feature_mean[feature],
                    float(np.mean(members)),
                    float(np.std(members, ddof=1)) if members.size > 1 else None,
                    c.feature_delta[feature],
                    c.feature_z[feature],
                ]
            )
        rows.append(
            [
                trial["name"],
                "dtw_distance",
                c.distance_mean,
                float(np.mean(baseline.member_distances)),
                float(np.std(baseline.member_distances, ddof=1)),
                None,
                c.distance_z,
            ]
        )
    clean = [[None if isinstance(v, float) and not np.isfinite(v) else v for v in r] for r in rows]
    return {
        "features": (
            f"Key features vs baseline ({shown.unit or 'signal units'}; timing as cycle fraction)",
            ["recording", "feature", "trial_mean", "baseline_mean", "baseline_sd", "delta", "z"],
            clean,
        )
    }
