"""Job `pole_analysis`: pole angles, pole plant and lift, push-button agreement (thesis ch. 5)."""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, Field

from xcski.engines import poles as pole_engine
from xcski.jobs.context import JobContext, JobError, JobOutput, TrialInput
from xcski.jobs.inputs import load_recording
from xcski.jsonsafe import jsonsafe


class Params(BaseModel):
    pole_length: float = Field(1.45, gt=0.3, lt=2.5, description="pole tip to grip sensor (m)")
    grip_offset: list[float] | None = Field(
        None,
        min_length=3,
        max_length=3,
        description="tip → grip sensor in sensor axes (m); default [0, 0, L]",
    )
    tip_offset: list[float] | None = Field(
        None,
        min_length=3,
        max_length=3,
        description="tip → tip sensor in sensor axes (m); default [0, 0, 0.1]",
    )
    grip_trial_id: int | None = Field(None, description="which IMU recording is the grip (else the first)")
    tip_trial_id: int | None = Field(None, description="which IMU recording is the tip (else the second)")
    orientation_method: Literal["pole", "mcginnis", "vqf"] = Field(
        "pole", description="pole (ours, default), mcginnis (the thesis method), vqf"
    )
    mcginnis_prefilter: bool = Field(
        True,
        description="thesis method only: low-pass the gyro at 10 Hz before integrating it, as the thesis did "
        "(§5.3); off integrates the raw gyro, which is better on fast motion",
    )
    primary: Literal["pendulum", "velocity_ratio", "fasel", "myklebust"] = Field(
        "pendulum", description="contact method used for the cycle table (hypothesis 2 by default)"
    )
    sync: bool = Field(True, description="synchronise streams with the three taps at start and end")
    button_offset_s: float | None = Field(
        None, ge=-3600, le=3600, description="manual button clock offset (s), overrides the taps"
    )
    tip_offset_s: float | None = Field(None, ge=-3600, le=3600, description="manual tip IMU clock offset (s)")
    button_stable: int = Field(2, ge=1, le=50, description="debounce: samples a button state must hold")
    tolerance_s: float = Field(
        0.1, gt=0, le=1, description="max distance to match an event to the button (s)"
    )


def check_inputs(trial_kinds: list[str]) -> None:
    if "imu_csv" not in trial_kinds:
        raise ValueError("a pole analysis needs the grip IMU recording (IMU CSV)")
    extra = [k for k in trial_kinds if k not in ("imu_csv", "button_log")]
    if extra:
        raise ValueError(f"a pole analysis takes IMU and contact-button recordings, not {extra[0]}")
    if trial_kinds.count("imu_csv") > 2 or trial_kinds.count("button_log") > 1:
        raise ValueError("choose at most two IMU recordings (grip and tip) and one button log")


def _pick(ctx: JobContext, p: Params) -> tuple[TrialInput, TrialInput | None, TrialInput | None]:
    imus = ctx.trials_of_kind("imu_csv")
    by_id = {t.id: t for t in imus}
    grip = by_id.get(p.grip_trial_id) if p.grip_trial_id else None
    if p.grip_trial_id and grip is None:
        raise JobError(
            f"recording {p.grip_trial_id} (chosen as grip IMU) is not among the chosen IMU recordings"
        )
    grip = grip or next(
        (t for t in imus if "grip" in (t.original_name + t.meta.get("label", "")).lower()), imus[0]
    )
    rest = [t for t in imus if t.id != grip.id]
    tip = by_id.get(p.tip_trial_id) if p.tip_trial_id else (rest[0] if rest else None)
    buttons = ctx.trials_of_kind("button_log")
    return grip, tip, buttons[0] if buttons else None


def run(ctx: JobContext) -> JobOutput:
    p = Params.model_validate(ctx.params)
    grip_t, tip_t, button_t = _pick(ctx, p)
    ctx.progress(0.02, f"reading {grip_t.original_name}")
    grip = load_recording(grip_t)
    kwargs: dict[str, Any] = {}
    if tip_t is not None:
        tip = load_recording(tip_t)
        kwargs.update(
            tip_acc=tip.acc(),
            tip_gyro=tip.gyro(),
            tip_time=tip.time,
            tip_rate=tip.rate,
            tip_offset=p.tip_offset,
        )
    if button_t is not None:
        button = load_recording(button_t)
        kwargs.update(
            button_time=button.time,
            button_state=button.raw_state if button.raw_state.size else button.data[:, 0],
            button_stable=p.button_stable,
        )
    if "force" in grip.channels:  # axial pole force logged with the grip IMU (N), on its samples
        kwargs["force"] = grip.channel("force")
    manual = {}
    if p.button_offset_s is not None:
        manual["button"] = p.button_offset_s
    if p.tip_offset_s is not None:
        manual["tip"] = p.tip_offset_s

    def engine_progress(f: float, stage: str) -> None:
        ctx.progress(0.05 + 0.9 * f, stage)

    try:
        result = pole_engine.analyze(
            grip.acc(),
            grip.gyro(),
            grip.rate,
            pole_length=p.pole_length,
            grip_offset=p.grip_offset,
            grip_time=grip.time,
            orientation_method=p.orientation_method,
            orientation_gains={"prefilter": p.mcginnis_prefilter}
            if p.orientation_method == "mcginnis"
            else None,
            primary=p.primary,
            sync=p.sync,
            manual_offsets=manual or None,
            tolerance=p.tolerance_s,
            progress=engine_progress,
            **kwargs,
        )
    except pole_engine.SyncError as exc:
        raise JobError(
            f"the recordings could not be synchronised: {exc}. Set the clock offsets by hand "
            "(button_offset_s / tip_offset_s) or switch sync off."
        ) from exc
    except KeyError as exc:
        raise JobError(f"{grip_t.original_name}: {exc.args[0]}") from exc
    except ValueError as exc:
        raise JobError(f"the pole analysis stopped: {exc}") from exc
    summary = result.summary()
    summary["inputs"] = {
        "grip": grip_t.original_name,
        "tip": tip_t.original_name if tip_t else None,
        "button": button_t.original_name if button_t else None,
    }
    summary["cycle_rows"] = result.cycle_rows()
    return JobOutput(summary=jsonsafe(summary), arrays=result.to_arrays())


ORIENTATION_LABELS = {
    "pole": "pole method (ours: rest-tracked bias, pendulum-compensated tilt)",
    "mcginnis": "thesis method (McGinnis et al. 2014 complementary filter)",
    "vqf": "VQF offline (Laidig & Seel 2023)",
}


def method_label(summary: dict[str, Any]) -> str:
    """Which methods produced the page's numbers, in words: orientation (and the thesis method's prefilter
    choice) and the contact method of the cycle table."""
    params = summary.get("params") or {}
    method = str(params.get("orientation_method", "pole"))
    label = ORIENTATION_LABELS.get(method, method)
    if method == "mcginnis":
        pre = (params.get("orientation_gains") or {}).get("prefilter", True)
        label += ", gyro low-passed at 10 Hz first as in the thesis" if pre else ", raw gyro (prefilter off)"
    return f"angles: {label}; events: {summary.get('primary_method', 'pendulum')}"


def figures(summary: dict[str, Any], arrays: dict[str, np.ndarray]) -> dict[str, tuple[str, Any]]:
    from xcski.figures import poles as pole_figures

    methods = method_label(summary)
    out: dict[str, tuple[str, Any]] = {
        "roll_pitch": (
            f"Pole roll and pitch with contact phases ({methods})",
            lambda: pole_figures.roll_pitch_figure(arrays),
        ),
        "acceleration": (
            "Grip acceleration: measured vs inverted pendulum",
            lambda: pole_figures.acceleration_figure(arrays),
        ),
    }
    primary = summary.get("primary_method", "pendulum")
    if arrays.get(f"{primary}_plant_times", np.zeros(0)).size >= 3:
        out["cycle"] = (
            "One poling cycle in detail",
            lambda: pole_figures.cycle_detail_figure(arrays, cycle=1, method=primary),
        )
    if any(k.startswith("validation_") and k.endswith("_diff_ms") for k in arrays):
        out["timing_errors"] = (
            "Event timing vs the push-button, per method",
            lambda: pole_figures.timing_error_histogram(arrays),
        )
    return out


def tables(
    summary: dict[str, Any], arrays: dict[str, np.ndarray]
) -> dict[str, tuple[str, list[str], list[list]]]:
    out: dict[str, tuple[str, list[str], list[list]]] = {}
    rows = summary.get("cycle_rows") or []
    if rows:
        columns = list(rows[0])
        out["cycles"] = (
            f"Per-cycle timing and angles (angles in degrees, times in s; {method_label(summary)})",
            columns,
            [[r.get(c) for c in columns] for r in rows],
        )
    validation = summary.get("validation") or []
    if validation:
        columns = list(validation[0])
        out["validation"] = (
            "Agreement with the push-button (ms)",
            columns,
            [[r.get(c) for c in columns] for r in validation],
        )
    return out


what_if = None  # no quick re-run for this kind (JobKind.what_if)
