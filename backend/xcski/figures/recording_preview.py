"""A recording at a glance, right after import: its channels over time and, for motion capture (c3d)
and Xsens suits (MVNX), the markers or segments in 3-D with a time slider — so a coach sees at once
that the file is the right trial.

Plotly JSON specs built directly (as figures.what_if): the preview is drawn after every upload and a
long recording has hundreds of thousands of samples, so traces are reduced first. A channel keeps,
per bucket of samples, its minimum and its maximum in time order: a 600-bucket line then shows every
peak (a stride's heel strike, a pole plant's spike) that a plain every-n-th sample would drop.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from xcski.figures.style import OKABE_ITO

# Most channels drawn at once; more would be an unreadable tangle (the page offers a picker).
MAX_CHANNELS = 8
# Most frames of the 3-D view (the slider steps through them).
MAX_SCENE_FRAMES = 60


def envelope(t: np.ndarray, y: np.ndarray, buckets: int) -> tuple[np.ndarray, np.ndarray]:
    """``(t, y)`` reduced to at most ``2 * buckets`` points: each bucket's min and max, in time order.

    NaN samples (an occluded marker) are skipped; a bucket with only NaN gives one NaN, so the line
    shows the gap instead of bridging it.
    """
    n = y.shape[0]
    if n <= 2 * buckets:
        return t, y
    size = -(-n // buckets)  # ceil: the last bucket is padded with NaN
    padded = np.full(buckets * size, np.nan)
    padded[:n] = y
    grid = padded.reshape(buckets, size)
    finite = np.isfinite(grid)
    lo = np.argmin(np.where(finite, grid, np.inf), axis=1)
    hi = np.argmax(np.where(finite, grid, -np.inf), axis=1)
    empty = ~finite.any(axis=1)
    first, second = np.minimum(lo, hi), np.maximum(lo, hi)
    base = np.arange(buckets) * size
    idx = np.stack([base + first, base + second], axis=1)
    keep = np.ones_like(idx, dtype=bool)
    keep[:, 1] = second != first  # a flat bucket gives one point
    keep[empty, 1] = False
    idx, keep = idx.ravel(), keep.ravel()
    idx = np.minimum(idx[keep], n - 1)
    values = y[idx].astype(float)
    values[np.repeat(empty, 2)[keep]] = np.nan
    return t[idx], values


def _finite_list(values: np.ndarray, decimals: int = 6) -> list[float | None]:
    """Values for JSON: rounded, NaN/inf as null (plotly leaves a gap there)."""
    rounded = np.round(np.asarray(values, dtype=float), decimals)
    bad = ~np.isfinite(rounded)
    if not bad.any():
        return rounded.tolist()
    out = rounded.astype(object)
    out[bad] = None
    return out.tolist()


def channels_figure(
    time: np.ndarray,
    data: np.ndarray,
    names: list[str],
    units: list[str],
    *,
    events: list[tuple[float, str]] | None = None,
    buckets: int = 600,
    title: str = "",
) -> dict[str, Any]:
    """The chosen channels against time (s), one trace each, min/max-reduced; events as marks.

    Channels with different units go on one chart only if they share a unit; otherwise each unit gets
    its own stacked panel, so a force in N and an angle in deg are never on one y axis.
    """
    unit_order: list[str] = []
    for u in units:
        if u not in unit_order:
            unit_order.append(u)
    rows = len(unit_order)
    gap = 0.06 if rows > 1 else 0.0
    height = (1.0 - gap * (rows - 1)) / rows
    layout: dict[str, Any] = {
        "title": {"text": title} if title else None,
        "showlegend": True,
        "legend": {"orientation": "h", "y": -0.15},
        "margin": {"l": 70, "r": 20, "t": 40 if title else 20, "b": 60},
        "height": 220 + 150 * rows,
    }
    for r, unit in enumerate(unit_order):
        top = 1.0 - r * (height + gap)
        suffix = "" if r == 0 else str(r + 1)
        layout[f"yaxis{suffix}"] = {
            "title": {"text": unit or "value"},
            "domain": [max(0.0, top - height), top],
            "anchor": f"x{suffix}",
        }
        layout[f"xaxis{suffix}"] = {
            "title": {"text": "time (s)"} if r == rows - 1 else None,
            "anchor": f"y{suffix}",
            "matches": "x" if r else None,
            "showticklabels": r == rows - 1,
        }
    traces: list[dict[str, Any]] = []
    for j, (name, unit) in enumerate(zip(names, units, strict=True)):
        r = unit_order.index(unit)
        suffix = "" if r == 0 else str(r + 1)
        tt, yy = envelope(time, data[:, j], buckets)
        traces.append(
            {
                "type": "scatter",
                "mode": "lines",
                "name": f"{name} ({unit})" if unit else name,
                "x": _finite_list(tt),
                "y": _finite_list(yy),
                "line": {"color": OKABE_ITO[j % len(OKABE_ITO)], "width": 1.5},
                "xaxis": f"x{suffix}",
                "yaxis": f"y{suffix}",
                "connectgaps": False,
            }
        )
    shapes = []
    for t_event, _label in events or []:
        shapes.append(
            {
                "type": "line",
                "xref": "x",
                "yref": "paper",
                "x0": t_event,
                "x1": t_event,
                "y0": 0,
                "y1": 1,
                "line": {"color": "#4d5661", "width": 1, "dash": "dot"},
            }
        )
    if shapes:
        layout["shapes"] = shapes
        # one legend entry says what the dotted lines are (an event's own label is in the hover list)
        traces.append(
            {
                "type": "scatter",
                "mode": "lines",
                "name": "events (dotted)",
                "x": [None],
                "y": [None],
                "line": {"color": "#4d5661", "width": 1, "dash": "dot"},
                "hoverinfo": "skip",
            }
        )
    return {"data": traces, "layout": {k: v for k, v in layout.items() if v is not None}}


def scene_figure(
    time: np.ndarray, positions: np.ndarray, labels: list[str], *, what: str = "markers", title: str = ""
) -> dict[str, Any]:
    """Points (markers or segment origins) in 3-D with a time slider over at most 60 frames.

    ``positions`` is (n_frames, n_points, 3) in m; occluded samples (NaN) are left out of a frame. The
    axes keep one scale (``aspectmode: data``), so a body looks like a body.
    """
    n = positions.shape[0]
    picks = np.unique(np.linspace(0, n - 1, min(n, MAX_SCENE_FRAMES)).round().astype(np.int64))

    def frame_trace(k: int) -> dict[str, Any]:
        xyz = positions[k]
        return {
            "type": "scatter3d",
            "mode": "markers",
            "x": _finite_list(xyz[:, 0], 4),  # 0.1 mm
            "y": _finite_list(xyz[:, 1], 4),
            "z": _finite_list(xyz[:, 2], 4),
            "text": labels,
            "hovertemplate": "%{text}<br>x %{x:.3f} m, y %{y:.3f} m, z %{z:.3f} m<extra></extra>",
            "marker": {"size": 3, "color": OKABE_ITO[0]},
            "name": what,
        }

    finite = positions[np.isfinite(positions).all(axis=2)]
    ranges = {}
    if finite.size:
        lo, hi = finite.min(axis=0), finite.max(axis=0)
        pad = 0.05 * float(max(hi - lo)) + 1e-3
        ranges = {
            axis: {"range": [float(lo[i]) - pad, float(hi[i]) + pad], "title": {"text": f"{axis} (m)"}}
            for i, axis in enumerate("xyz")
        }
    frames = [{"name": f"{time[k]:.2f}", "data": [frame_trace(int(k))]} for k in picks]
    steps = [
        {
            "method": "animate",
            "label": f"{time[k]:.2f}",
            "args": [[f"{time[k]:.2f}"], {"mode": "immediate", "frame": {"duration": 0, "redraw": True}}],
        }
        for k in picks
    ]
    layout: dict[str, Any] = {
        "scene": {
            "aspectmode": "data",
            **{f"{axis}axis": r for axis, r in ranges.items()},
        },
        "margin": {"l": 0, "r": 0, "t": 40 if title else 10, "b": 10},
        "height": 520,
        "showlegend": False,
        "sliders": [
            {
                "active": 0,
                "currentvalue": {"prefix": "time (s): "},
                # 60 tick labels overprint each other: the current time is shown above instead
                "font": {"color": "rgba(0,0,0,0)"},
                "pad": {"t": 10},
                "steps": steps,
            }
        ],
    }
    if title:
        layout["title"] = {"text": title}
    return {"data": [frame_trace(int(picks[0]))], "layout": layout, "frames": frames}


# Angles are stored in SI (rad, rad/s: see io) but a coach reads degrees (issue 20 item 5): the
# preview's chart and channel list show these units as degrees, the values scaled to match.
_DEGREES = 180.0 / np.pi
SHOWN_UNIT = {"rad": "deg", "rad/s": "deg/s", "rad/s^2": "deg/s^2"}


def shown_unit(unit: str) -> tuple[str, float]:
    """The unit a person reads for a stored unit, and the factor from stored to shown values."""
    shown = SHOWN_UNIT.get(unit)
    return (shown, _DEGREES) if shown else (unit, 1.0)


def default_channels(recording: Any) -> list[str]:
    """The channels a preview shows before the coach picks: joint angles of a c3d if it has any (what
    a coach checks first), else the first channels with data, at most MAX_CHANNELS."""
    names = list(recording.channels)
    point_types = list(getattr(recording, "point_types", ()))
    if point_types:
        angles = {
            label for label, kind in zip(recording.point_labels, point_types, strict=True) if kind == "angle"
        }
        preferred = [n for n in names if n.rsplit(".", 1)[0] in angles]
        if preferred:
            names = preferred
    with_data = [
        n for j, n in enumerate(names) if np.isfinite(recording.data[:, recording.channels.index(n)]).any()
    ]
    return (with_data or names)[:MAX_CHANNELS]


def preview(recording: Any, channels: list[str] | None = None, buckets: int = 600) -> dict[str, Any]:
    """Facts, the channel chart and (c3d, MVNX) the 3-D scene of one imported recording."""
    chosen = channels or default_channels(recording)
    unknown = [c for c in chosen if c not in recording.channels]
    if unknown:
        raise KeyError(f"no channel {unknown[0]!r} in this recording")
    chosen = chosen[:MAX_CHANNELS]
    cols = [recording.channels.index(c) for c in chosen]
    events = [(float(e.time), str(e.label)) for e in recording.events]
    shown = [shown_unit(recording.units[j]) for j in cols]
    figure = channels_figure(
        np.asarray(recording.time, dtype=float),
        np.asarray(recording.data[:, cols], dtype=float) * np.array([k for _, k in shown]),
        chosen,
        [u for u, _ in shown],
        events=events,
        buckets=buckets,
    )
    scene = None
    if recording.kind == "c3d" and recording.n_frames:
        markers = [j for j, kind in enumerate(recording.point_types) if kind in ("marker", "modeled_marker")]
        if markers:
            scene = scene_figure(
                np.asarray(recording.time),
                recording.points[:, markers, :],
                [recording.point_labels[j] for j in markers],
                what="markers",
            )
    elif recording.kind == "mvnx" and recording.position.size:
        scene = scene_figure(
            np.asarray(recording.time), recording.position, list(recording.segments), what="segments"
        )
    return {
        # "unit" is the one the chart shows; "stored_unit" the SI unit of the stored arrays
        "channels": [
            {"name": n, "unit": shown_unit(u)[0], "stored_unit": u}
            for n, u in zip(recording.channels, recording.units, strict=True)
        ],
        "shown": chosen,
        "events": [{"time_s": t, "label": label} for t, label in events],
        "figure": figure,
        "scene": scene,
    }
