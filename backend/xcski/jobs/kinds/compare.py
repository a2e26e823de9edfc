"""Job `dtw_compare`: recordings against a stored baseline (distance, aligned curves, feature z-scores).

Every feature and the DTW distance get a session-level test (cycles nested in sessions, see
``xcski.engines.technique.stats.session_test``) reported in words — "changed (p = 0.003)" — with its effect
size; the amplitude change and the timing shift along the cycle come from the baseline's registration
(``xcski.engines.technique.registration``).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, Field
from sqlalchemy.orm import Session

from xcski.engines import technique as dtw_engine
from xcski.jobs.context import JobContext, JobError, JobOutput
from xcski.jobs.kinds import FieldWords
from xcski.jobs.kinds.baseline import FORM as BASELINE_FORM
from xcski.jobs.kinds.baseline import MOTION_KINDS
from xcski.jobs.signals import cycles_of, display_baseline, display_comparison
from xcski.store.db import session_scope

FEATURE_WORDS = {
    "peak": "peak value",
    "peak_timing": "timing of the peak",
    "range_of_motion": "range of motion",
    "cycle_time": "cycle time",
    "distance": "shape (DTW distance)",
}


def headline(comp: dtw_engine.Comparison, unit: str) -> str:
    """One sentence for the coach: what changed (tests at 5 %) and where in the cycle."""
    shown = display_comparison(comp, unit)
    u = "deg" if unit == "rad" else unit
    changed = [
        f"{FEATURE_WORDS.get(k, k)} {t['verdict']}"
        + (f", effect {t['effect_size']:+.2g} baseline SD" if t.get("effect_size") is not None else "")
        for k, t in comp.tests.items()
        if t.get("changed")
    ]
    parts = ["; ".join(changed) if changed else "nothing changed at the 5 % level"]
    at = shown.amplitude_timing
    if at:
        z = at.get("peak_amplitude_z")
        spread = f" ({z:+.2g} baseline SD)" if z is not None else ""
        parts.append(
            f"largest amplitude change {at['peak_amplitude']:+.3g} {u} at "
            f"{100 * at['peak_phase']:.0f} % of the cycle{spread}"
        )
        parts.append(
            f"largest timing shift {100 * at['peak_timing']:+.2g} % of the cycle at "
            f"{100 * at['peak_timing_phase']:.0f} %"
        )
    return "; ".join(parts) + "."


class Params(BaseModel):
    baseline_id: int = Field(..., ge=1, description="the baseline to compare with")
    cycle_source: Literal["auto", "events", "peaks", "whole"] = "auto"
    min_cycle_s: float = Field(0.4, gt=0.05, le=10, description="shortest plausible cycle (s)")
    lowpass_hz: float | None = Field(12.0, gt=0, le=200, description="low-pass cut-off (Hz)")
    exclude_cycles: dict[str, list[int]] = Field(
        default_factory=dict,
        description="cycles to leave out per recording: {recording id: [cycle numbers from 1]}",
    )


# the cycle cutting is the baseline's own (baseline.FORM): one wording for the same parameters
FORM = {
    "baseline_id": FieldWords("Baseline number", help="The athlete's baseline to compare with."),
    **{k: BASELINE_FORM[k] for k in ("cycle_source", "min_cycle_s", "lowpass_hz", "exclude_cycles")},
}


def check_inputs(trial_kinds: list[str], params: Mapping[str, Any] | None = None) -> None:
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
    cycle_rows: list[list[list[Any]]] = []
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
            every = dtw_engine.compare_to_baseline(cycles, baseline)
        except ValueError as exc:
            raise JobError(f"{trial.original_name} could not be compared: {exc}") from exc
        # Outliers are judged among all cycles of the recording and only marked: the coach decides.
        outliers = dtw_engine.cycle_outliers([c.size for c in cycles], every.distances, fs=baseline.fs)
        excluded = sorted(set(p.exclude_cycles.get(str(trial.id), [])))
        wrong = [n for n in excluded if not 1 <= n <= len(cycles)]
        if wrong:
            raise JobError(
                f"{trial.original_name} has cycles 1–{len(cycles)}; cycle {wrong[0]} cannot be excluded"
            )
        kept = [c for k, c in enumerate(cycles) if k + 1 not in excluded]
        if not kept:
            raise JobError(f"{trial.original_name}: every cycle was excluded; keep at least one")
        comp = every if not excluded else dtw_engine.compare_to_baseline(kept, baseline)
        cycle_rows.append(
            [
                [
                    trial.original_name,
                    k + 1,
                    c.size / baseline.fs,
                    float(d),
                    outliers.reasons[k] or None,
                    k + 1 in excluded,
                ]
                for k, (c, d) in enumerate(zip(cycles, every.distances, strict=True))
            ]
        )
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
                "feature_effect": comp.feature_effect,
                "verdicts": {k: t["verdict"] for k, t in comp.tests.items()},
                "p_values": {k: t["p"] for k, t in comp.tests.items()},
                "test_method": next(iter(comp.tests.values()))["method"] if comp.tests else "",
                "headline": f"Cycles from {sc.source}. " + headline(comp, baseline.unit),
                "cycle_source": sc.source,
                "outlier_cycles": [{"cycle": k + 1, "why": r} for k, r in enumerate(outliers.reasons) if r],
                "excluded_cycles": excluded,
            }
        )
        ctx.log(f"recording {trial.id}: {comp.n_cycles} cycles, distance {comp.distance_mean:.4g}")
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
        "cycles_json": np.array(json.dumps(cycle_rows)),
    }
    return JobOutput(summary=summary, arrays=arrays, store=store)


def _stored(arrays: dict[str, np.ndarray]) -> tuple[dtw_engine.Baseline, list[dtw_engine.Comparison]]:
    baseline = dtw_engine.Baseline.from_dict(json.loads(str(arrays["baseline_json"])))
    comps = [dtw_engine.Comparison.from_dict(d) for d in json.loads(str(arrays["comparisons_json"]))]
    return baseline, comps


def figures(summary: dict[str, Any], arrays: dict[str, np.ndarray]) -> dict[str, tuple[str, Any]]:
    from xcski.figures.dtw import (
        amplitude_deviation_figure,
        baseline_envelope_figure,
        local_deviation_figure,
        timing_shift_figure,
    )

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
        if c.amplitude_timing:
            unit = shown.unit or "signal units"
            out[f"amplitude_{k}"] = (
                f"{trial['name']}: amplitude change along the cycle",
                lambda c=c, unit=unit: amplitude_deviation_figure(
                    c.amplitude_timing, unit=unit, signal=shown.signal or "signal"
                ),
            )
            out[f"timing_{k}"] = (
                f"{trial['name']}: timing shift along the cycle",
                lambda c=c: timing_shift_figure(c.amplitude_timing),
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
        tests = c.tests

        def verdict(name: str, tests: dict[str, Any] = tests) -> list[Any]:
            t = tests.get(name, {})
            return [t.get("p"), t.get("verdict"), t.get("method")]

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
                    c.feature_effect.get(feature),
                    c.feature_z[feature],
                    *verdict(feature),
                ]
            )
        ref = baseline.reference_distances
        rows.append(
            [
                trial["name"],
                "dtw_distance",
                c.distance_mean,
                float(np.mean(ref)),
                float(np.std(ref, ddof=1)),
                c.distance_mean - float(np.mean(ref)),
                c.distance_effect,
                c.distance_z,
                *verdict("distance"),
            ]
        )
    clean = [[None if isinstance(v, float) and not np.isfinite(v) else v for v in r] for r in rows]
    out = {
        "features": (
            f"Key features vs baseline ({shown.unit or 'signal units'}; timing as cycle fraction). "
            "effect = delta / SD of one baseline cycle; z = delta / SE of the session mean (the spread of "
            "the baseline's session means, or the standard error with one baseline session); p from the "
            "session test (cycles nested in sessions), distance one-sided",
            [
                "recording",
                "feature",
                "trial_mean",
                "baseline_mean",
                "baseline_sd",
                "delta",
                "effect",
                "z",
                "p",
                "verdict",
                "test",
            ],
            clean,
        )
    }
    if "cycles_json" in arrays:
        out["cycles"] = (
            "Cycles (from 1; outliers marked with why — exclude them with exclude_cycles and re-run)",
            ["recording", "cycle", "duration_s", "dtw_distance", "outlier", "excluded"],
            [r for trial_rows in json.loads(str(arrays["cycles_json"])) for r in trial_rows],
        )
    phase_rows = []
    for trial, comp in zip(summary.get("trials", []), comps, strict=False):
        at = display_comparison(comp, baseline.unit).amplitude_timing
        if not at:
            continue
        for i, u in enumerate(at["phase"]):
            phase_rows.append(
                [
                    trial["name"],
                    100.0 * u,
                    at["amplitude_mean"][i],
                    at["amplitude_sd"][i],
                    100.0 * at["timing_mean"][i],
                    100.0 * at["timing_sd"][i],
                ]
            )
    if phase_rows:
        u = shown.unit or "units"
        out["amplitude_timing"] = (
            "Amplitude change and timing shift per phase of the cycle (after registration)",
            [
                "recording",
                "cycle_percent",
                f"amplitude_{u}",
                f"baseline_sd_{u}",
                "timing_percent",
                "baseline_sd_percent",
            ],
            [[None if isinstance(v, float) and not np.isfinite(v) else v for v in r] for r in phase_rows],
        )
    return out


what_if = None  # no quick re-run for this kind (JobKind.what_if)
