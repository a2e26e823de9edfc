"""Figures of the pole engine (thesis ch. 5): roll and pitch with contact phases (Fig. 5.19), one cycle in
detail (Figs. 5.16–5.20), measured vs inverted-pendulum acceleration (Figs. 5.16–5.17), event timing
error histogram per method (Fig. 5.18).

Every builder takes the arrays of a pole analysis — ``PoleAnalysis.to_arrays()`` or the same keys loaded
back from the stored npz — so the API can draw stored results without re-running the engine. Angles are
converted to degrees here, at the edge. Okabe–Ito palette via ``style``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from xcski.figures.style import OKABE_ITO, base_layout, figure

__all__ = [
    "acceleration_figure",
    "bilateral_figure",
    "cycle_detail_figure",
    "force_figure",
    "roll_pitch_figure",
    "timing_error_histogram",
]

METHOD_LABELS = {
    "pendulum": "inverted-pendulum method",
    "velocity_ratio": "velocity-ratio method",
    "fasel": "acceleration-peak method (after Fasel)",
    "myklebust": "jerk method (after Myklebust)",
}


def _need(arrays: Mapping[str, np.ndarray], *keys: str) -> list[np.ndarray]:
    missing = [k for k in keys if k not in arrays]
    if missing:
        raise ValueError(f"pole figure: the result arrays lack {', '.join(missing)}")
    return [np.asarray(arrays[k]) for k in keys]


def _rgba(hex_colour: str, alpha: float) -> str:
    h = hex_colour.lstrip("#")
    r, g, b = (int(h[k : k + 2], 16) for k in (0, 2, 4))
    return f"rgba({r},{g},{b},{alpha})"


def _decimate(n: int, max_points: int) -> slice:
    return slice(None, None, max(1, int(np.ceil(n / max_points))))


def _contact_band(t: np.ndarray, contact: np.ndarray, lo: float, hi: float) -> list[go.Scatter]:
    """Contact phases as one filled step band between ``lo`` and ``hi`` (one trace pair instead of one
    shape per cycle, which would slow the browser down on long sessions)."""
    y = np.where(contact.astype(bool), hi, lo)
    return [
        go.Scatter(
            x=t, y=np.full(t.size, lo), mode="lines", line={"width": 0}, hoverinfo="skip", showlegend=False
        ),
        go.Scatter(
            x=t,
            y=y,
            mode="lines",
            line={"width": 0, "shape": "hv"},
            fill="tonexty",
            fillcolor=_rgba(OKABE_ITO[7], 0.10),
            name="pole contact",
            hoverinfo="skip",
        ),
    ]


def roll_pitch_figure(arrays: Mapping[str, np.ndarray], max_points: int = 20000) -> go.Figure:
    """Roll and pitch (deg) over time with the primary method's contact phases shaded (Fig. 5.19)."""
    t, roll, pitch, contact = _need(arrays, "time", "roll", "pitch", "contact")
    s = _decimate(t.size, max_points)
    r, p = np.degrees(roll[s]), np.degrees(pitch[s])
    lo = float(min(r.min(), p.min())) - 2.0
    hi = float(max(r.max(), p.max())) + 2.0
    traces = [
        *_contact_band(t[s], contact[s], lo, hi),
        go.Scatter(x=t[s], y=p, name="pitch", mode="lines", line={"color": OKABE_ITO[0]}),
        go.Scatter(x=t[s], y=r, name="roll", mode="lines", line={"color": OKABE_ITO[1]}),
    ]
    return figure(
        "Pole roll and pitch with contact phases",
        "time (s)",
        "angle (°)",
        traces,
        yaxis={"title": {"text": "angle (°)"}, "range": [lo, hi]},
    )


def acceleration_figure(arrays: Mapping[str, np.ndarray], max_points: int = 20000) -> go.Figure:
    """Measured grip acceleration (gravity removed) against the inverted-pendulum prediction (eq. 5.3)."""
    t, meas, pred, contact = _need(arrays, "time", "acc_measured", "acc_predicted", "contact")
    s = _decimate(t.size, max_points)
    hi = float(max(meas[s].max(), pred[s].max())) * 1.05 + 1e-9
    traces = [
        *_contact_band(t[s], contact[s], 0.0, hi),
        go.Scatter(
            x=t[s],
            y=meas[s],
            name="measured ‖a‖ (gravity removed)",
            mode="lines",
            line={"color": OKABE_ITO[0]},
        ),
        go.Scatter(
            x=t[s],
            y=pred[s],
            name="inverted pendulum ‖ω̇×r + ω×(ω×r)‖",
            mode="lines",
            line={"color": OKABE_ITO[3]},
        ),
    ]
    return figure(
        "Grip acceleration: measured vs inverted-pendulum prediction",
        "time (s)",
        "acceleration (m/s²)",
        traces,
    )


def force_figure(arrays: Mapping[str, np.ndarray], max_points: int = 20000) -> go.Figure:
    """Axial pole force and its propulsive component F·sin(pitch)·cos(roll) (N) with the contact phases."""
    t, axial, prop, contact = _need(arrays, "time", "axial_force", "propulsive_force", "contact")
    s = _decimate(t.size, max_points)
    a, f = axial[s], prop[s]
    finite = np.isfinite(a)
    hi = float(np.max(a[finite])) * 1.05 + 1e-9 if finite.any() else 1.0
    lo = min(0.0, float(np.nanmin(f)) if np.isfinite(f).any() else 0.0)
    traces = [
        *_contact_band(t[s], contact[s], lo, hi),
        go.Scatter(x=t[s], y=a, name="axial force (N)", mode="lines", line={"color": OKABE_ITO[0]}),
        go.Scatter(
            x=t[s], y=f, name="propulsive force F·sinθ·cosφ (N)", mode="lines", line={"color": OKABE_ITO[2]}
        ),
    ]
    return figure("Pole force: axial and propulsive", "time (s)", "force (N)", traces)


def bilateral_figure(arrays: Mapping[str, np.ndarray]) -> go.Figure:
    """Left/right plant offset per paired cycle (ms) and the poling-time symmetry index (%)."""
    tl, off = _need(arrays, "lr_left_plant_times", "lr_offset_s")
    fig = make_subplots(
        rows=2, cols=1, shared_xaxes=True, vertical_spacing=0.1, subplot_titles=("L/R offset", "symmetry")
    )
    fig.add_trace(go.Scatter(x=tl, y=1e3 * off, name="right − left plant (ms)", mode="lines+markers"), 1, 1)
    for key, label, colour in (
        ("lr_si_poling_time_pct", "poling time SI (%)", OKABE_ITO[2]),
        ("lr_si_impulse_pct", "impulse SI (%)", OKABE_ITO[3]),
    ):
        if key in arrays and np.isfinite(arrays[key]).any():
            fig.add_trace(
                go.Scatter(x=tl, y=arrays[key], name=label, mode="lines+markers", line={"color": colour}),
                2,
                1,
            )
    fig.update_layout(**base_layout("Both poles: timing offset and symmetry", "time (s)", "offset (ms)"))
    fig.update_yaxes(title_text="offset (ms)", row=1, col=1)
    fig.update_yaxes(title_text="(L − R)/mean (%)", row=2, col=1)
    fig.update_xaxes(title_text="left plant time (s)", row=2, col=1)
    return fig


def cycle_detail_figure(
    arrays: Mapping[str, np.ndarray], cycle: int = 0, method: str = "pendulum", margin: float = 0.15
) -> go.Figure:
    """One cycle (plant → next plant): acceleration measured vs predicted with plant/lift and button events
    on top, roll and pitch below (Figs. 5.16–5.20). ``cycle`` counts from 0."""
    t, roll, pitch, meas, pred = _need(arrays, "time", "roll", "pitch", "acc_measured", "acc_predicted")
    plants, lifts = _need(arrays, f"{method}_plant_times", f"{method}_lift_times")
    if not 0 <= cycle < plants.size - 1:
        raise ValueError(
            f"cycle {cycle} does not exist: the result has {max(0, plants.size - 1)} complete cycles"
        )
    t_plant = float(plants[cycle])
    t0, t1 = t_plant - margin, float(plants[cycle + 1]) + margin
    m = (t >= t0) & (t <= t1)
    x = t[m] - t_plant  # time from this cycle's pole plant
    # No subplot titles (the axis titles name each panel) and no text on the event lines: the events are
    # legend entries, so nothing overprints ("button plant" on "plant", titles on axis titles).
    fig = make_subplots(rows=2, cols=1, shared_xaxes=True, vertical_spacing=0.1)
    fig.add_trace(
        go.Scatter(x=x, y=meas[m], name="measured acceleration", line={"color": OKABE_ITO[0]}), 1, 1
    )
    fig.add_trace(go.Scatter(x=x, y=pred[m], name="pendulum prediction", line={"color": OKABE_ITO[3]}), 1, 1)
    fig.add_trace(go.Scatter(x=x, y=np.degrees(pitch[m]), name="pitch", line={"color": OKABE_ITO[2]}), 2, 1)
    fig.add_trace(go.Scatter(x=x, y=np.degrees(roll[m]), name="roll", line={"color": OKABE_ITO[1]}), 2, 1)
    events = [(t_plant, "pole plant (detected)", OKABE_ITO[7], "solid")]
    if np.isfinite(lifts[cycle]):
        events.append((float(lifts[cycle]), "pole lift (detected)", OKABE_ITO[7], "dash"))
    if "button_plant_times" in arrays and "button_lift_times" in arrays:
        for key, label, dash in (
            ("button_plant_times", "plant (push-button)", "dot"),
            ("button_lift_times", "lift (push-button)", "dashdot"),
        ):
            bt = np.asarray(arrays[key])
            for b in bt[(bt >= t0) & (bt <= t1)]:
                events.append((float(b), label, OKABE_ITO[4], dash))
    ranges = []
    for ys in ((meas[m], pred[m]), (np.degrees(pitch[m]), np.degrees(roll[m]))):
        lo = float(min(np.nanmin(y) for y in ys))
        hi = float(max(np.nanmax(y) for y in ys))
        ranges.append((lo - 0.05 * (hi - lo), hi + 0.05 * (hi - lo)))
    shown: set[str] = set()
    for at, label, colour, dash in events:
        for row, (lo, hi) in enumerate(ranges, start=1):
            fig.add_trace(
                go.Scatter(
                    x=[at - t_plant, at - t_plant],
                    y=[lo, hi],
                    mode="lines",
                    name=label,
                    legendgroup=label,
                    showlegend=label not in shown,
                    hoverinfo="name+x",
                    line={"color": colour, "dash": dash, "width": 1.5},
                ),
                row,
                1,
            )
            shown.add(label)
    layout = base_layout(
        f"Cycle {cycle + 1} in detail (events: {METHOD_LABELS.get(method, method)})",
        "time from pole plant (s)",
        "acceleration (m/s²)",
    )
    layout.pop("xaxis")  # only the bottom panel's x axis is titled
    fig.update_layout(**layout, height=560)
    fig.update_yaxes(title_text="acceleration (m/s²)", row=1, col=1, range=list(ranges[0]))
    fig.update_yaxes(title_text="angle (°)", row=2, col=1, range=list(ranges[1]))
    fig.update_xaxes(title_text="time from pole plant (s)", row=2, col=1)
    return fig


def _binned(values: np.ndarray, bin_ms: float) -> tuple[np.ndarray, np.ndarray]:
    """Bin centres and counts of ``values`` in bins ``bin_ms`` wide on multiples of ``bin_ms`` (so
    0 ms is a bin edge and every method's bars line up); empty bins kept, none for no values."""
    if values.size == 0:
        return np.empty(0), np.empty(0, dtype=int)
    first = np.floor(values.min() / bin_ms)
    n = int(np.floor(values.max() / bin_ms) - first) + 1
    edges = (first + np.arange(n + 1)) * bin_ms
    counts, _ = np.histogram(values, edges)
    return edges[:-1] + bin_ms / 2, counts


def timing_error_histogram(
    arrays: Mapping[str, np.ndarray], methods: Sequence[str] | None = None, bin_ms: float = 2.0
) -> go.Figure:
    """Detected − reference event time (ms) per method, plant and lift side by side (Fig. 5.18)."""
    keys = [k for k in arrays if k.startswith("validation_") and k.endswith("_diff_ms")]
    if not keys:
        raise ValueError("pole figure: no validation differences in the result (was a button log given?)")
    found = sorted({k[len("validation_") :].rsplit("_", 3)[0] for k in keys})
    use = list(methods) if methods is not None else found
    # Plant above lift (not side by side): two x-axis titles side by side collide on a phone.
    fig = make_subplots(rows=2, cols=1, shared_xaxes=True, vertical_spacing=0.12)
    for i, m in enumerate(use):
        colour = OKABE_ITO[i % len(OKABE_ITO)]
        for row, event in ((1, "plant"), (2, "lift")):
            key = f"validation_{m}_{event}_diff_ms"
            if key not in arrays:
                continue
            d = np.asarray(arrays[key], dtype=float)
            centres, counts = _binned(d[np.isfinite(d)], bin_ms)
            # Counted here, drawn as bars: a bar chart needs only plotly's basic bundle, which the
            # offline report loads in a fifth of the full bundle's time (figures.report).
            fig.add_trace(
                go.Bar(
                    x=centres,
                    y=counts,
                    width=bin_ms,
                    name=METHOD_LABELS.get(m, m),
                    legendgroup=m,
                    showlegend=row == 1,
                    marker={"color": colour},
                    opacity=0.6,
                    hovertemplate="%{x:.0f} ms: %{y} events",
                ),
                row,
                1,
            )
    layout = base_layout("Event timing error vs the push-button", "", "plant events (count)")
    layout.pop("xaxis")  # only the bottom panel's x axis is titled
    fig.update_layout(**layout, barmode="overlay", height=520)
    fig.update_xaxes(title_text="detected − button (ms)", row=2, col=1)
    fig.update_yaxes(title_text="plant events (count)", row=1, col=1)
    fig.update_yaxes(title_text="lift events (count)", row=2, col=1)
    return fig
