"""Job `baseline_build`: an athlete's technique baseline for one signal from chosen reference trials."""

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
from xcski.jobs.signals import cycles_of, display_baseline

MOTION_KINDS = ("c3d", "mvnx", "imu_csv", "binding_force")


class Params(BaseModel):
    signal: str = Field(
        ...,
        min_length=1,
        max_length=100,
        description="channel to track, e.g. RKneeAngles.x (right knee flexion, rad)",
    )
    name: str = Field("", max_length=200, description="label shown to coaches")
    cycle_source: Literal["auto", "events", "peaks", "whole"] = Field(
        "auto", description="cut cycles at foot-strike events, at signal peaks, or use the whole recording"
    )
    min_cycle_s: float = Field(0.4, gt=0.05, le=10, description="shortest plausible cycle (s)")
    lowpass_hz: float | None = Field(
        12.0, gt=0, le=200, description="zero-phase 4th-order Butterworth cut-off (Hz), thesis §4.3"
    )
    metric: Literal["manhattan", "euclidean", "sqeuclidean"] = Field(
        "manhattan", description="DTW local cost"
    )
    step_pattern: Literal["symmetric1", "symmetric2"] = "symmetric1"
    window_fraction: float | None = Field(
        None, ge=0, le=1, description="Sakoe–Chiba band, fraction of length"
    )
    peak: Literal["max", "min"] = Field("max", description="key feature: the cycle's maximum or minimum")
    exclude_cycles: dict[str, list[int]] = Field(
        default_factory=dict,
        description="cycles to leave out per recording: {recording id: [cycle numbers from 1]}",
    )


FORM = {
    "signal": FieldWords(
        "Signal to track", help="The recorded channel, e.g. RKneeAngles.x (right knee flexion)."
    ),
    "name": FieldWords("Name", help="What coaches see."),
    "cycle_source": FieldWords(
        "Where a cycle starts",
        help="Cut the recording into cycles.",
        choices={
            "auto": "Automatic",
            "events": "At foot strikes",
            "peaks": "At the signal's peaks",
            "whole": "The whole recording is one cycle",
        },
    ),
    "peak": FieldWords(
        "Key point of a cycle",
        help="The feature tracked: the highest or the lowest value.",
        choices={"max": "Highest value", "min": "Lowest value"},
    ),
    "min_cycle_s": FieldWords(
        "Shortest cycle", "s", "Shorter pieces are not counted as cycles.", advanced=True
    ),
    "lowpass_hz": FieldWords("Smoothing", "Hz", "Low-pass filter cut-off (thesis §4.3).", advanced=True),
    "metric": FieldWords(
        "Curve distance",
        help="How two curves are compared point by point (dynamic time warping).",
        advanced=True,
        choices={
            "manhattan": "Absolute difference (thesis)",
            "euclidean": "Euclidean",
            "sqeuclidean": "Squared",
        },
    ),
    "step_pattern": FieldWords(
        "Warping steps",
        help="Dynamic time warping step pattern.",
        advanced=True,
        choices={"symmetric1": "Symmetric, unweighted (thesis)", "symmetric2": "Symmetric, diagonal twice"},
    ),
    "window_fraction": FieldWords(
        "Warping limit", "fraction", "How far in time a point may be matched; empty: no limit.", advanced=True
    ),
    "exclude_cycles": FieldWords(
        "Cycles to leave out",
        help='Per recording number, cycle numbers from 1, e.g. {"12": [3]}.',
        advanced=True,
    ),
}


def check_inputs(trial_kinds: list[str], params: Mapping[str, Any] | None = None) -> None:
    if not trial_kinds:
        raise ValueError("choose the reference recordings the baseline is built from")
    wrong = [k for k in trial_kinds if k not in MOTION_KINDS]
    if wrong:
        raise ValueError(
            f"a baseline is built from motion recordings ({', '.join(MOTION_KINDS)}), not {wrong[0]}"
        )


def run(ctx: JobContext) -> JobOutput:
    p = Params.model_validate(ctx.params)
    athletes = {t.athlete_id for t in ctx.trials}
    if len(athletes) != 1:
        raise JobError("all reference recordings of a baseline must belong to the same athlete")
    cycles: list[np.ndarray] = []
    member_ids: list[str] = []
    member_sessions: list[str] = []  # training session of each cycle: the spread of session means
    cycle_numbers: list[tuple[Any, list[int], list[int], str]] = []
    fs = unit = None
    for k, trial in enumerate(ctx.trials):
        ctx.progress(0.3 * k / len(ctx.trials), f"cutting cycles of {trial.original_name}")
        sc = cycles_of(
            trial,
            p.signal,
            cycle_source=p.cycle_source,
            min_cycle_s=p.min_cycle_s,
            lowpass_hz=p.lowpass_hz,
        )
        if fs is not None and abs(sc.fs - fs) > 1e-9:
            # Cycles at another rate would distort the timing features: bring them to the first rate.
            sc_cycles = [dtw_engine.resample(c, sc.fs, fs) for c in sc.cycles]
        else:
            sc_cycles = sc.cycles
        excluded = sorted(set(p.exclude_cycles.get(str(trial.id), [])))
        wrong = [n for n in excluded if not 1 <= n <= len(sc_cycles)]
        if wrong:
            raise JobError(
                f"{trial.original_name} has cycles 1–{len(sc_cycles)}; cycle {wrong[0]} cannot be excluded"
            )
        numbers = [k + 1 for k in range(len(sc_cycles)) if k + 1 not in excluded]
        sc_cycles = [sc_cycles[n - 1] for n in numbers]
        cycle_numbers.append((trial, numbers, excluded, sc.source))
        fs = fs or sc.fs
        unit = unit or sc.unit
        cycles += sc_cycles
        member_ids += [f"{trial.id}:{n}" for n in numbers]
        member_sessions += [str(trial.session_id)] * len(sc_cycles)
        ctx.log(f"recording {trial.id} ({trial.original_name}): {len(sc_cycles)} cycles from {sc.source}")
    if len(cycles) < 2:
        raise JobError("a baseline needs at least two cycles; add another reference recording")
    assert fs is not None

    def engine_progress(f: float, stage: str) -> None:
        ctx.progress(0.3 + 0.65 * f, stage)

    try:
        baseline = dtw_engine.build_baseline(
            cycles,
            fs,
            metric=p.metric,
            step_pattern=p.step_pattern,
            window_fraction=p.window_fraction,
            peak=p.peak,
            member_ids=member_ids,
            member_sessions=member_sessions,
            signal=p.signal,
            unit=unit or "",
            progress=engine_progress,
        )
    except ValueError as exc:
        raise JobError(f"the baseline could not be built: {exc}") from exc
    data = baseline.to_dict()
    athlete_id = next(iter(athletes))
    # Outlier members per recording (length, and in-sample distance to the template), only marked.
    recordings = []
    start = 0
    for trial, numbers, excluded, source in cycle_numbers:
        stop = start + len(numbers)
        lengths = [c.size for c in cycles[start:stop]]
        marks = dtw_engine.cycle_outliers(lengths, baseline.member_distances[start:stop], fs=fs)
        recordings.append(
            {
                "trial_id": trial.id,
                "name": trial.original_name,
                "cycle_source": source,
                "n_cycles": len(numbers),
                "outlier_cycles": [
                    {"cycle": n, "why": r} for n, r in zip(numbers, marks.reasons, strict=True) if r
                ],
                "excluded_cycles": excluded,
            }
        )
        start = stop
    trial_ids = [t.id for t in ctx.trials]

    def store(db: Session, job_id: int) -> None:
        from xcski.store.models import Baseline as BaselineRow

        row = BaselineRow(
            athlete_id=athlete_id,
            name=p.name or p.signal,
            signal=p.signal,
            member_trial_ids=trial_ids,
            template=data["template"],
            envelope={
                "mean": data["envelope_mean"],
                "sd": data["envelope_sd"],
                "member_features": data["member_features"],
            },
            data=data,
            job_id=job_id,
        )
        db.add(row)
        db.flush()
        summary["baseline_id"] = row.id

    summary: dict[str, Any] = {
        "signal": p.signal,
        "unit": unit,
        "fs_hz": fs,
        "n_cycles": len(cycles),
        "n_trials": len(trial_ids),
        "template_length": int(baseline.template.size),
        "member_distance_mean": float(np.mean(baseline.member_distances)),
        # What new cycles are judged against: each member against the template of the others.
        "held_out_distance_mean": float(np.mean(baseline.reference_distances)),
        "n_sessions": len(set(member_sessions)),
        "amplitude_timing": "landmark registration at the cycle's peak (Kneip & Gasser 1992)",
        "recordings": recordings,
        "member_features_mean": {k: float(np.mean(v)) for k, v in baseline.member_features.items()},
    }
    arrays = {
        "template": baseline.template,
        "envelope_mean": baseline.envelope_mean,
        "envelope_sd": baseline.envelope_sd,
        "members_aligned": baseline.members_aligned,
        "baseline_json": np.array(json.dumps(data)),
    }
    return JobOutput(summary=summary, arrays=arrays, store=store)


def stored_baseline(arrays: dict[str, np.ndarray]) -> dtw_engine.Baseline:
    """The full engine Baseline, kept in the artifact as its JSON form (no pickles)."""
    return dtw_engine.Baseline.from_dict(json.loads(str(arrays["baseline_json"])))


def figures(summary: dict[str, Any], arrays: dict[str, np.ndarray]) -> dict[str, tuple[str, Any]]:
    from xcski.figures.dtw import baseline_envelope_figure

    return {
        "envelope": (
            "Baseline template and envelope",
            lambda: baseline_envelope_figure(display_baseline(stored_baseline(arrays))),
        )
    }


def tables(
    summary: dict[str, Any], arrays: dict[str, np.ndarray]
) -> dict[str, tuple[str, list[str], list[list]]]:
    b = display_baseline(stored_baseline(arrays))
    x = 100.0 * np.arange(b.template.size) / b.template.size
    rows = [
        [float(a), float(t), float(m), float(s)]
        for a, t, m, s in zip(x, b.template, b.envelope_mean, b.envelope_sd, strict=True)
    ]
    u = b.unit or "units"
    return {
        "envelope": (
            "Template and envelope over the cycle",
            ["cycle_percent", f"template_{u}", f"mean_{u}", f"sd_{u}"],
            rows,
        )
    }


what_if = None  # no quick re-run for this kind (JobKind.what_if)
