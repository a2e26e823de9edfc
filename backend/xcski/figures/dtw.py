"""Figures of the DTW engine (thesis ch. 4): raw vs aligned sequences (Figs. 4.2, 4.3), baseline envelope
with a trial overlaid, local deviation along the cycle, feature means ± SD (Fig. 4.4), evolution over
sessions, and amplitude deviation / timing shift per phase after registration.  Plain functions
returning ``plotly.graph_objects.Figure``; Okabe–Ito palette via ``style``.
"""

from __future__ import annotations

import datetime as dt
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import plotly.graph_objects as go
from numpy.typing import ArrayLike

from xcski.engines.technique import Baseline, Comparison, Evolution, MeanSD
from xcski.figures.style import OKABE_ITO, figure

__all__ = [
    "aligned_sequences_figure",
    "amplitude_deviation_figure",
    "baseline_envelope_figure",
    "evolution_figure",
    "feature_means_figure",
    "local_deviation_figure",
    "raw_sequences_figure",
    "timing_shift_figure",
]

FEATURE_LABELS = {
    "peak": "peak value",
    "peak_timing": "timing of the peak (% of cycle)",
    "range_of_motion": "range of motion",
    "cycle_time": "cycle time (s)",
    "distance": "DTW distance to baseline",
}


def _rgba(hex_colour: str, alpha: float) -> str:
    h = hex_colour.lstrip("#")
    r, g, b = (int(h[k:k + 2], 16) for k in (0, 2, 4))
    return f"rgba({r},{g},{b},{alpha})"


def raw_sequences_figure(a: ArrayLike, b: ArrayLike, fs_a: float, fs_b: float, *,
                         names: tuple[str, str] = ("Vicon", "Xsens"), signal: str = "knee flexion–extension",
                         unit: str = "deg") -> go.Figure:
    """Two recordings of the same angle on their own time axes (Fig. 4.2)."""
    xa, xb = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return figure(
        f"{signal}: raw sequences", "time (s)", f"{signal} ({unit})",
        [go.Scatter(x=np.arange(xa.size) / fs_a, y=xa, name=names[0], mode="lines"),
         go.Scatter(x=np.arange(xb.size) / fs_b, y=xb, name=names[1], mode="lines")],
    )


def aligned_sequences_figure(a: ArrayLike, b: ArrayLike, path: ArrayLike, *,
                             names: tuple[str, str] = ("Vicon", "Xsens"),
                             signal: str = "knee flexion–extension", unit: str = "deg") -> go.Figure:
    """Both sequences along the warping path (Fig. 4.3): sample ``k`` shows ``a[i_k]`` and ``b[j_k]``."""
    xa, xb = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    p = np.asarray(path, dtype=np.int64)
    if p.ndim != 2 or p.shape[1] != 2:
        raise ValueError(f"path must be a k×2 array of index pairs, got shape {p.shape}")
    k = np.arange(len(p))
    return figure(
        f"{signal}: after DTW alignment", "warping-path step (samples)", f"{signal} ({unit})",
        [go.Scatter(x=k, y=xa[p[:, 0]], name=names[0], mode="lines"),
         go.Scatter(x=k, y=xb[p[:, 1]], name=names[1], mode="lines")],
    )


def _cycle_axis(n: int) -> np.ndarray:
    return 100.0 * np.arange(n) / n


def baseline_envelope_figure(baseline: Baseline, comparison: Comparison | None = None, *,
                             cycle: int | None = None, unit: str | None = None) -> go.Figure:
    """Template and mean ± SD envelope over the cycle; a compared cycle (``cycle``) or the mean of all
    compared cycles overlaid."""
    u = unit if unit is not None else (baseline.unit or "signal units")
    sig = baseline.signal or "signal"
    x = _cycle_axis(baseline.template.size)
    lo = baseline.envelope_mean - baseline.envelope_sd
    hi = baseline.envelope_mean + baseline.envelope_sd
    band = _rgba(OKABE_ITO[0], 0.2)
    traces: list[go.Scatter] = [
        go.Scatter(x=np.concatenate((x, x[::-1])), y=np.concatenate((hi, lo[::-1])), fill="toself",
                   fillcolor=band, line={"width": 0}, name="baseline mean ± SD", hoverinfo="skip"),
        go.Scatter(x=x, y=baseline.template, name=f"template ({baseline.n_members} cycles)", mode="lines",
                   line={"color": OKABE_ITO[0]}),
    ]
    if comparison is not None and cycle is None and _registered(comparison):
        return _technique_band_figure(baseline, comparison, u, sig)
    if comparison is not None:
        if cycle is None:
            y, label = comparison.aligned.mean(axis=0), f"trial, mean of {comparison.n_cycles} cycles"
        else:
            if not 0 <= cycle < comparison.n_cycles:
                raise ValueError(f"cycle {cycle} does not exist (the comparison has {comparison.n_cycles})")
            y, label = comparison.aligned[cycle], f"trial cycle {cycle + 1}"
        traces.append(go.Scatter(x=x, y=y, name=label, mode="lines", line={"color": OKABE_ITO[3]}))
    return figure(f"{sig}: baseline envelope", "cycle (%)", f"{sig} ({u})", traces)


def _registered(comparison: Comparison) -> bool:
    at = comparison.amplitude_timing or {}
    return bool(at.get("amplitude") and at.get("amplitude_sd") and at.get("template"))


def _floats(v: Sequence[Any]) -> np.ndarray:
    return np.asarray(
        [
            [np.nan if x is None else x for x in r] if isinstance(r, list) else (np.nan if r is None else r)
            for r in v
        ],
        dtype=float,
    )


def _technique_band_figure(baseline: Baseline, comparison: Comparison, unit: str, sig: str) -> go.Figure:
    """The session against the baseline after registration in time (what a coach compares): baseline
    template ± SD band, each session cycle, the session mean, and the parts of the cycle where that mean
    leaves the band shaded.  DTW-aligned curves would hide an amplitude change by warping it away."""
    from xcski.figures.headline import out_of_band
    from xcski.figures.labels import signal_label

    at = comparison.amplitude_timing
    x = 100.0 * _floats(at["phase"])
    template = _floats(at["template"])
    sd = _floats(at["amplitude_sd"])
    rows = _floats(at["amplitude"])
    mean_dev = _floats(at["amplitude_mean"])
    name = signal_label(sig)
    u = "°" if unit == "deg" else unit
    traces: list[go.Scatter] = [
        go.Scatter(
            x=np.concatenate((x, x[::-1])),
            y=np.concatenate((template + sd, (template - sd)[::-1])),
            fill="toself",
            fillcolor=_rgba(OKABE_ITO[0], 0.2),
            line={"width": 0},
            name="baseline mean ± SD",
            hoverinfo="skip",
        ),
        go.Scatter(x=x, y=template, name="baseline mean", mode="lines", line={"color": OKABE_ITO[0]}),
    ]
    for k, row in enumerate(rows):
        traces.append(
            go.Scatter(
                x=x,
                y=template + row,
                mode="lines",
                name="session cycles",
                showlegend=k == 0,
                legendgroup="cycles",
                hoverinfo="skip",
                line={"color": _rgba(OKABE_ITO[7], 0.3), "width": 1},
            )
        )
    traces.append(
        go.Scatter(
            x=x,
            y=template + mean_dev,
            name=f"session mean ({rows.shape[0]} cycles)",
            mode="lines",
            line={"color": OKABE_ITO[3], "width": 2.5},
        )
    )
    shapes = [
        {
            "type": "rect",
            "xref": "x",
            "yref": "paper",
            "x0": a,
            "x1": b,
            "y0": 0,
            "y1": 1,
            "fillcolor": _rgba(OKABE_ITO[1], 0.18),
            "line": {"width": 0},
            "layer": "below",
        }
        for a, b in out_of_band(x, mean_dev, sd)
    ]
    if shapes:  # a legend entry for the shading (shapes have none)
        traces.append(
            go.Scatter(
                x=[None],
                y=[None],
                mode="markers",
                name="outside the band",
                marker={"symbol": "square", "size": 12, "color": _rgba(OKABE_ITO[1], 0.5)},
            )
        )
    return figure(
        f"{name}: session against the baseline", "cycle (%)", f"{name.lower()} ({u})", traces, shapes=shapes
    )


def local_deviation_figure(comparison: Comparison, baseline: Baseline | None = None, *,
                           unit: str | None = None) -> go.Figure:
    """Trial − template along the cycle (where the technique differs), each cycle and their mean; with the
    baseline, its ± SD band around zero for scale."""
    default_unit = baseline.unit if baseline is not None and baseline.unit else "signal units"
    u = unit if unit is not None else default_unit
    n = comparison.local_deviation.shape[1]
    x = _cycle_axis(n)
    traces: list[go.Scatter] = []
    if baseline is not None:
        sd = baseline.envelope_sd
        traces.append(go.Scatter(x=np.concatenate((x, x[::-1])), y=np.concatenate((sd, -sd[::-1])),
                                 fill="toself", fillcolor=_rgba(OKABE_ITO[0], 0.2), line={"width": 0},
                                 name="baseline ± SD", hoverinfo="skip"))
    for k, dev in enumerate(comparison.local_deviation):
        traces.append(go.Scatter(x=x, y=dev, mode="lines", name=f"cycle {k + 1}", showlegend=k == 0,
                                 legendgroup="cycles", line={"color": _rgba(OKABE_ITO[7], 0.25), "width": 1}))
    traces.append(go.Scatter(x=x, y=comparison.local_deviation.mean(axis=0), mode="lines", name="mean",
                             line={"color": OKABE_ITO[3], "width": 2}))
    return figure("Local deviation from the baseline", "cycle (%)", f"trial − template ({u})", traces)


def feature_means_figure(groups: Mapping[str, MeanSD], *, feature: str = "maximum knee flexion",
                         unit: str = "deg") -> go.Figure:
    """Mean ± SD of a feature per group (Fig. 4.4: maximum knee angle per gait cycle, left and right)."""
    names = list(groups)
    return figure(
        f"{feature}: mean ± SD", "group", f"{feature} ({unit})",
        [go.Bar(x=names, y=[groups[g].mean for g in names], marker={"color": OKABE_ITO[0]},
                error_y={"type": "data", "array": [0.0 if np.isnan(groups[g].sd) else groups[g].sd
                                                   for g in names], "color": OKABE_ITO[3]},
                text=[f"n={groups[g].n}" for g in names], name=feature)],
    )


def evolution_figure(evo: Evolution, features: Sequence[str] = ("distance",), *,
                     units: Mapping[str, str] | None = None, baseline_name: str = "") -> go.Figure:
    """Per-session means ± SD over time: ``"distance"`` and/or feature names (``peak``, ``peak_timing``,
    ``range_of_motion``, ``cycle_time``); several series share the y axis, so pass comparable ones.

    The x axis is a calendar: one session is one dated point (with a fortnight around it, not plotly's
    milliseconds around one instant). A distance cannot go below zero, so its error bar stops there.
    """
    traces: list[go.Scatter] = []
    for k, name in enumerate(features):
        if name == "distance":
            y, sd = evo.distance_mean, evo.distance_sd
        elif name in evo.feature_mean:
            y, sd = evo.feature_mean[name], evo.feature_sd[name]
            if name == "peak_timing":
                y, sd = 100.0 * y, 100.0 * sd
        else:
            raise ValueError(f"unknown series {name!r}; use 'distance' or one of {sorted(evo.feature_mean)}")
        sd = np.nan_to_num(np.asarray(sd, dtype=float))
        y = np.asarray(y, dtype=float)
        below = np.minimum(sd, np.maximum(y, 0.0)) if name == "distance" else sd
        # lists, not arrays: plotly would write arrays as base64 blobs the page and tests cannot read
        traces.append(go.Scatter(x=[str(d)[:10] for d in evo.dates], y=y.tolist(), mode="lines+markers",
                                 name=FEATURE_LABELS.get(name, name),
                                 error_y={"type": "data", "symmetric": False, "array": sd.tolist(),
                                          "arrayminus": below.tolist()},
                                 line={"color": OKABE_ITO[k % len(OKABE_ITO)]}))
    if len(features) == 1:
        label = FEATURE_LABELS.get(features[0], features[0])
        unit = (units or {}).get(features[0])
        y_title = f"{label} ({unit})" if unit else label
    else:
        y_title = "value" + (f" ({', '.join(f'{k}: {v}' for k, v in units.items())})" if units else "")
    title = f"Technique evolution against {baseline_name}" if baseline_name else "Technique evolution"
    xaxis: dict[str, object] = {"title": {"text": "session date"}, "type": "date", "tickformat": "%d %b %Y"}
    dates = sorted({str(d)[:10] for d in evo.dates})
    if len(dates) == 1:  # one session: a dated point in the middle of a fortnight
        day = dt.date.fromisoformat(dates[0])
        xaxis["range"] = [(day - dt.timedelta(days=7)).isoformat(), (day + dt.timedelta(days=7)).isoformat()]
    fig = figure(title, "session date", y_title, traces)
    fig.update_layout(xaxis=xaxis)
    if "distance" in features:
        fig.update_yaxes(rangemode="tozero")
    return fig


def _per_phase(at: Mapping[str, object], mean_key: str, sd_key: str, rows_key: str, scale: float,
               colour: int, label: str) -> list[go.Scatter]:
    x = 100.0 * np.asarray(at["phase"], dtype=float)
    mean = scale * np.asarray(at[mean_key], dtype=float)
    sd = scale * np.nan_to_num(np.asarray(at[sd_key], dtype=float))
    traces: list[go.Scatter] = [
        go.Scatter(x=np.concatenate((x, x[::-1])), y=np.concatenate((sd, -sd[::-1])), fill="toself",
                   fillcolor=_rgba(OKABE_ITO[0], 0.2), line={"width": 0}, name="baseline ± SD",
                   hoverinfo="skip")]
    for k, row in enumerate(np.asarray(at[rows_key], dtype=float)):
        traces.append(go.Scatter(x=x, y=scale * row, mode="lines", name=f"cycle {k + 1}", showlegend=k == 0,
                                 legendgroup="cycles", line={"color": _rgba(OKABE_ITO[7], 0.25), "width": 1}))
    traces.append(go.Scatter(x=x, y=mean, mode="lines", name=label,
                             line={"color": OKABE_ITO[colour], "width": 2}))
    return traces


def amplitude_deviation_figure(amplitude_timing: Mapping[str, object], *, unit: str = "signal units",
                               signal: str = "signal") -> go.Figure:
    """Amplitude deviation per phase after registration (registered trial − baseline template; the part
    of the difference that is not a shift in time), each cycle, the session mean and the baseline's ±SD."""
    from xcski.figures.labels import signal_label

    at = amplitude_timing
    unit = "°" if unit == "deg" else unit
    signal = signal_label(signal)
    space = "" if unit == "°" else " "
    traces = _per_phase(at, "amplitude_mean", "amplitude_sd", "amplitude", 1.0, 3, "session mean")
    peak = _number(at, "peak_amplitude")
    where = 100.0 * _number(at, "peak_phase")
    title = f"{signal}: amplitude change along the cycle (largest {peak:+.3g}{space}{unit} at {where:.0f} %)"
    return figure(title,
                  "cycle (%)", f"amplitude deviation ({unit})", traces)


def _number(values: Mapping[str, object], key: str) -> float:
    """A scalar of the amplitude/timing summary (its values are arrays and numbers, typed object)."""
    value = values[key]
    if not isinstance(value, int | float | np.floating | np.integer):
        raise TypeError(f"amplitude/timing summary: {key} is {type(value).__name__}, not a number")
    return float(value)


def timing_shift_figure(amplitude_timing: Mapping[str, object]) -> go.Figure:
    """Timing shift per phase (% of the cycle; > 0: the trial reaches that point of the baseline's cycle
    later), each cycle, the session mean and the baseline's ±SD."""
    at = amplitude_timing
    traces = _per_phase(at, "timing_mean", "timing_sd", "timing", 100.0, 2, "session mean")
    peak = 100.0 * _number(at, "peak_timing")
    where = 100.0 * _number(at, "peak_timing_phase")
    return figure(f"Timing along the cycle (largest shift {peak:+.2g} % of the cycle at {where:.0f} %)",
                  "cycle (%)", "timing shift (% of cycle, later > 0)", traces)
