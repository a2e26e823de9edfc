"""Job `pole_analysis`: pole angles, pole plant and lift, push-button agreement (thesis ch. 5)."""

from __future__ import annotations

import re
from collections.abc import Mapping
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, Field

from xcski.engines import poles as pole_engine
from xcski.engines.poles import force as force_engine
from xcski.jobs.context import JobContext, JobError, JobOutput, TrialInput
from xcski.jobs.inputs import load_recording
from xcski.jobs.kinds import FieldWords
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
    speed_mps: float | None = Field(
        None,
        ge=0,
        le=15,
        description="skier speed (m/s) for the pole power F_prop·v; empty: the chosen simulation's, or none",
    )
    speed_from_job: int | None = Field(
        None,
        ge=1,
        description="simulation job of this session whose mean speed gives the power (a typed speed wins)",
    )
    speed_marker: str | None = Field(
        None,
        min_length=1,
        max_length=100,
        description="marker of the ticked c3d (pelvis or ski) whose mean speed of travel gives the power "
        "(a typed speed wins; not on a treadmill, where the belt speed is typed)",
    )
    force_offset_s: float | None = Field(
        None,
        ge=-3600,
        le=3600,
        description="manual force-handle clock offset (s), overrides taps/correlation",
    )
    pair_poles: bool = Field(
        True, description="with left and right recordings (side in the name or label): analyse both poles"
    )


def _speed(ctx: JobContext, p: Params) -> tuple[float | None, str]:
    """The skier speed (m/s) for the power F_prop·v and where it came from, in words; (None, why) when no
    speed is known. A typed speed wins; else the mean speed of the chosen simulation job, which must have
    succeeded, be this team's and have read a recording of one of this job's sessions."""
    if p.speed_mps is not None:
        return float(p.speed_mps), f"{p.speed_mps:.2f} m/s, typed in the job's parameters"
    if p.speed_marker is not None:
        return _marker_speed(ctx, p.speed_marker)
    if p.speed_from_job is None:
        return None, (
            "no speed is known (none was typed, and no simulation of this session or c3d marker was chosen)"
        )
    from xcski.store.db import session_scope
    from xcski.store.models import Job, Trial

    sessions = {t.session_id for t in ctx.trials}
    with session_scope(ctx.database_url) as db:
        job = db.get(Job, p.speed_from_job)
        if job is None or job.team_id != ctx.team_id or job.kind != "simulation":
            raise JobError(f"job {p.speed_from_job} (chosen for the speed) is not a simulation of this team")
        ids = [int(i) for i in job.trial_ids or []]
        theirs = {t.session_id for t in db.query(Trial).filter(Trial.id.in_(ids))} if ids else set()
        if not theirs & sessions:
            raise JobError(
                f"simulation job {job.id} (chosen for the speed) did not read this session's recordings"
            )
        mean = (job.result_summary or {}).get("mean_speed") if job.status == "succeeded" else None
        if mean is None or not np.isfinite(float(mean)) or float(mean) < 0:
            raise JobError(
                f"simulation job {job.id} (chosen for the speed) has no mean speed: it has not succeeded"
            )
        return float(
            mean
        ), f"{float(mean):.2f} m/s, the mean speed of simulation job {job.id} of this session"


def _marker_speed(ctx: JobContext, label: str) -> tuple[float, str]:
    """The mean speed of travel of a marker of the ticked c3d recording (engines.poles.force.marker_speed)."""
    c3ds = ctx.trials_of_kind("c3d")
    if not c3ds:
        raise JobError(f"the speed is to come from marker {label}, but no c3d recording is ticked")
    trial = c3ds[0]
    rec = load_recording(trial)
    names = [f"{label}.{a}" for a in "xyz"]
    if not all(n in rec.channels for n in names):
        seen = sorted({c.rsplit(".", 1)[0] for c in rec.channels if c.endswith(".x")})
        raise JobError(
            f"{trial.original_name} has no marker {label}; its markers are "
            + ", ".join(seen[:12])
            + (" …" if len(seen) > 12 else "")
        )
    try:
        speed, travel, span = force_engine.marker_speed(
            rec.time, np.stack([rec.channel(n) for n in names], 1)
        )
    except ValueError as exc:
        raise JobError(f"marker {label} of {trial.original_name} gives no speed: {exc}") from exc
    return speed, (
        f"{speed:.2f} m/s, the mean speed of travel of marker {label} in {trial.original_name} "
        f"({travel:.2f} m in {span:.2f} s)"
    )


FORM = {
    "pole_length": FieldWords("Pole length to the grip sensor", "m", "From the pole tip to the grip sensor."),
    "pair_poles": FieldWords(
        "Analyse both poles", help="With a left and a right recording (side in the file name or label)."
    ),
    "speed_mps": FieldWords(
        "Skier speed", "m/s", "For the pole's propulsive power; leave empty when not known."
    ),
    "speed_marker": FieldWords(
        "Speed from a marker",
        help="A pelvis or ski marker of the ticked c3d; its mean speed of travel gives the power.",
        advanced=True,
    ),
    "speed_from_job": FieldWords(
        "Speed from simulation job",
        help="Its mean speed gives the power; a typed speed wins.",
        advanced=True,
    ),
    "sync": FieldWords(
        "Line up the clocks with the three taps", help="Taps at the start and end of the session."
    ),
    "orientation_method": FieldWords(
        "Pole angle method",
        help="How roll and pitch are computed from the gyro and accelerometer.",
        advanced=True,
        choices={
            "pole": "Ours (tracks the gyro bias at rest)",
            "mcginnis": "Thesis method (McGinnis et al.)",
            "vqf": "VQF filter",
        },
    ),
    "mcginnis_prefilter": FieldWords(
        "Smooth the gyro first (thesis method only)",
        help="Low-pass at 10 Hz before integrating.",
        advanced=True,
    ),
    "primary": FieldWords(
        "Pole plant and lift from",
        help="Which detector the cycle table uses.",
        advanced=True,
        choices={
            "pendulum": "Pendulum model (thesis, default)",
            "velocity_ratio": "Velocity ratio",
            "fasel": "Fasel et al.",
            "myklebust": "Myklebust et al.",
        },
    ),
    "grip_trial_id": FieldWords(
        "Grip recording number", help="Which IMU recording is the grip.", advanced=True
    ),
    "tip_trial_id": FieldWords("Tip recording number", help="Which IMU recording is the tip.", advanced=True),
    "grip_offset": FieldWords(
        "Grip sensor position", "m", "From the tip, in sensor axes, e.g. [0, 0, 1.45].", advanced=True
    ),
    "tip_offset": FieldWords(
        "Tip sensor position", "m", "From the tip, in sensor axes, e.g. [0, 0, 0.1].", advanced=True
    ),
    "button_offset_s": FieldWords(
        "Button clock offset", "s", "Set by hand instead of the taps.", advanced=True
    ),
    "tip_offset_s": FieldWords(
        "Tip sensor clock offset", "s", "Set by hand instead of the taps.", advanced=True
    ),
    "force_offset_s": FieldWords(
        "Force handle clock offset", "s", "Set by hand instead of the taps.", advanced=True
    ),
    "button_stable": FieldWords(
        "Button debounce", "samples", "Samples a button state must hold to count.", advanced=True
    ),
    "tolerance_s": FieldWords(
        "Event matching window", "s", "Largest gap between a detected event and the button's.", advanced=True
    ),
}


def check_inputs(trial_kinds: list[str], params: Mapping[str, Any] | None = None) -> None:
    if "imu_csv" not in trial_kinds:
        raise ValueError("a pole analysis needs the grip IMU recording (IMU CSV)")
    extra = [k for k in trial_kinds if k not in ("imu_csv", "button_log", "pole_force", "c3d")]
    if extra:
        raise ValueError(
            f"a pole analysis takes IMU, contact-button and pole-force recordings (and a c3d for the speed), "
            f"not {extra[0]}"
        )
    if trial_kinds.count("c3d") > 1:
        raise ValueError("choose at most one c3d recording (its marker gives the skier's speed)")
    if "c3d" in trial_kinds and not (params or {}).get("speed_marker"):
        raise ValueError(
            "a c3d recording is read only for the speed: name its marker in 'Speed from a marker'"
        )
    if (
        trial_kinds.count("imu_csv") > 4
        or trial_kinds.count("button_log") > 2
        or trial_kinds.count("pole_force") > 2
    ):
        raise ValueError(
            "choose at most two IMU recordings (grip and tip), one button log and one force log per pole"
        )


_SIDE_WORDS = {"left": "left", "l": "left", "vasen": "left", "right": "right", "r": "right", "oikea": "right"}


def side_of(trial: TrialInput) -> str | None:
    """``left``/``right`` from the recording's ``side`` metadata, else from its label or file name words
    (``left_grip.csv``, ``R tip``, ``vasen``); None when neither or both sides are named."""
    side = str(trial.meta.get("side") or "").strip().lower()
    if side in ("left", "right"):
        return side
    text = f"{trial.original_name.rsplit('.', 1)[0]} {trial.meta.get('label', '')}".lower()
    found = {_SIDE_WORDS[w] for w in re.split(r"[^a-z]+", text) if w in _SIDE_WORDS}
    return found.pop() if len(found) == 1 else None


def _pick(
    ctx: JobContext, p: Params, side: str | None = None
) -> tuple[TrialInput, TrialInput | None, TrialInput | None]:
    imus = ctx.trials_of_kind("imu_csv")
    buttons = ctx.trials_of_kind("button_log")
    if side is not None:  # one pole of a pair: its own recordings (the trial ids choose within them)
        imus = [t for t in imus if side_of(t) == side]
        buttons = [t for t in buttons if side_of(t) == side]
    by_id = {t.id: t for t in imus}
    grip = by_id.get(p.grip_trial_id) if p.grip_trial_id else None
    if p.grip_trial_id and grip is None and side is None:
        raise JobError(
            f"recording {p.grip_trial_id} (chosen as grip IMU) is not among the chosen IMU recordings"
        )
    grip = grip or next(
        (t for t in imus if "grip" in (t.original_name + t.meta.get("label", "")).lower()), imus[0]
    )
    rest = [t for t in imus if t.id != grip.id]
    if p.tip_trial_id and side is None:
        tip = by_id.get(p.tip_trial_id)
    else:
        tip = by_id.get(p.tip_trial_id) if p.tip_trial_id in by_id else None
        tip = tip or next(
            (t for t in rest if "tip" in (t.original_name + t.meta.get("label", "")).lower()), None
        )
        tip = tip or (rest[0] if rest else None)
    return grip, tip, buttons[0] if buttons else None


def _sides(ctx: JobContext, p: Params) -> list[str | None]:
    """``["left", "right"]`` when both poles have an IMU recording (and pairing is on), else ``[None]``."""
    named = {side_of(t) for t in ctx.trials_of_kind("imu_csv")}
    return ["left", "right"] if p.pair_poles and {"left", "right"} <= named else [None]


def _force_for(ctx: JobContext, side: str | None, grip_side: str | None) -> tuple[Any, TrialInput] | None:
    """The axial force of this pole from a pole-force recording: its own side's file, else a file with
    left/right columns (or one column, when only one force file was chosen)."""
    forces = ctx.trials_of_kind("pole_force")
    if not forces:
        return None
    want = side or grip_side
    own = [t for t in forces if want is not None and side_of(t) == want]
    trial = own[0] if own else next((t for t in forces if side_of(t) is None), None)
    if trial is None:
        if side is None and len(forces) == 1:
            trial = forces[0]
        else:
            return None
    rec = load_recording(trial)
    try:
        return (rec.time, rec.side(want or "force")), trial
    except KeyError:
        if side is None and len(rec.channels) == 1:
            return (rec.time, rec.channel(rec.channels[0])), trial
        raise JobError(
            f"{trial.original_name}: which pole is this? It has {', '.join(rec.channels)} forces; name the "
            "IMU recordings left/right (or set their side)"
        ) from None


def _run_side(
    ctx: JobContext, p: Params, side: str | None, lo: float, hi: float, speed: float | None = None
) -> tuple[pole_engine.PoleAnalysis, dict[str, Any]]:
    """One pole: its grip (and tip, button, force) recordings through ``analyze``; progress in [lo, hi]."""
    grip_t, tip_t, button_t = _pick(ctx, p, side)
    ctx.progress(lo, f"reading {grip_t.original_name}")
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
    force_t = None
    if "force" in grip.channels:  # axial pole force logged with the grip IMU (N), on its samples
        kwargs["force"] = grip.channel("force")
    else:
        found = _force_for(ctx, side, side_of(grip_t))
        if found is not None:  # a force handle's own log: synchronised by the engine (taps / correlation)
            (f_time, f_axial), force_t = found
            kwargs.update(force=f_axial, force_time=f_time)
    if speed is not None and "force" in kwargs:
        kwargs["speed"] = speed
    manual: dict[str, float] = {}
    if p.button_offset_s is not None:
        manual["button"] = p.button_offset_s
    if p.tip_offset_s is not None:
        manual["tip"] = p.tip_offset_s
    if p.force_offset_s is not None:
        manual["force"] = p.force_offset_s

    def engine_progress(f: float, stage: str) -> None:
        ctx.progress(lo + 0.03 + (hi - lo - 0.03) * f, f"{side} pole: {stage}" if side else stage)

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
    inputs = {
        "grip": grip_t.original_name,
        "tip": tip_t.original_name if tip_t else None,
        "button": button_t.original_name if button_t else None,
    }
    if force_t is not None:
        inputs["force"] = force_t.original_name
    return result, inputs


def _power_note(speed: float | None, source: str, has_force: bool) -> dict[str, Any]:
    """What the page says about the power P = F_prop·v: the speed used and its source, or why none."""
    if not has_force:
        text = (
            "No power: no pole force was recorded (a force handle or a force column), so F_prop is unknown."
        )
        return {"speed_mps": None, "source": None, "power": False, "text": text}
    if speed is None:
        return {"speed_mps": None, "source": None, "power": False, "text": f"No power: {source}."}
    text = f"Power P = F_prop·v with v = {source}."
    return {"speed_mps": speed, "source": source, "power": True, "text": text}


def run(ctx: JobContext) -> JobOutput:
    p = Params.model_validate(ctx.params)
    sides = _sides(ctx, p)
    speed, source = _speed(ctx, p)
    if sides == [None]:
        result, inputs = _run_side(ctx, p, None, 0.02, 0.95, speed)
        summary = result.summary()
        summary["inputs"] = inputs
        summary["cycle_rows"] = result.cycle_rows()
        summary["power"] = _power_note(speed, source, result.axial is not None)
        ctx.log(summary["power"]["text"])
        return JobOutput(summary=jsonsafe(summary), arrays=result.to_arrays())
    # both poles: each analysed on its own clock, the right one put on the left grip's by their taps (the
    # athlete taps both poles together); the left pole's results fill the page as for one pole
    left, left_in = _run_side(ctx, p, "left", 0.02, 0.48, speed)
    right, right_in = _run_side(ctx, p, "right", 0.48, 0.94, speed)
    warnings = []
    clock = None
    if p.sync and left.grip_taps is not None and right.grip_taps is not None:
        try:
            clock = pole_engine.fit_clock(right.grip_taps, left.grip_taps)
        except pole_engine.SyncError as exc:
            warnings.append(f"left/right: {exc}; the two grips' clocks are taken as equal")
    else:
        warnings.append("left/right: no taps in both grips; the two grips' clocks are taken as equal")
    pair = pole_engine.pair_poles(left.cycles, right.cycles, clock)
    summary = left.summary()
    summary["warnings"] = [
        *summary.get("warnings", []),
        *(f"right pole: {w}" for w in right.warnings),
        *warnings,
    ]
    summary["inputs"] = {"left": left_in, "right": right_in}
    summary["cycle_rows"] = left.cycle_rows()
    summary["right"] = {k: v for k, v in right.summary().items() if k not in ("params",)}
    summary["right"]["cycle_rows"] = right.cycle_rows()
    summary["bilateral"] = pair.summary()
    summary["bilateral_rows"] = pair.rows()
    summary["power"] = _power_note(speed, source, left.axial is not None or right.axial is not None)
    ctx.log(summary["power"]["text"])
    arrays = left.to_arrays()
    arrays.update({f"right_{k}": v for k, v in right.to_arrays().items()})
    arrays.update(pair.to_arrays())
    return JobOutput(summary=jsonsafe(summary), arrays=arrays)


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


def power_sentence(summary: dict[str, Any]) -> str:
    """The page's sentence on the power: which speed and from where, or why there is none (results stored
    before the power note existed say what their parameters held)."""
    note = summary.get("power")
    if isinstance(note, dict) and note.get("text"):
        return str(note["text"])
    v = (summary.get("params") or {}).get("speed_mps")
    if v is None:
        return "No power: no speed is known."
    return f"Power P = F_prop·v with v = {float(v):.2f} m/s, typed in the job's parameters."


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
    if "axial_force" in arrays and "propulsive_force" in arrays:
        out["force"] = (
            "Pole force: axial and propulsive (N)"
            + (" — left pole" if "bilateral" in summary else "")
            + f". {power_sentence(summary)}",
            lambda: pole_figures.force_figure(arrays),
        )
    if "lr_offset_s" in arrays and arrays["lr_offset_s"].size:
        out["bilateral"] = (
            "Both poles: left/right plant offset and symmetry",
            lambda: pole_figures.bilateral_figure(arrays),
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
    power = power_sentence(summary)
    if rows:
        columns = list(rows[0])
        out["cycles"] = (
            f"Per-cycle timing and angles (angles in degrees, times in s; {method_label(summary)}). {power}",
            columns,
            [[r.get(c) for c in columns] for r in rows],
        )
    right = (summary.get("right") or {}).get("cycle_rows") or []
    if right:
        if "cycles" in out:
            title, columns_left, values = out["cycles"]
            out["cycles"] = (f"Left pole: {title}", columns_left, values)
        columns = list(right[0])
        out["cycles_right"] = (
            "Right pole: per-cycle timing and angles "
            f"(angles in degrees, times in s; {method_label(summary)}). {power}",
            columns,
            [[r.get(c) for c in columns] for r in right],
        )
    both = summary.get("bilateral_rows") or []
    if both:
        columns = list(both[0])
        out["bilateral"] = (
            "Both poles per cycle: L/R offset (ms, % of cycle), pattern, left/right values and symmetry "
            "indices (L − R)/mean × 100 %",
            columns,
            [[r.get(c) for c in columns] for r in both],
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
