"""Public entry point: ``simulate(model=1|2, preset=..., strokes=..., overrides=..., measurements=...)``."""

from __future__ import annotations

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
from xcski.engines.simulation.presets import resolve_params
from xcski.engines.simulation.reference import reference_stroke
from xcski.engines.simulation.result import SimulationResult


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
        ref = reference_stroke(T, float(params["mass"]) * float(params["g"]))
        sig = StrokeSignals(
            tau=ref.tau,
            push_force=ref.push_force,
            shank_roll=ref.shank_roll,
            shank_pitch=ref.shank_pitch,
            thigh_pitch=ref.shank_pitch - ref.knee_flexion,
        )
        signals = [sig] * strokes
        durations = [T] * strokes
        sides = [1 if k % 2 == 0 else -1 for k in range(strokes)]
        info["inputs"] = "synthetic reference stroke (not measured)"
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
    setup = build_setup(model, preset, strokes, overrides, measurements)
    if progress is not None:
        progress(0.0, "set-up")
    return run(setup, progress)


__all__ = ["SimulationError", "build_setup", "simulate"]
