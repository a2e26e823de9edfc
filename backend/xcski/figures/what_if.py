"""What-if overlay: the stored simulation against a re-run with changed μ, cd·A, mass, slope or angle."""

from __future__ import annotations

import numpy as np
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from xcski.figures.style import OKABE_ITO


def what_if_figure(
    t: np.ndarray,
    base_speed: np.ndarray,
    base_propulsive: np.ndarray,
    t_new: np.ndarray,
    new_speed: np.ndarray,
    new_propulsive: np.ndarray,
    label: str,
) -> go.Figure:
    fig = make_subplots(
        rows=2,
        cols=1,
        shared_xaxes=True,
        vertical_spacing=0.08,
        subplot_titles=("Centre-of-mass speed", "Propulsive force of the gliding leg"),
    )
    for row, (y0, y1) in enumerate(((base_speed, new_speed), (base_propulsive, new_propulsive)), start=1):
        fig.add_trace(
            go.Scatter(
                x=t, y=y0, name="stored run", mode="lines", showlegend=row == 1, line={"color": OKABE_ITO[0]}
            ),
            row=row,
            col=1,
        )
        fig.add_trace(
            go.Scatter(
                x=t_new,
                y=y1,
                name=label,
                mode="lines",
                showlegend=row == 1,
                line={"color": OKABE_ITO[3], "dash": "dash"},
            ),
            row=row,
            col=1,
        )
    fig.update_layout(
        title={"text": f"What if: {label}"},
        template="plotly_white",
        colorway=list(OKABE_ITO),
        legend={"orientation": "h", "y": -0.15},
        margin={"l": 60, "r": 20, "t": 60, "b": 50},
    )
    fig.update_xaxes(title_text="time (s)", row=2, col=1)
    fig.update_yaxes(title_text="speed (m/s)", row=1, col=1)
    fig.update_yaxes(title_text="force (N)", row=2, col=1)
    return fig
