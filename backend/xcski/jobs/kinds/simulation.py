"""Job `simulation`: the skate-skier multibody models (thesis ch. 2–3) on measured or bundled strokes."""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Mapping
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, Field, field_validator, model_validator

from xcski.engines import simulation as sim
from xcski.engines.simulation.parameters import PARAMETERS, WHAT_IF_KEYS, refusal
from xcski.jobs.context import JobContext, JobError, JobOutput, TrialInput
from xcski.jobs.inputs import load_recording
from xcski.jobs.kinds import FieldWords

# c3d marker labels (Plug-in Gait) used for the leg Euler angles of model 2 (§3.3).
MARKERS = {
    "left_ankle": "LANK",
    "left_knee": "LKNE",
    "left_hip": "LASI",
    "right_ankle": "RANK",
    "right_knee": "RKNE",
    "right_hip": "RASI",
}


class AthleteParams(BaseModel):
    height: float | None = Field(None, gt=0.5, lt=2.6, description="body height (m); else the athlete's")
    mass: float | None = Field(None, gt=15, lt=250, description="body mass (kg); else the athlete's")
    sex: Literal["male", "female"] | None = Field(
        None, description="segment table of de Leva (1996); else the athlete's"
    )


# What a sweep may vary: the what-if keys of the one parameter table, with its ranges.
SWEEP_RANGES: dict[str, tuple[float, float]] = {
    k: (float(PARAMETERS[k].lo or 0.0), float(PARAMETERS[k].hi or 0.0)) for k in WHAT_IF_KEYS
}
SWEEP_MAX_VARIANTS = 400
# Least time between two stroke progress writes of the job row (the page's bar moves 10 times a second).
STROKE_REPORT_S = 0.1
SweepKey = Literal["mu", "cd_a", "mass", "slope_deg", "skating_angle_deg"]


def sweep_variants(grid: Mapping[str, list[float]]) -> tuple[list[str], list[dict[str, float]]]:
    """Every combination of the grid's values, keys in what-if order (mu, cd_a, mass, slope, angle)."""
    keys = [k for k in SWEEP_RANGES if k in grid]
    return keys, [
        dict(zip(keys, combo, strict=True)) for combo in itertools.product(*(grid[k] for k in keys))
    ]


class Params(BaseModel):
    model: Literal[1, 2] = Field(
        1, description="1: prismatic knee (ch. 2); 2: revolute knee, measured angles (ch. 3)"
    )
    preset: Literal["thesis", "field"] = Field(
        "thesis", description="thesis: Tables 2.2/2.3/3.1; field: measured ski–snow friction and drag area"
    )
    strokes: int = Field(30, ge=1, le=200, description="number of strokes (alternating legs)")
    reference_stroke: bool = Field(
        False,
        description=(
            "run on the thesis's reference stroke (synthetic, not a measurement) when no binding-force "
            "recording is chosen; without it such a run is refused rather than made up"
        ),
    )
    athlete: AthleteParams = Field(default_factory=AthleteParams)
    overrides: dict[str, float | int | str | bool] = Field(
        default_factory=dict, description="preset values to change, e.g. mu, cd, skating_angle_deg"
    )
    sweep: dict[SweepKey, list[float]] = Field(
        default_factory=dict,
        description=(
            'what-if grid re-run after the simulation, e.g. {"mu": [0.02, 0.03], "cd_a": [0.3, 0.4]}: '
            f"every combination (at most {SWEEP_MAX_VARIANTS}) by the reduced 1-DoF path; on a Dask "
            "cluster the variants fan out over its workers"
        ),
    )

    @field_validator("sweep")
    @classmethod
    def _check_sweep(cls, grid: dict[str, list[float]]) -> dict[str, list[float]]:
        total = 1
        for key, values in grid.items():
            lo, hi = SWEEP_RANGES[key]
            if not values:
                raise ValueError(f"sweep {key}: give at least one value")
            bad = [v for v in values if not (math.isfinite(v) and lo <= v <= hi)]
            if bad:
                raise ValueError(f"sweep {key}: {bad[0]!r} is outside {lo:g}..{hi:g}")
            if len(set(values)) != len(values):
                raise ValueError(f"sweep {key}: values repeat")
            total *= len(values)
        if total > SWEEP_MAX_VARIANTS:
            raise ValueError(f"sweep has {total} combinations; at most {SWEEP_MAX_VARIANTS}")
        return grid

    @model_validator(mode="after")
    def _parameters_from_the_table(self) -> Params:
        # Refused here, at submission, rather than after the simulation ran: the overrides and the sweep
        # keys go through the same parameter table (ranges, models, terrains) as simulate and what_if.
        from xcski.engines.simulation.presets import resolve_params

        try:
            params = resolve_params(self.model, self.preset, self.strokes, dict(self.overrides))
        except ValueError as exc:
            raise ValueError(f"overrides: {exc}") from None
        for key in self.sweep:
            why = refusal(key, self.model, str(params["terrain"]))
            if why is not None:
                raise ValueError(f"sweep {key}: {why}")
        return self


FORM = {
    "model": FieldWords(
        "Skier model",
        help="How the knee is modelled: the first is the thesis's main model.",
        choices={"1": "Sliding knee (thesis ch. 2)", "2": "Hinged knee following measured angles (ch. 3)"},
    ),
    "preset": FieldWords(
        "Snow and air values",
        help="The thesis's friction and drag values, or ones measured on snow.",
        choices={"thesis": "Thesis values (Tables 2.2, 2.3)", "field": "Measured on snow"},
    ),
    "strokes": FieldWords("Number of strokes", help="Strokes to simulate, alternating legs."),
    "reference_stroke": FieldWords(
        "Use the thesis's reference stroke",
        help="Only when no binding-force recording is chosen: a synthetic stroke, not a measurement.",
    ),
    "athlete": FieldWords(
        "Athlete's body values", help="Leave empty to use the athlete's profile (height, mass, sex)."
    ),
    "overrides": FieldWords(
        "Changed model values",
        help='Values of the preset to change, e.g. {"mu": 0.03} (friction) or {"skating_angle_deg": 20}.',
        advanced=True,
    ),
    "sweep": FieldWords(
        "What-if grid",
        help='Re-run every combination after the simulation, e.g. {"mu": [0.02, 0.03]}.',
        advanced=True,
    ),
}


def check_inputs(trial_kinds: list[str], params: Mapping[str, Any] | None = None) -> None:
    """Binding forces (and optionally a c3d with leg markers); without binding forces only as the
    explicit choice of the thesis's synthetic reference stroke, never as a silent fallback."""
    extra = [k for k in trial_kinds if k not in ("binding_force", "c3d")]
    if extra:
        raise ValueError(
            f"a simulation takes a binding-force file and optionally a c3d with leg markers, not {extra[0]}"
        )
    if trial_kinds.count("binding_force") > 1 or trial_kinds.count("c3d") > 1:
        raise ValueError("choose at most one binding-force file and one c3d")
    if "binding_force" not in trial_kinds and not (params or {}).get("reference_stroke"):
        alone = " (a c3d alone gives the leg markers, not the forces)" if "c3d" in trial_kinds else ""
        raise ValueError(
            "a simulation needs a binding-force recording" + alone + ": tick one, or choose "
            "'reference stroke' to run the thesis's synthetic stroke (not a measurement)"
        )


def _measurements(ctx: JobContext, mass: float | None) -> sim.Measurements | None:
    forces = ctx.trials_of_kind("binding_force")
    if not forces:
        return None
    rec = load_recording(forces[0])
    try:
        left, right = rec.left(), rec.right()
    except KeyError as exc:
        raise JobError(
            f"{forces[0].original_name} lacks a force column the simulation needs: {exc.args[0]}"
        ) from exc
    markers: dict[str, np.ndarray] = {}
    marker_rate = None
    c3ds = ctx.trials_of_kind("c3d")
    if c3ds:
        c3d = load_recording(c3ds[0])
        missing = [label for label in MARKERS.values() if f"{label}.x" not in c3d.channels]
        if missing:
            raise JobError(
                f"{c3ds[0].original_name} has no {', '.join(missing)} marker(s); the leg angles of "
                "model 2 need ankle, knee and hip markers of both legs"
            )
        for key, label in MARKERS.items():
            markers[key] = np.stack([c3d.channel(f"{label}.{a}") for a in "xyz"], axis=1)
        marker_rate = c3d.rate
    g = 9.81
    return sim.Measurements(
        force_rate=rec.rate,
        left_force=left,
        right_force=right,
        marker_rate=marker_rate,
        markers=markers,
        body_weight=mass * g if mass else None,
    )


def _athlete_values(ctx: JobContext, p: Params) -> dict[str, dict[str, Any]]:
    """Height, mass and sex the run uses, each with where it came from (parameter, athlete record,
    or the preset's default when neither gives it), so the result can say so."""
    record = ctx.athlete
    given = {"height": p.athlete.height, "mass": p.athlete.mass, "sex": p.athlete.sex}
    stored = {
        "height": record.height_m if record else None,
        "mass": record.mass_kg if record else None,
        # de Leva's tables are male and female; another or no answer keeps the preset's table
        "sex": record.sex if record and record.sex in ("male", "female") else None,
    }
    out: dict[str, dict[str, Any]] = {}
    for key in ("height", "mass", "sex"):
        if key in p.overrides:
            out[key] = {"value": p.overrides[key], "source": "parameter override"}
        elif given[key] is not None:
            out[key] = {"value": given[key], "source": "parameter"}
        elif stored[key] is not None:
            out[key] = {"value": stored[key], "source": "athlete record"}
        else:  # the engine's own choice (the preset's value, or Yeadon's mass): read from the result
            out[key] = {"value": None, "source": f"{p.preset} preset default (not the athlete's)"}
    return out


def run(ctx: JobContext) -> JobOutput:
    p = Params.model_validate(ctx.params)
    athlete_values = _athlete_values(ctx, p)
    overrides: dict[str, Any] = dict(p.overrides)
    for key, used in athlete_values.items():
        if used["value"] is not None:
            overrides.setdefault(key, used["value"])
    mass = athlete_values["mass"]["value"]
    ctx.progress(0.01, "reading recordings")
    measurements = _measurements(ctx, mass)

    share = 0.6 if p.sweep else 0.95  # of the progress bar, for the simulation itself

    last_write = [0.0]

    def engine_progress(f: float, stage: str) -> None:
        # A 30-stroke run reports a stroke every ~25 ms, and each report is a write of the job row
        # (3-4 ms: 0.1 s of a 1.5 s run). A stroke within STROKE_REPORT_S of the last write goes to
        # the technical log only (with its time); the last stroke and every other stage are written.
        now = time.monotonic()
        if stage.startswith("stroke ") and f < 1.0 and now - last_write[0] < STROKE_REPORT_S:
            ctx.log(f"stage: {stage}")
            return
        last_write[0] = now
        ctx.progress(0.02 + share * f, stage)

    try:
        result = sim.simulate(
            model=p.model,
            preset=p.preset,
            strokes=p.strokes,
            overrides=overrides or None,
            measurements=measurements,
            progress=engine_progress,
        )
    except sim.SimulationError as exc:
        raise JobError(f"the simulation did not converge: {exc}") from exc
    except ValueError as exc:
        raise JobError(f"the simulation could not start: {exc}") from exc
    summary = result.summary()
    summary["measured"] = measurements is not None
    for key, used in athlete_values.items():
        if used["value"] is None:
            used["value"] = result.params.get(key)
    # what the result rests on, for the page: the recordings (or the explicit reference stroke) and
    # the athlete's height, mass and sex with where each came from
    summary["athlete_values"] = athlete_values
    summary["inputs_used"] = (
        [{"id": t.id, "name": t.original_name, "kind": t.kind} for t in ctx.trials]
        if measurements is not None
        else [
            {
                "id": None,
                "name": "the thesis's reference stroke (synthetic, not measured)",
                "kind": "reference",
            }
        ]
    )
    ctx.log(
        "athlete values: " + "; ".join(f"{k} {v['value']} ({v['source']})" for k, v in athlete_values.items())
    )
    arrays = result.to_arrays()
    from xcski.engines.simulation.reduced import what_if_context

    ctx.progress(0.02 + share, "steady state")
    context = what_if_context(result)
    # the speed the skier settles at (cyclic steady state), under both effort assumptions
    summary["steady_state"] = sim.steady_state(context)
    # the page's what-if sliders take names, units and ranges from the one parameter table
    summary["what_if_parameters"] = {k: PARAMETERS[k].as_json() for k in WHAT_IF_KEYS}
    if p.sweep:
        grid: dict[str, list[float]] = {k: v for k, v in p.sweep.items()}  # keys: the SweepKey names
        summary["sweep"], sweep_arrays = _run_sweep(ctx, grid, context, start=0.02 + share)
        arrays.update(sweep_arrays)
    return JobOutput(summary=summary, arrays=arrays)


def _run_sweep(
    ctx: JobContext, grid: Mapping[str, list[float]], context: sim.WhatIfContext, start: float
) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Re-run every variant of the grid from the stored run's kinematics (reduced path).

    Inside a Dask task the variants fan out over the cluster (``fan_out_executor``); in the local pool
    they run here, since this job already is one of the pool's parallel jobs. Rounds of variants keep
    the progress bar moving and let a cancel stop the sweep between rounds."""
    from xcski.jobs.executors import fan_out_executor

    keys, variants = sweep_variants(grid)
    ctx.progress(start, f"sweep: preparing {len(variants)} variants")
    rows: list[dict[str, Any]] = []
    with fan_out_executor() as executor:
        where = "sequential in the job's worker"
        if executor is not None:
            from distributed import get_client

            n_workers = len(get_client().scheduler_info().get("workers", {}))
            where = f"Dask cluster ({n_workers} workers)"
        per_round = max(8, -(-len(variants) // 5))
        for i in range(0, len(variants), per_round):
            part = variants[i : i + per_round]
            try:
                rows += sim.sweep(part, executor=executor, base=context, batches=8)
            except ValueError as exc:
                raise JobError(f"the sweep could not run: {exc}") from exc
            ctx.progress(
                start + (1.0 - start) * len(rows) / len(variants), f"sweep: {len(rows)}/{len(variants)}"
            )
    mean = np.array([r["mean_speed"] for r in rows])
    final = np.array([r["final_speed"] for r in rows])
    best = int(np.argmax(mean))
    summary = {
        "keys": keys,
        "variants": len(rows),
        "ran_on": where,
        "fastest": {"changes": rows[best]["changes"], "mean_speed": float(mean[best])},
        # variants outside plausible skiing (too fast on the flat, backwards, pushes > 4 body weights, ...)
        "flagged": [{"changes": r["changes"], "flags": r["flags"]} for r in rows if r.get("flags")],
    }
    values = np.array([[r["changes"][k] for k in keys] for r in rows], dtype=float).reshape(
        len(rows), len(keys)
    )
    return summary, {"sweep_values": values, "sweep_mean_speed": mean, "sweep_final_speed": final}


def result_from_arrays(summary: dict[str, Any], arrays: dict[str, np.ndarray]) -> sim.SimulationResult:
    """Rebuild the engine result from the stored artifact, for the figure builders."""
    names = (
        "t",
        "q",
        "qd",
        "qdd",
        "lam",
        "masses",
        "applied_forces",
        "gravity",
        "ankle_force",
        "com",
        "com_speed",
        "constraint_violation",
        "velocity_violation",
        "joint_points",
        "stroke_index",
        "side",
        "stroke_start",
    )
    series: dict[str, Any] = {n: arrays[n] for n in names}
    return sim.SimulationResult(
        **series,
        mean_speed=float(arrays["mean_speed"]),
        params=dict(summary.get("params") or {}),
        joints={},
        measured_force=arrays.get("measured_force"),
        measured_points=arrays.get("measured_points"),
    )


def figures(summary: dict[str, Any], arrays: dict[str, np.ndarray]) -> dict[str, tuple[str, Any]]:
    from xcski.figures import simulation as sim_figures

    result = result_from_arrays(summary, arrays)
    out: dict[str, tuple[str, Any]] = {
        "forces": (
            "Binding force of the gliding leg: propulsive, lateral, vertical",
            lambda: sim_figures.force_components(result),
        ),
        "speed": ("Speed", lambda: sim_figures.speed(result)),
        "com_xy": ("Centre of mass, X–Y path", lambda: sim_figures.com_path_xy(result)),
        "com_xz": ("Centre of mass, X–Z path", lambda: sim_figures.com_path_xz(result)),
        "leg": ("Leg stick figure over a stroke (animated)", lambda: sim_figures.leg_stick_animation(result)),
    }
    if "sweep_values" in arrays:
        from xcski.figures.sweep import sweep_figure

        keys = list((summary.get("sweep") or {}).get("keys") or [])
        out["sweep"] = (
            "Parameter sweep: mean speed of every variant",
            lambda: sweep_figure(
                keys, arrays["sweep_values"], arrays["sweep_mean_speed"], float(arrays["mean_speed"])
            ),
        )
    if result.measured_force is not None:
        sim_total = np.linalg.norm(result.ankle_force, axis=1)
        measured_total = np.linalg.norm(result.measured_force, axis=1)
        out["bland_altman"] = (
            "Bland–Altman: simulated vs measured total force",
            lambda: sim_figures.bland_altman_plot(sim_total, measured_total),
        )
    return out


def tables(
    summary: dict[str, Any], arrays: dict[str, np.ndarray]
) -> dict[str, tuple[str, list[str], list[list]]]:
    strokes = summary.get("strokes") or []
    columns = [
        "stroke",
        "side",
        "start",
        "peak_propulsive",
        "peak_lateral",
        "peak_vertical",
        "peak_total",
        "mean_speed",
    ]
    out = {
        "strokes": (
            "Per-stroke peaks (N) and mean speed (m/s)",
            columns,
            [[s.get(c) for c in columns] for s in strokes],
        )
    }
    if "sweep_values" in arrays:
        keys = list((summary.get("sweep") or {}).get("keys") or [])
        base = float(arrays["mean_speed"])
        out["sweep"] = (
            "Parameter sweep: mean and final speed (m/s) of every variant, change against the stored run",
            [*keys, "mean_speed", "final_speed", "delta_mean_speed"],
            [
                [*map(float, v), float(ms), float(fs), float(ms) - base]
                for v, ms, fs in zip(
                    arrays["sweep_values"],
                    arrays["sweep_mean_speed"],
                    arrays["sweep_final_speed"],
                    strict=True,
                )
            ],
        )
    steady = summary.get("steady_state")
    if steady:
        cols = ["effort", "mean_speed", "start_speed", "time_to_95", "push_scale", "mean_propulsive_power"]
        out["steady_state"] = (
            "Steady state: speed (m/s), 95 % time from the recorded start (s), push scale, power (W)",
            cols,
            [
                [key] + [(steady.get(key) or {}).get(c) for c in cols[1:]]
                for key in ("same_force_profile", "same_power")
            ],
        )
    budget = summary.get("energy_budget")
    if budget:
        rows = [[f"work: {k}", v] for k, v in (budget.get("work") or {}).items()]
        rows += [
            [k.replace("_", " "), budget.get(k)]
            for k in (
                "handover_kinetic",
                "handover_potential",
                "kinetic_change",
                "potential_change",
                "residual",
            )
        ]
        out["energy_budget"] = ("Energy budget of the run (J)", ["term", "joules"], rows)
    agreement = summary.get("force_agreement")
    if agreement:
        ba = agreement.get("bland_altman_total", {})
        rows = [[axis, r] for axis, r in (agreement.get("pearson_r") or {}).items()]
        rows.append(["total", agreement.get("pearson_r_total")])
        out["agreement"] = (
            "Simulated vs measured force: Pearson r per component",
            ["component", "pearson_r"],
            rows,
        )
        out["bland_altman"] = ("Bland–Altman of the total force (N)", list(ba), [list(ba.values())])
    return out


_WHAT_IF_CACHE: dict[int, Any] = {}


def _mass(value: float | str | None) -> float | None:
    """An override's mass as a number (the parameter table has already checked it)."""
    return None if value is None else float(value)


def what_if(
    job: Any, inputs: list[TrialInput], changes: dict[str, float], arrays: dict[str, np.ndarray]
) -> tuple[Any, dict[str, Any]]:
    """Re-run a stored simulation with changed μ, cd·A, mass, slope or skating angle (reduced 1-DoF path).

    The kinematic tables of the stored run are built once per job and kept, so a slider move costs only
    the 1-DoF integration (see xcski.engines.simulation.reduced)."""
    from xcski.engines.simulation.reduced import what_if as engine_what_if
    from xcski.engines.simulation.reduced import what_if_context
    from xcski.figures.what_if import what_if_figure

    bad = sorted(set(changes) - set(WHAT_IF_KEYS))
    if bad:
        raise ValueError(f"what-if can change only {', '.join(WHAT_IF_KEYS)}; not {', '.join(bad)}")
    for key, value in changes.items():  # the parameter table's range, before any work (the API's 422)
        PARAMETERS[key].check(value)
    context = _WHAT_IF_CACHE.get(job.id)
    if context is None:
        p = Params.model_validate(job.params)
        params = job.result_summary.get("params") or {}
        overrides = dict(p.overrides)
        for key in ("height", "mass"):
            if key in params:
                overrides.setdefault(key, params[key])
        ctx = JobContext(
            job_id=job.id, team_id=job.team_id, params=job.params, trials=inputs, report=lambda f, s: None
        )
        setup = sim.build_setup(
            p.model, p.preset, p.strokes, overrides or None, _measurements(ctx, _mass(overrides.get("mass")))
        )
        context = what_if_context(setup)
        if len(_WHAT_IF_CACHE) > 16:
            _WHAT_IF_CACHE.pop(next(iter(_WHAT_IF_CACHE)))
        _WHAT_IF_CACHE[job.id] = context
    new = engine_what_if(context, full_outputs=False, **changes)
    label = ", ".join(f"{k} = {v:g}" for k, v in changes.items()) or "unchanged"
    fig = what_if_figure(
        arrays["t"],
        arrays["com_speed"],
        arrays["ankle_force"][:, 0],
        new.t,
        new.com_speed,
        new.ankle_force[:, 0],
        label,
    )
    summary = {
        "changes": changes,
        "mean_speed": float(new.mean_speed),
        "base_mean_speed": float(arrays["mean_speed"]),
        "delta_mean_speed": float(new.mean_speed) - float(arrays["mean_speed"]),
        # the answer to "how fast at the same effort": the cyclic steady state, base and changed
        "steady_state": sim.steady_state(context, **changes),
        "base_steady_state": sim.steady_state(context),
        "warnings": list(new.extra.get("warnings", [])),
    }
    return fig, summary
