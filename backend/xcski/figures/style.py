"""Shared look of every chart: Okabe–Ito colour-blind-safe palette, titled axes with units."""

from __future__ import annotations

from typing import Any

import plotly.graph_objects as go

# Okabe & Ito (2008), "Color Universal Design": distinguishable with every common colour-vision deficiency.
OKABE_ITO = ("#0072B2", "#E69F00", "#009E73", "#D55E00", "#CC79A7", "#56B4E9", "#F0E442", "#000000")


def base_layout(title: str, x_title: str, y_title: str, **extra: Any) -> dict[str, Any]:
    layout: dict[str, Any] = {
        "title": {"text": title},
        "xaxis": {"title": {"text": x_title}},
        "yaxis": {"title": {"text": y_title}},
        "colorway": list(OKABE_ITO),
        "template": "plotly_white",
        "margin": {"l": 60, "r": 20, "t": 50, "b": 50},
        "legend": {"orientation": "h", "y": -0.2},
    }
    layout.update(extra)
    return layout


def figure(title: str, x_title: str, y_title: str, traces: list[Any], **extra: Any) -> go.Figure:
    return go.Figure(data=traces, layout=base_layout(title, x_title, y_title, **extra))
