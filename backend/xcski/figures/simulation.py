"""Plotly figures of a simulation run (thesis Figs. 2.24, 3.9–3.16): one function per chart.

Inputs are a :class:`~xcski.engines.simulation.SimulationResult` or plain arrays; every axis is titled
with its unit; colours are the Okabe–Ito colour-blind-safe palette of :mod:`xcski.figures.style`.
"""

from __future__ import annotations

import numpy as np
import plotly.graph_objects as go
from numpy.typing import ArrayLike

from xcski.engines.fitting import bland_altman
from xcski.engines.simulation.result import SimulationResult
from xcski.figures.style import OKABE_ITO, figure

AXES = ("propulsive (X)", "lateral (Y)", "vertical (Z)")


def com_path_xy(result: SimulationResult) -> go.Figure:
    """Centre-of-mass path seen from above (X–Y), with the ski path."""
    return figure(
        "Centre of mass, X–Y plane",
        "X (travel) [m]",
        "Y (lateral) [m]",
        [
            go.Scatter(x=result.com[:, 0], y=result.com[:, 1], mode="lines", name="CoM"),
            go.Scatter(x=result.q[:, 0], y=result.q[:, 1], mode="lines", name="ski", line={"dash": "dot"}),
        ],
        yaxis={"title": {"text": "Y (lateral) [m]"}, "scaleanchor": "x"},
    )


def com_path_xz(result: SimulationResult) -> go.Figure:
    """Centre-of-mass path seen from the side (X–Z)."""
    return figure(
        "Centre of mass, X–Z plane",
        "X (travel) [m]",
        "Z (height) [m]",
        [
            go.Scatter(x=result.com[:, 0], y=result.com[:, 2], mode="lines", name="CoM"),
            go.Scatter(x=result.q[:, 0], y=result.q[:, 2], mode="lines", name="ski", line={"dash": "dot"}),
        ],
    )


def speed(result: SimulationResult) -> go.Figure:
    """CoM speed over time with the mean travel speed."""
    return figure(
        "Speed",
        "time [s]",
        "speed [m/s]",
        [
            go.Scatter(x=result.t, y=result.com_speed, mode="lines", name="CoM speed"),
            go.Scatter(
                x=[result.t[0], result.t[-1]],
                y=[result.mean_speed] * 2,
                mode="lines",
                name=f"mean travel speed {result.mean_speed:.2f} m/s",
                line={"dash": "dash"},
            ),
        ],
    )


def force_components(result: SimulationResult, measured: ArrayLike | None = None) -> go.Figure:
    """Gliding-leg binding force components, simulated (solid) vs measured (dotted) (Figs. 3.13–3.15)."""
    meas = result.measured_force if measured is None else np.asarray(measured, dtype=float)
    if meas is not None and meas.shape != result.ankle_force.shape:
        raise ValueError(f"measured force must have shape {result.ankle_force.shape}, got {meas.shape}")
    traces = []
    for i, name in enumerate(AXES):
        col = OKABE_ITO[i]
        traces.append(
            go.Scatter(
                x=result.t,
                y=result.ankle_force[:, i],
                mode="lines",
                name=f"{name} simulated",
                line={"color": col},
            )
        )
        if meas is not None:
            traces.append(
                go.Scatter(
                    x=result.t,
                    y=meas[:, i],
                    mode="lines",
                    name=f"{name} measured",
                    line={"color": col, "dash": "dot"},
                )
            )
    return figure("Binding force of the gliding leg", "time [s]", "force [N]", traces)


def bland_altman_plot(
    simulated: ArrayLike, measured: ArrayLike, title: str = "Bland–Altman, total force", unit: str = "N"
) -> go.Figure:
    """Difference vs mean with bias and 95 % limits of agreement (Fig. 3.12)."""
    ba = bland_altman(simulated, measured)
    x0, x1 = float(np.min(ba.mean)), float(np.max(ba.mean))
    traces = [go.Scatter(x=ba.mean, y=ba.diff, mode="markers", name="samples", marker={"size": 4})]
    for value, label, dash in (
        (ba.bias, "bias", "solid"),
        (ba.upper, "+1.96 SD", "dash"),
        (ba.lower, "−1.96 SD", "dash"),
    ):
        traces.append(
            go.Scatter(
                x=[x0, x1],
                y=[value, value],
                mode="lines",
                name=f"{label} {value:.1f} {unit}",
                line={"dash": dash, "color": OKABE_ITO[3]},
            )
        )
    return figure(title, f"mean of simulated and measured [{unit}]", f"simulated − measured [{unit}]", traces)


def leg_stick_animation(result: SimulationResult, stroke: int = 0, frames: int = 25) -> go.Figure:
    """Animated 3D stick figure of ski, lower and upper leg over one stroke (Fig. 3.16), plotly frames."""
    mask = result.stroke(stroke)
    idx = np.flatnonzero(mask)
    pick = idx[np.linspace(0, idx.size - 1, max(2, frames)).astype(int)]
    pts = result.joint_points
    ski_half = 0.5 * float(result.params.get("ski_length", 1.86))

    def segs(k: int) -> list[go.Scatter3d]:
        a, kn, h = pts[k]
        heading = result.q[k, 3]
        d = ski_half * np.array([np.cos(heading), np.sin(heading), 0.0])
        tip, tail = result.q[k, 0:3] + d, result.q[k, 0:3] - d
        return [
            go.Scatter3d(
                x=[tail[0], tip[0]],
                y=[tail[1], tip[1]],
                z=[tail[2], tip[2]],
                mode="lines",
                name="ski",
                line={"width": 6, "color": OKABE_ITO[0]},
            ),
            go.Scatter3d(
                x=[a[0], kn[0], h[0]],
                y=[a[1], kn[1], h[1]],
                z=[a[2], kn[2], h[2]],
                mode="lines+markers",
                name="leg",
                line={"width": 8, "color": OKABE_ITO[3]},
                marker={"size": 4},
            ),
        ]

    all_pts = np.concatenate([pts[pick].reshape(-1, 3), result.q[pick, 0:3]])
    lo, hi = all_pts.min(axis=0) - ski_half, all_pts.max(axis=0) + ski_half
    fig = go.Figure(
        data=segs(pick[0]),
        frames=[go.Frame(data=segs(k), name=f"{result.t[k]:.3f}") for k in pick],
    )
    fig.update_layout(
        title={"text": f"Leg over stroke {stroke + 1} ({'left' if result.side[idx[0]] > 0 else 'right'})"},
        colorway=list(OKABE_ITO),
        template="plotly_white",
        scene={
            "xaxis": {"title": {"text": "X [m]"}, "range": [lo[0], hi[0]]},
            "yaxis": {"title": {"text": "Y [m]"}, "range": [lo[1], hi[1]]},
            "zaxis": {"title": {"text": "Z [m]"}, "range": [min(lo[2], 0.0), hi[2]]},
            "aspectmode": "data",
        },
        updatemenus=[
            {
                "type": "buttons",
                "showactive": False,
                "buttons": [
                    {
                        "label": "play",
                        "method": "animate",
                        "args": [None, {"frame": {"duration": 40, "redraw": True}, "fromcurrent": True}],
                    },
                    {"label": "pause", "method": "animate", "args": [[None], {"mode": "immediate"}]},
                ],
            }
        ],
        sliders=[
            {
                "steps": [
                    {
                        "label": f.name,
                        "method": "animate",
                        "args": [[f.name], {"mode": "immediate", "frame": {"duration": 0, "redraw": True}}],
                    }
                    for f in fig.frames
                ],
                "currentvalue": {"prefix": "t = ", "suffix": " s"},
            }
        ],
    )
    return fig
