"""What-if overlay: the stored simulation against a re-run with changed μ, cd·A, mass, slope or angle.

Built as plotly's JSON figure spec directly, not through ``go.Figure``/``make_subplots``: the what-if
panel is redrawn on every slider move, and plotly's validation of four traces and two subplots took
120–140 ms of a call whose physics (the re-run and the steady-state solve) take less (issue #21's
≤ 150 ms per what-if). The spec is what ``fig.to_json()`` would give for the same figure.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from xcski.figures.style import OKABE_ITO

_SUBPLOT_TITLES = ("Centre-of-mass speed", "Propulsive force of the gliding leg")
# two rows sharing x, 0.08 of the height between them (make_subplots' vertical_spacing)
_DOMAINS = ((0.54, 1.0), (0.0, 0.46))


def _line(x: np.ndarray, y: np.ndarray, name: str, row: int, color: str, dash: str | None) -> dict[str, Any]:
    line: dict[str, Any] = {"color": color}
    if dash:
        line["dash"] = dash
    return {
        "type": "scatter",
        "mode": "lines",
        "x": np.asarray(x, dtype=float).tolist(),
        "y": np.nan_to_num(np.asarray(y, dtype=float), nan=0.0).tolist(),
        "name": name,
        "showlegend": row == 1,
        "legendgroup": name,
        "line": line,
        "xaxis": "x" if row == 1 else "x2",
        "yaxis": "y" if row == 1 else "y2",
    }


def what_if_figure(
    t: np.ndarray,
    base_speed: np.ndarray,
    base_propulsive: np.ndarray,
    t_new: np.ndarray,
    new_speed: np.ndarray,
    new_propulsive: np.ndarray,
    label: str,
) -> dict[str, Any]:
    data = []
    for row, (y0, y1) in enumerate(((base_speed, new_speed), (base_propulsive, new_propulsive)), start=1):
        data.append(_line(t, y0, "stored run", row, OKABE_ITO[0], None))
        data.append(_line(t_new, y1, label, row, OKABE_ITO[3], "dash"))
    titles = [
        {
            "text": text,
            "x": 0.5,
            "y": domain[1],
            "xref": "paper",
            "yref": "paper",
            "xanchor": "center",
            "yanchor": "bottom",
            "showarrow": False,
            "font": {"size": 16},
        }
        for text, domain in zip(_SUBPLOT_TITLES, _DOMAINS, strict=True)
    ]
    layout: dict[str, Any] = {
        "title": {"text": f"What if: {label}"},
        "template": {"layout": {"paper_bgcolor": "white", "plot_bgcolor": "white"}},
        "colorway": list(OKABE_ITO),
        "legend": {"orientation": "h", "y": -0.15},
        "margin": {"l": 60, "r": 20, "t": 60, "b": 50},
        "annotations": titles,
        "xaxis": {"anchor": "y", "domain": [0.0, 1.0], "matches": "x2", "showticklabels": False},
        "xaxis2": {"anchor": "y2", "domain": [0.0, 1.0], "title": {"text": "time (s)"}},
        "yaxis": {"anchor": "x", "domain": list(_DOMAINS[0]), "title": {"text": "speed (m/s)"}},
        "yaxis2": {"anchor": "x2", "domain": list(_DOMAINS[1]), "title": {"text": "force (N)"}},
    }
    for axis in ("xaxis", "xaxis2", "yaxis", "yaxis2"):
        layout[axis].update({"gridcolor": "#EBF0F8", "zerolinecolor": "#EBF0F8", "automargin": True})
    return {"data": data, "layout": layout}
