"""Parameter sweep of a simulation: mean speed of every what-if variant (one figure for any grid)."""

from __future__ import annotations

import numpy as np
import plotly.graph_objects as go

from xcski.figures.style import OKABE_ITO, figure

LABELS = {
    "mu": "ski–snow friction μ",
    "cd_a": "drag area cd·A (m²)",
    "mass": "body mass (kg)",
    "slope_deg": "slope (°)",
    "skating_angle_deg": "skating angle (°)",
}


def _label(key: str) -> str:
    return LABELS.get(key, key)


def sweep_figure(
    keys: list[str], values: np.ndarray, mean_speed: np.ndarray, base_mean_speed: float
) -> go.Figure:
    """One key: mean speed against its value; two keys: a heat map over the grid; more: the variants
    ranked by mean speed (hover names every value). The stored run is the dashed reference line."""
    values = np.asarray(values, dtype=float).reshape(len(mean_speed), len(keys))
    mean_speed = np.asarray(mean_speed, dtype=float)
    title = f"Parameter sweep: {len(mean_speed)} variants"
    if len(keys) == 1:
        order = np.argsort(values[:, 0], kind="stable")
        fig = figure(
            title,
            _label(keys[0]),
            "mean speed (m/s)",
            [
                go.Scatter(
                    x=values[order, 0],
                    y=mean_speed[order],
                    mode="lines+markers",
                    name="sweep",
                    line={"color": OKABE_ITO[0]},
                )
            ],
        )
        fig.add_hline(
            y=base_mean_speed, line={"dash": "dash", "color": OKABE_ITO[7]}, annotation_text="stored run"
        )
        return fig
    if len(keys) == 2:
        xs = np.unique(values[:, 0])
        ys = np.unique(values[:, 1])
        z = np.full((ys.size, xs.size), np.nan)
        z[np.searchsorted(ys, values[:, 1]), np.searchsorted(xs, values[:, 0])] = mean_speed
        return figure(
            title,
            _label(keys[0]),
            _label(keys[1]),
            [
                go.Heatmap(
                    x=xs,
                    y=ys,
                    z=z,
                    colorscale="Viridis",
                    colorbar={"title": {"text": "mean speed (m/s)"}},
                    hovertemplate=(
                        f"{keys[0]} %{{x}}<br>{keys[1]} %{{y}}<br>mean speed %{{z:.3f}} m/s<extra></extra>"
                    ),
                )
            ],
        )
    order = np.argsort(-mean_speed, kind="stable")
    names = [", ".join(f"{k} = {v:g}" for k, v in zip(keys, values[i], strict=True)) for i in order]
    fig = figure(
        title + " (ranked)",
        "variant (fastest first)",
        "mean speed (m/s)",
        [
            go.Bar(
                x=np.arange(1, len(order) + 1),
                y=mean_speed[order],
                hovertext=names,
                hoverinfo="text+y",
                marker={"color": OKABE_ITO[0]},
                name="sweep",
            )
        ],
    )
    fig.add_hline(
        y=base_mean_speed, line={"dash": "dash", "color": OKABE_ITO[7]}, annotation_text="stored run"
    )
    return fig
