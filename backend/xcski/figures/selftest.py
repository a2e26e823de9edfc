"""Figure of the self-test job: the integrated oscillator against its closed form."""

from __future__ import annotations

import numpy as np
import plotly.graph_objects as go

from xcski.figures.style import figure


def oscillator_figure(t: np.ndarray, x: np.ndarray, x_exact: np.ndarray) -> go.Figure:
    step = max(1, t.size // 2000)
    return figure(
        "Self-test: velocity Verlet vs cos(2πt)",
        "time (s)",
        "position (m)",
        [
            go.Scatter(x=t[::step], y=x[::step], name="integrated", mode="lines"),
            go.Scatter(
                x=t[::step], y=x_exact[::step], name="closed form", mode="lines", line={"dash": "dot"}
            ),
        ],
    )
