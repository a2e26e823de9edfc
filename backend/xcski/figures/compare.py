"""Compare charts: two (or more) sessions of one athlete or of two athletes, overlaid and side by side, for a
signal over the cycle (0–100 %) or a metric per cycle; and the team's trend of a metric over the season.

Each builder takes plain numbers (means, SDs, per-cycle values, already in display units: degrees for
angles) and returns a ``plotly.graph_objects.Figure``. Lists, not arrays, so the page and the tests read
the JSON numbers directly.
"""

from __future__ import annotations

import datetime as dt
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from xcski.figures.style import OKABE_ITO, base_layout, figure


def _rgba(hex_colour: str, alpha: float) -> str:
    h = hex_colour.lstrip("#")
    r, g, b = (int(h[k : k + 2], 16) for k in (0, 2, 4))
    return f"rgba({r},{g},{b},{alpha})"


def _axis(label: str, unit: str) -> str:
    return f"{label} ({unit})" if unit else label


def _finite_list(a: Sequence[float | None]) -> list[float | None]:
    return [None if v is None or not np.isfinite(v) else float(v) for v in a]


def _band(
    x: list[float], mean: np.ndarray, sd: np.ndarray, colour: str, name: str, group: str, **where: Any
) -> list[go.Scatter]:
    lo, hi = mean - np.nan_to_num(sd), mean + np.nan_to_num(sd)
    return [
        go.Scatter(
            x=x,
            y=_finite_list(hi.tolist()),
            mode="lines",
            line={"width": 0},
            showlegend=False,
            hoverinfo="skip",
            legendgroup=group,
            **where,
        ),
        go.Scatter(
            x=x,
            y=_finite_list(lo.tolist()),
            mode="lines",
            line={"width": 0},
            fill="tonexty",
            fillcolor=_rgba(colour, 0.18),
            name=f"{name} ± 1 SD",
            showlegend=False,
            hoverinfo="skip",
            legendgroup=group,
            **where,
        ),
    ]


def _mean_line(x: list[float], mean: np.ndarray, colour: str, name: str, group: str) -> go.Scatter:
    """A session's mean curve, drawn over its ± SD band (:func:`_band`) in the same legend group."""
    return go.Scatter(
        x=x,
        y=_finite_list(mean.tolist()),
        mode="lines",
        name=name,
        line={"color": colour, "width": 2.5},
        legendgroup=group,
    )


def curves_overlay_figure(
    series: Sequence[Mapping[str, Any]], *, label: str, unit: str, x_label: str, title: str | None = None
) -> go.Figure:
    """Each session's mean curve over the normalised cycle with its ±1 SD band, on one axis.

    ``series``: dicts with ``name``, ``cycle_percent``, ``mean``, ``sd`` (sessions without a result left out).
    """
    traces: list[go.Scatter] = []
    for k, s in enumerate(series):
        colour = OKABE_ITO[k % len(OKABE_ITO)]
        x = [float(v) for v in s["cycle_percent"]]
        mean = np.asarray(s["mean"], dtype=float)
        sd = np.asarray([np.nan if v is None else v for v in s["sd"]], dtype=float)
        group = f"s{k}"
        traces.extend(_band(x, mean, sd, colour, s["name"], group))
        traces.append(_mean_line(x, mean, colour, s["name"], group))
    fig = figure(title or f"{label}: overlaid", x_label, _axis(label, unit), traces)
    fig.update_xaxes(range=[0, 100], ticksuffix=" %")
    return fig


def curves_side_by_side_figure(
    series: Sequence[Mapping[str, Any]], *, label: str, unit: str, x_label: str, title: str | None = None
) -> go.Figure:
    """One panel per session: its mean ± SD over the normalised cycle, on a shared y axis."""
    n = max(len(series), 1)
    fig = make_subplots(rows=1, cols=n, shared_yaxes=True, horizontal_spacing=0.1)
    for k, s in enumerate(series):
        colour = OKABE_ITO[k % len(OKABE_ITO)]
        x = [float(v) for v in s["cycle_percent"]]
        mean = np.asarray(s["mean"], dtype=float)
        sd = np.asarray([np.nan if v is None else v for v in s["sd"]], dtype=float)
        for tr in _band(x, mean, sd, colour, s["name"], f"s{k}"):
            fig.add_trace(tr, row=1, col=k + 1)
        fig.add_trace(_mean_line(x, mean, colour, s["name"], f"s{k}"), row=1, col=k + 1)
        # a panel's "100 %" would sit on the next panel's "0 %" on a phone: only the last one shows it
        fig.update_xaxes(
            range=[0, 100],
            tickvals=[0, 25, 50, 75, 100] if k == n - 1 else [0, 25, 50, 75],
            ticksuffix=" %",
            title={"text": x_label if n == 1 else "cycle (%)"},
            row=1,
            col=k + 1,
        )
    fig.update_yaxes(title={"text": _axis(label, unit)}, row=1, col=1)
    layout = base_layout(title or f"{label}: side by side", x_label, _axis(label, unit))
    for key in ("xaxis", "yaxis"):
        layout.pop(key)
    fig.update_layout(**layout)
    return fig


def metric_figure(series: Sequence[Mapping[str, Any]], *, label: str, unit: str) -> go.Figure:
    """Side by side: every cycle's value as a dot per session, with the session mean ± 1 SD beside it."""
    traces: list[go.Scatter] = []
    names = [s.get("short") or s["name"] for s in series]
    for k, s in enumerate(series):
        colour = OKABE_ITO[k % len(OKABE_ITO)]
        values = [float(v) for v in s["values"] if v is not None and np.isfinite(v)]
        # a fixed, deterministic spread around the category so the dots do not sit on one another
        offsets = np.linspace(-0.18, 0.18, len(values)) if len(values) > 1 else np.zeros(len(values))
        traces.append(
            go.Scatter(
                x=(k + offsets - 0.12).tolist(),
                y=values,
                mode="markers",
                name=s["name"],
                marker={"color": colour, "size": 7, "opacity": 0.7},
                hovertemplate=f"%{{y:.3g}} {unit}<extra>{s['name']}</extra>",
            )
        )
        sd = s.get("sd")
        traces.append(
            go.Scatter(
                x=[k + 0.25],
                y=[float(s["mean"])],
                mode="markers",
                showlegend=False,
                marker={
                    "color": colour,
                    "size": 12,
                    "symbol": "diamond",
                    "line": {"color": "#000", "width": 1},
                },
                error_y={"type": "data", "array": [float(sd) if sd is not None else 0.0], "color": colour},
                hovertemplate=f"mean %{{y:.3g}} {unit}<extra>{s['name']}</extra>",
            )
        )
    fig = figure(f"{label}: per cycle", "session", _axis(label, unit), traces, showlegend=False)
    fig.update_xaxes(
        tickmode="array",
        tickvals=list(range(len(names))),
        ticktext=names,
        range=[-0.6, len(names) - 0.4],
        showgrid=False,
        zeroline=False,
    )
    return fig


def team_trend_figure(athletes: Sequence[Mapping[str, Any]], *, label: str, unit: str) -> go.Figure:
    """Each athlete's session mean (± 1 SD of its cycles) of a metric against the session date."""
    traces: list[go.Scatter] = []
    dates: set[str] = set()
    for k, a in enumerate(athletes):
        pts = a["points"]
        if not pts:
            continue
        colour = OKABE_ITO[k % len(OKABE_ITO)]
        dates.update(p["date"] for p in pts)
        traces.append(
            go.Scatter(
                x=[p["date"] for p in pts],
                y=[float(p["mean"]) for p in pts],
                mode="lines+markers",
                name=a["athlete"],
                line={"color": colour, "width": 2},
                marker={"size": 8},
                error_y={"type": "data", "array": [float(p["sd"] or 0.0) for p in pts], "color": colour},
                customdata=[p["session_id"] for p in pts],
                hovertemplate=f"%{{x|%d %b %Y}}: %{{y:.3g}} {unit}<extra>{a['athlete']}</extra>",
            )
        )
    fig = figure(f"{label}: team trend over the season", "session date", _axis(label, unit), traces)
    xaxis: dict[str, Any] = {"type": "date", "tickformat": "%d %b"}
    if len(dates) == 1:
        day = dt.date.fromisoformat(sorted(dates)[0])
        xaxis["range"] = [(day - dt.timedelta(days=7)).isoformat(), (day + dt.timedelta(days=7)).isoformat()]
    fig.update_layout(xaxis=xaxis)
    return fig
