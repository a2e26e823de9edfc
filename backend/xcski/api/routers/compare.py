"""Compare: sessions side by side and overlaid for a signal or metric, and the team's trend of a metric.

Thin routes: validate, load the stored results (``api.comparing``), build the figures
(``figures.compare``). Every session id is looked up in the caller's team (another team's is a 404).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from fastapi import APIRouter, Query
from fastapi.responses import JSONResponse
from sqlalchemy import select

from xcski.api import comparing, scoping
from xcski.api.deps import DbSession, Reader, SettingsDep, UnitOfWorkRoute
from xcski.api.errors import ApiError
from xcski.api.routers.results import figure_json
from xcski.figures.labels import signal_label
from xcski.jsonsafe import jsonsafe
from xcski.store.models import Athlete

router = APIRouter(prefix="/api/v1", tags=["compare"], route_class=UnitOfWorkRoute)

SIGNAL = Query(None, min_length=1, max_length=100, description="the recorded signal, for technique choices")
X_LABELS = {
    "technique": "cycle (%), registered to the athlete's baseline",
    "simulation": "stroke (%, from the start of the stroke)",
    "pole_analysis": "poling cycle (%, pole plant at 0 %)",
}


def _label(choice: comparing.Choice, signal: str | None, curve: bool) -> str:
    if choice.source != "technique" or not signal:
        return choice.label.replace(" per cycle", "").replace(" per stroke", "")
    words = signal_label(signal)
    if curve:
        return words
    return {
        "peak": f"Peak {words.lower()}",
        "range_of_motion": f"Range of {words.lower()}",
        "peak_timing": f"Timing of the peak {words.lower()}",
        "cycle_time": f"Cycle time ({words.lower()} cycles)",
        "distance": f"Distance to the baseline ({words.lower()})",
    }[choice.key]


CYCLE_WORDS = {"technique": "cycle", "simulation": "stroke", "pole_analysis": "poling cycle"}


def _amount(value: float, unit: str) -> str:
    """ "+6.28°", "−0.396 kN": a signed number with its unit (degrees and % without a space)."""
    text = f"{value:+.3g}".replace("-", "−")
    return f"{text}{unit}" if unit in ("°", "%") else f"{text} {unit}".strip()


def _short(ref: comparing.SessionRef, one_athlete: bool) -> str:
    """A tick label that fits a phone: the athlete's first name over the date."""
    day = f"{ref.date.day} {ref.date:%b %Y}"
    return day if one_athlete else f"{(ref.athlete.split() or [''])[0]}<br>{day}"


def _name(ref: comparing.SessionRef, one_athlete: bool) -> str:
    day = f"{ref.date.day} {ref.date:%b %Y}"
    return day if one_athlete else f"{ref.athlete}, {day}"


@router.get(
    "/compare/choices", summary="What can be compared: curves, metrics and the team's tracked signals"
)
def compare_choices(principal: Reader, db: DbSession) -> dict[str, Any]:
    signals = comparing.technique_signals(db, principal.team_id)
    options = []
    for mode, table in (("curve", comparing.CURVES), ("metric", comparing.METRICS)):
        for c in table.values():
            each: list[dict[str, str] | None] = list(signals) if c.source == "technique" else [None]
            for s in each:
                unit = c.unit or (
                    s["unit"] if s and (mode == "curve" or c.key in comparing.ANGLE_FEATURES) else ""
                )
                label = _label(c, s["signal"] if s else None, mode == "curve")
                if mode == "curve" and s:
                    label += " over the cycle"
                options.append(
                    {
                        "value": ":".join([mode, c.key, *([s["signal"]] if s else [])]),
                        "mode": mode,
                        "key": c.key,
                        "signal": s["signal"] if s else None,
                        "label": f"{label} ({unit})" if unit else label,
                        "source": c.source,
                    }
                )
    return {
        "curves": [c.as_dict() for c in comparing.CURVES.values()],
        "metrics": [c.as_dict() for c in comparing.METRICS.values()],
        "signals": signals,
        "options": options,
    }


@router.get(
    "/compare",
    summary="Two to four sessions (of one athlete or of several) overlaid and side by side for a curve "
    "(cycles normalised to 0–100 %) or a metric per cycle; sessions without a stored result say so",
)
def compare_sessions(
    settings: SettingsDep,
    principal: Reader,
    db: DbSession,
    session_ids: str = Query(
        ..., pattern=r"^\d{1,19}(,\d{1,19}){1,3}$", description="2–4 ids, comma-separated"
    ),
    curve: str | None = Query(None, description=f"one of: {', '.join(comparing.CURVES)}"),
    metric: str | None = Query(None, description=f"one of: {', '.join(comparing.METRICS)}"),
    signal: str | None = SIGNAL,
) -> JSONResponse:
    if (curve is None) == (metric is None):
        raise ApiError(422, "choose either a curve (curve=…) or a metric (metric=…)")
    table = comparing.CURVES if curve is not None else comparing.METRICS
    key = curve if curve is not None else metric
    assert key is not None
    if key not in table:
        raise ApiError(422, f"unknown {'curve' if curve else 'metric'} '{key}'; one of: {', '.join(table)}")
    ids = [int(v) for v in session_ids.split(",")]
    if len(set(ids)) != len(ids):
        raise ApiError(422, "name each session once")
    sessions = [scoping.session_of(db, principal, i) for i in ids]
    refs = comparing.session_refs(db, sessions)
    choice = table[key]
    is_curve = curve is not None
    found = comparing.find(
        db,
        principal.team_id,
        refs,
        choice,
        curve=is_curve,
        signal=signal,
        load_arrays=comparing.results_dir_loader(settings.results_dir),
    )
    one_athlete = len({r.athlete_id for r in refs}) == 1
    bodies = [
        comparing.summary_of(f, is_curve)
        | {"name": _name(f.session, one_athlete), "short": _short(f.session, one_athlete)}
        for f in found
    ]
    have = [b for b in bodies if b["missing"] is None]
    units = sorted({b["unit"] for b in have})
    if len(units) > 1:
        raise ApiError(422, f"these sessions store this signal in different units ({', '.join(units)})")
    unit = units[0] if units else choice.unit
    label = _label(choice, signal, is_curve)
    figures: dict[str, Any] = {}
    if have:
        from xcski.figures import compare as figs

        if is_curve:
            x_label = X_LABELS[choice.source]
            axis = choice.short or label
            figures["overlay"] = figure_json(
                figs.curves_overlay_figure(
                    have, label=axis, unit=unit, x_label=x_label, title=f"{label}: overlaid"
                )
            )
            figures["side_by_side"] = figure_json(
                figs.curves_side_by_side_figure(
                    have, label=axis, unit=unit, x_label=x_label, title=f"{label}: side by side"
                )
            )
        else:
            figures["per_cycle"] = figure_json(figs.metric_figure(have, label=label, unit=unit))
    sentence = None
    if not is_curve and len(have) >= 2:
        a, b = have[0], have[-1]
        d = float(b["mean"]) - float(a["mean"])
        sentence = (
            f"{label}: {_amount(d, unit)} in {b['name']} against {a['name']} "
            f"(means of {a['n_cycles']} and {b['n_cycles']} {CYCLE_WORDS[choice.source]}s)."
        )
    elif is_curve and len(have) >= 2:
        a, b = have[0], have[-1]
        diff = np.asarray(b["mean"], dtype=float) - np.asarray(a["mean"], dtype=float)
        k = int(np.nanargmax(np.abs(diff)))
        sentence = (
            f"{label}: the largest difference, {_amount(float(diff[k]), unit)} in {b['name']} against "
            f"{a['name']}, is at {a['cycle_percent'][k]:.0f} % of the {CYCLE_WORDS[choice.source]}."
        )
    return JSONResponse(
        jsonsafe(
            {
                "mode": "curve" if is_curve else "metric",
                "key": key,
                "signal": signal,
                "label": label,
                "unit": unit,
                "source": choice.source,
                "sessions": bodies,
                "sentence": sentence,
                "figures": figures,
            }
        )
    )


@router.get(
    "/team/trend",
    summary="Each athlete's session mean (± SD over its cycles) of a metric over the season; athletes "
    "without a stored result for it say so",
)
def team_trend(
    settings: SettingsDep,
    principal: Reader,
    db: DbSession,
    metric: str = Query(..., description=f"one of: {', '.join(comparing.METRICS)}"),
    signal: str | None = SIGNAL,
) -> JSONResponse:
    if metric not in comparing.METRICS:
        raise ApiError(422, f"unknown metric '{metric}'; one of: {', '.join(comparing.METRICS)}")
    choice = comparing.METRICS[metric]
    refs = comparing.team_sessions(db, principal.team_id)
    found = comparing.find(
        db,
        principal.team_id,
        refs,
        choice,
        curve=False,
        signal=signal,
        load_arrays=comparing.results_dir_loader(settings.results_dir),
    )
    # the roster's athletes: an archived athlete has left the team's season view (the archive keeps
    # every result, and the compare page still reaches it)
    roster = select(Athlete).where(Athlete.team_id == principal.team_id, Athlete.archived.is_(False))
    by_athlete: dict[int, dict[str, Any]] = {
        a.id: {"athlete_id": a.id, "athlete": a.name, "points": [], "sessions": 0}
        for a in db.scalars(roster.order_by(Athlete.name, Athlete.id))
    }
    for f in found:
        a = by_athlete.get(f.session.athlete_id)
        if a is None:
            continue
        a["sessions"] += 1
        if f.missing is None:
            s = comparing.summary_of(f, False)
            a["points"].append({k: s[k] for k in ("session_id", "date", "mean", "sd", "n_cycles", "unit")})
    athletes = list(by_athlete.values())
    label = _label(choice, signal, False)
    units = {p["unit"] for a in athletes for p in a["points"]}
    unit = units.pop() if len(units) == 1 else choice.unit
    for a in athletes:
        if a["points"]:
            a["missing"] = None
        elif a["sessions"] == 0:
            a["missing"] = f"{a['athlete']} has no session yet."
        else:
            a["missing"] = (
                f"No stored result for {label.lower()} in any of {a['athlete']}'s {a['sessions']} "
                f"session{'s' if a['sessions'] != 1 else ''}: {choice.what_to_run}."
            )
    figure = None
    if any(a["points"] for a in athletes):
        from xcski.figures.compare import team_trend_figure

        figure = figure_json(team_trend_figure(athletes, label=label, unit=unit))
    return JSONResponse(
        jsonsafe(
            {
                "metric": metric,
                "signal": signal,
                "label": label,
                "unit": unit,
                "source": choice.source,
                "athletes": athletes,
                "figure": figure,
            }
        )
    )
