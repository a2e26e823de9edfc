"""Public entry point: ``simulate(model=1|2, preset=..., strokes=..., overrides=..., measurements=...)``,
the set-up it builds (``build_setup``) and many what-if variants at once (``sweep``).

Named ``pipeline`` (it was ``api.py``, the name of the HTTP package) and on top of the module graph:
it imports engine, reduced and steady; none of them imports it.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from concurrent.futures import Executor
from typing import Any

import numpy as np

from xcski.engines.simulation.engine import (
    ModelSetup,
    Progress,
    SimulationError,
    StrokeSignals,
    build_segments,
    build_strokes,
    point_vector,
    run,
    scalars,
)
from xcski.engines.simulation.measurements import Measurements, prepare_measurements
from xcski.engines.simulation.parameters import PARAMETERS
from xcski.engines.simulation.presets import resolve_params
from xcski.engines.simulation.reduced import (
    WHAT_IF_KEYS,
    WhatIfContext,
    _apply_changes,
    plausibility_flags,
    what_if,
    what_if_context,
    with_inputs,
)
from xcski.engines.simulation.reference import reference_stroke
from xcski.engines.simulation.result import SimulationResult
from xcski.engines.simulation.steady import build_cycle, periodic_orbit


def build_setup(
    model: int = 1,
    preset: str = "thesis",
    strokes: int = 30,
    overrides: dict[str, Any] | None = None,
    measurements: Measurements | None = None,
) -> ModelSetup:
    """Resolve parameters and inputs into a :class:`ModelSetup` (no integration yet)."""
    params = resolve_params(model, preset, strokes, overrides)
    seg = build_segments(params)
    points, hip = point_vector(params, seg)
    scal = scalars(params, seg)
    info: dict[str, Any] = {}
    measured_force = measured_points = measured_t = None
    if measurements is None:
        T = float(params["stroke_time"])
        durations = [T] * strokes
        sides = [1 if k % 2 == 0 else -1 for k in range(strokes)]

        # the reference push is given in the preset athlete's body weights, so it is the same force in
        # newtons whatever mass the run is given (a mass change does not re-calibrate, parameters.py)
        cal_weight = float(resolve_params(model, preset, strokes, None)["mass"]) * float(params["g"])

        def signals_for(scale: float, n: int) -> list[StrokeSignals]:
            ref = reference_stroke(T, cal_weight, lateral_scale=scale)
            sig = StrokeSignals(
                tau=ref.tau,
                push_force=ref.push_force,
                shank_roll=ref.shank_roll,
                shank_pitch=ref.shank_pitch,
                thigh_pitch=ref.shank_pitch - ref.knee_flexion,
            )
            return [sig] * n

        # calibrate on the preset's own values except the few the parameter table marks as re-calibrating
        # (the reference stroke's duration, the numerics): a changed μ, drag, mass, slope, skating angle or
        # start speed then acts on the same push in newtons, exactly as what_if() does on the base run
        cal = resolve_params(
            model,
            preset,
            strokes,
            {k: v for k, v in (overrides or {}).items() if k in PARAMETERS and PARAMETERS[k].recalibrates},
        )
        cal_seg = build_segments(cal)
        cal_points, _ = point_vector(cal, cal_seg)
        scale = _steady_lateral_scale(
            model, cal, cal_seg, cal_points, hip, scalars(cal, cal_seg), signals_for, T
        )
        signals = signals_for(scale, strokes)
        info["inputs"] = "synthetic reference stroke (not measured)"
        info["reference_lateral_scale"] = scale
    else:
        prep = prepare_measurements(
            measurements, model=model, strokes=strokes, skating_angle_deg=float(params["skating_angle_deg"])
        )
        signals, durations, sides = prep.signals, prep.durations, prep.sides
        params["stroke_time"] = float(np.mean(durations))
        params["strokes"] = len(signals)
        if "mu" not in (overrides or {}):  # eq. 2.24 from the gliding ski unless μ is given
            params["mu"] = prep.mu
            scal = scalars(params, seg)
        measured_force, measured_points, measured_t = prep.glide_force, prep.points, prep.t
        info["inputs"] = "measurements"
        info["mu_measured"] = prep.mu
    stroke_objs, fit_info = build_strokes(params, signals, durations, sides)
    info.update(fit_info)
    return ModelSetup(
        model=model,
        params=params,
        segments=seg,
        points=points,
        hip_on_thigh=hip,
        scal=scal,
        strokes=stroke_objs,
        measured_force=measured_force,
        measured_points=measured_points,
        measured_t=measured_t,
        info=info,
    )


def _steady_lateral_scale(
    model: int, params: dict[str, Any], seg: Any, points: Any, hip: Any, scal: Any, signals_for: Any, T: float
) -> float:
    """Scale of the synthetic stroke's lateral push that makes it a steady stroke at the preset's v0.

    The glide speed at the start of the third stroke (after one left and one right stroke) must equal the
    start speed.  It is affine in the push scale up to the small speed dependence of drag, so two secant
    steps on the exact reduced model (:mod:`reduced`) settle it.  The reference stroke is synthetic: this
    only makes the bundled input self-consistent; it is reported as ``reference_lateral_scale``.
    """
    p2 = dict(params)
    p2["strokes"] = 3
    tables = None

    def start_speed(scale: float) -> float:
        nonlocal tables
        strokes_, _ = build_strokes(p2, signals_for(scale, 3), [T] * 3, [1, -1, 1])
        setup = ModelSetup(
            model=model, params=p2, segments=seg, points=points, hip_on_thigh=hip, scal=scal, strokes=strokes_
        )
        # the kinematics do not depend on the push scale: tabulate them once, re-tabulate the force
        ctx = what_if_context(setup) if tables is None else with_inputs(tables, setup)
        tables = ctx
        res = what_if(ctx, full_outputs=False)
        k = int(np.flatnonzero(res.stroke_index == 2)[0])
        return float(np.linalg.norm(res.qd[k, 0:3]) - np.linalg.norm(res.qd[0, 0:3]))

    a, b = 0.0, 1.0
    fa, fb = start_speed(a), start_speed(b)
    for _ in range(4):
        if fb == fa or abs(fb) < 1e-10:
            break
        a, b, fa = b, b - fb * (b - a) / (fb - fa), fb
        fb = start_speed(b)
    return float(b)


def simulate(
    model: int = 1,
    preset: str = "thesis",
    strokes: int = 30,
    overrides: dict[str, Any] | None = None,
    measurements: Measurements | None = None,
    progress: Progress | None = None,
) -> SimulationResult:
    """Run skier model 1 or 2 (thesis ch. 2/3) for ``strokes`` alternating strokes.

    ``overrides`` replaces preset values (see :mod:`presets`; unknown keys raise ValueError).
    ``measurements`` (binding forces, markers) replaces the bundled synthetic reference stroke.
    ``progress(fraction, stage)`` is called after every stroke.
    """
    if progress is not None and not callable(progress):
        raise ValueError("progress must be callable(fraction, stage)")
    if progress is not None:
        progress(0.0, "set-up")  # before it: the stroke laws' fits are most of its time
    setup = build_setup(model, preset, strokes, overrides, measurements)
    return run(setup, progress)


def _sweep_batch(args: tuple[WhatIfContext, list[dict[str, Any]]]) -> list[dict[str, Any]]:
    ctx, batch = args
    out = []
    for changes in batch:
        res = what_if(ctx, full_outputs=False, **changes)
        params, masses, scal = _apply_changes(ctx.setup, changes)
        orbit = periodic_orbit(build_cycle(ctx, params, masses, scal))
        steady = None if orbit is None else orbit.mean_speed
        out.append(
            {
                "changes": changes,
                "mean_speed": res.mean_speed,
                "final_speed": float(res.com_speed[-1]),
                "steady_speed": steady,
                "flags": plausibility_flags(res, steady),
            }
        )
    return out


def sweep(
    variants: Iterable[Mapping[str, Any]],
    executor: Executor | None = None,
    base: SimulationResult | ModelSetup | WhatIfContext | None = None,
    batches: int = 8,
) -> list[dict[str, Any]]:
    """Evaluate many what-if variants of ``base`` (default: model 1, thesis preset, 30 strokes).

    Each variant is a dict of what-if changes.  With an ``executor`` (any concurrent.futures.Executor,
    e.g. a ProcessPoolExecutor or a dask ``distributed`` client's executor) variants run in parallel;
    results come back in the order given: ``{"changes", "mean_speed", "final_speed", "steady_speed",
    "flags"}`` (steady_speed: the cyclic steady state at the same force profile, steady.py; flags:
    sentences on what leaves plausible skiing, :func:`plausibility_flags`).
    """
    ctx = what_if_context(base if base is not None else build_setup())
    todo = [dict(v) for v in variants]
    for ch in todo:
        bad = sorted(set(ch) - set(WHAT_IF_KEYS))
        if bad:
            raise ValueError(f"sweep variant {ch} has unsupported keys {bad}; allowed {WHAT_IF_KEYS}")
    if executor is None:
        return _sweep_batch((ctx, todo))
    # a few batches, so the context is shipped to the workers a few times rather than once per variant
    n_batches = min(len(todo), batches)
    size = -(-len(todo) // n_batches) if todo else 1
    parts = [todo[i : i + size] for i in range(0, len(todo), size)]
    return [r for part in executor.map(_sweep_batch, [(ctx, p) for p in parts]) for r in part]


__all__ = ["SimulationError", "build_setup", "simulate", "sweep"]
