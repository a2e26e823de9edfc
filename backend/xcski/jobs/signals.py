"""From a recording to the cycles of one signal (e.g. right-knee flexion per gait cycle).

Shared by the baseline and comparison jobs so a baseline and the trials compared with it are cut and
filtered the same way (thesis §4.3: filter, offset, cycles from events or peaks).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Literal

import numpy as np

from xcski import io as readers
from xcski.engines import technique as dtw_engine
from xcski.jobs.context import JobError, TrialInput
from xcski.jobs.inputs import load_recording

CycleSource = Literal["auto", "events", "peaks", "whole"]
ANGLE_UNITS = ("rad",)


@dataclass(frozen=True)
class SignalCycles:
    signal: str
    unit: str
    fs: float
    cycles: list[np.ndarray]
    source: str  # how the cycles were found


def signal_names(recording: readers.Recording) -> list[str]:
    """Signals a coach can build a baseline on: angles first (c3d model outputs, MVNX joint angles)."""
    angles = [c for c, u in zip(recording.channels, recording.units, strict=True) if u in ANGLE_UNITS]
    return angles or list(recording.channels)


def _fill_gaps(values: np.ndarray, name: str, file: str) -> np.ndarray:
    bad = ~np.isfinite(values)
    if bad.all():
        raise JobError(f"{file}: the signal '{name}' has no valid samples")
    if bad.mean() > 0.2:
        raise JobError(
            f"{file}: the signal '{name}' is missing in {bad.mean():.0%} of the frames "
            "(markers hidden?); choose another recording"
        )
    if bad.any():  # short occlusions: linear interpolation, as gap filling in Nexus would
        idx = np.arange(values.size)
        values = values.copy()
        values[bad] = np.interp(idx[bad], idx[~bad], values[~bad])
    return values


def _side(signal: str) -> str:
    head = signal.split(".")[0].lower()
    if head.startswith(("r", "jright")) or "right" in head:
        return "right"
    if head.startswith(("l", "jleft")) or "left" in head:
        return "left"
    return ""


def _strike_events(recording: readers.Recording, side: str) -> np.ndarray:
    """Foot-strike times of one side from c3d EVENT (context Left/Right, or labels like RHS/LHS)."""
    times = []
    for e in recording.events:
        label, ctx = e.label.lower(), e.context.lower()
        strike = "strike" in label or label.endswith("hs") or "heel" in label
        if not strike:
            continue
        if (ctx and ctx.startswith(side[:1])) or (not ctx and label.startswith(side[:1])):
            times.append(e.time)
    return np.array(sorted(times))


def cycles_of(
    trial: TrialInput,
    signal: str,
    *,
    cycle_source: CycleSource = "auto",
    min_cycle_s: float = 0.4,
    lowpass_hz: float | None = 12.0,
) -> SignalCycles:
    file = trial.original_name
    recording = load_recording(trial)
    if signal not in recording.channels:
        raise JobError(f"{file} has no signal '{signal}'. It has: {', '.join(signal_names(recording)[:12])}")
    unit = recording.units[recording.channels.index(signal)]
    fs = float(recording.rate)
    values = _fill_gaps(np.asarray(recording.channel(signal), dtype=float), signal, file)
    if lowpass_hz and fs > 2.5 * lowpass_hz and values.size > 30:
        values = dtw_engine.lowpass(values, fs, cutoff=lowpass_hz, order=4)
    source: str = cycle_source
    events = np.zeros(0, dtype=np.int64)
    if cycle_source in ("auto", "events"):
        strikes = _strike_events(recording, _side(signal))
        if strikes.size >= 2:
            t0 = float(recording.time[0])
            events = dtw_engine.events_from_times(strikes, fs, t0=t0)
            events = events[(events >= 0) & (events <= values.size)]
            source = "foot-strike events"
        elif cycle_source == "events":
            raise JobError(
                f"{file} has fewer than two foot-strike events for the {_side(signal) or 'chosen'} "
                "side; use cycles from peaks instead"
            )
    if events.size < 2 and cycle_source in ("auto", "peaks"):
        try:
            events = dtw_engine.find_cycle_events(values, fs, min_period_s=min_cycle_s)
            source = "signal peaks"
        except ValueError as exc:
            raise JobError(f"{file}: no cycles found in '{signal}' ({exc})") from exc
    if events.size < 2:
        if cycle_source == "peaks":
            raise JobError(f"{file}: fewer than two peaks in '{signal}'; try a shorter minimum cycle time")
        cycles, source = [values], "whole recording"
    else:
        cycles = dtw_engine.split_cycles(values, events)
    cycles = [c for c in cycles if c.size >= 5]
    if not cycles:
        raise JobError(f"{file}: the cycles of '{signal}' are too short to compare")
    return SignalCycles(signal=signal, unit=unit, fs=fs, cycles=cycles, source=source)


def display_baseline(baseline: dtw_engine.Baseline) -> dtw_engine.Baseline:
    """Angles in degrees for the coach (SI radians inside, degrees only at the edges)."""
    if baseline.unit != "rad":
        return baseline
    k = 180.0 / np.pi
    feats = {
        n: (v * k if n in ("peak", "range_of_motion") else v) for n, v in baseline.member_features.items()
    }
    return replace(
        baseline,
        template=baseline.template * k,
        envelope_mean=baseline.envelope_mean * k,
        envelope_sd=baseline.envelope_sd * k,
        members_aligned=baseline.members_aligned * k,
        member_features=feats,
        unit="deg",
    )


def display_comparison(comparison: dtw_engine.Comparison, unit: str) -> dtw_engine.Comparison:
    if unit != "rad":
        return comparison
    k = 180.0 / np.pi
    scaled = ("peak", "range_of_motion")
    at = dict(comparison.amplitude_timing)
    for name in ("template", "amplitude", "amplitude_mean", "amplitude_sd", "peak_amplitude"):
        if name in at and at[name] is not None:
            at[name] = (np.asarray(at[name], dtype=float) * k).tolist()
    return replace(
        comparison,
        amplitude_timing=at,
        aligned=comparison.aligned * k,
        local_deviation=comparison.local_deviation * k,
        features={n: (v * k if n in scaled else v) for n, v in comparison.features.items()},
        feature_mean={n: (v * k if n in scaled else v) for n, v in comparison.feature_mean.items()},
        feature_delta={n: (v * k if n in scaled else v) for n, v in comparison.feature_delta.items()},
    )
