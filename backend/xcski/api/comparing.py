"""What the compare pages read: for a training session, the stored result of a chosen signal (its cycles
normalised to 0–100 %) or metric (one value per cycle), from the jobs and comparisons already stored.

Nothing is computed that a job did not store, and nothing is made up: a session without a result for the
choice gets ``missing``, a sentence saying what is absent and what to run. Angles are turned into degrees
here (the edge); radians stay inside the stored arrays.
"""

from __future__ import annotations

import datetime as dt
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from sqlalchemy import select
from sqlalchemy.orm import Session

from xcski.api.errors import ApiError
from xcski.figures.labels import signal_label
from xcski.store.models import Athlete, Baseline, Comparison, Job, TrainingSession, Trial

POINTS = 101  # samples of a normalised cycle: 0, 1, …, 100 %
DEG = 180.0 / math.pi
JOB_SCAN = 2000  # newest succeeded jobs of a team looked at for a session's results


@dataclass(frozen=True)
class Choice:
    """A signal (curve) or metric the coach may pick: key, words, unit, the job kind that stores it."""

    key: str
    label: str
    unit: str
    source: str  # "technique" (a baseline comparison), "simulation" or "pole_analysis"
    what_to_run: str
    short: str = ""  # the axis title, when the label is too long for a phone's chart

    def as_dict(self, signal: str | None = None) -> dict[str, Any]:
        return {"key": self.key, "label": self.label, "unit": self.unit, "source": self.source}


RUN_TECHNIQUE = "compare the session's recordings with a baseline of this signal"
RUN_SIMULATION = "run a stroke-force simulation on the session's binding forces"
RUN_POLES = "run a pole analysis on the session's pole recordings"

CURVES: dict[str, Choice] = {
    c.key: c
    for c in (
        Choice("technique", "Technique signal over the cycle", "", "technique", RUN_TECHNIQUE),
        Choice(
            "leg_force",
            "Leg force over the stroke (gliding leg, total)",
            "kN",
            "simulation",
            RUN_SIMULATION,
            "Leg force",
        ),
        Choice(
            "pole_pitch",
            "Pole angle (pitch) over the poling cycle",
            "°",
            "pole_analysis",
            RUN_POLES,
            "Pole pitch",
        ),
    )
}

METRICS: dict[str, Choice] = {
    c.key: c
    for c in (
        Choice("peak", "Peak of the signal per cycle", "", "technique", RUN_TECHNIQUE),
        Choice("range_of_motion", "Range of motion per cycle", "", "technique", RUN_TECHNIQUE),
        Choice("peak_timing", "Timing of the peak", "% of cycle", "technique", RUN_TECHNIQUE),
        Choice("cycle_time", "Cycle time (technique)", "s", "technique", RUN_TECHNIQUE),
        Choice("distance", "Distance to the baseline (DTW)", "", "technique", RUN_TECHNIQUE),
        Choice("mean_speed", "Mean speed per stroke", "m/s", "simulation", RUN_SIMULATION),
        Choice("peak_leg_force", "Peak leg force per stroke", "kN", "simulation", RUN_SIMULATION),
        Choice("stroke_time", "Stroke time", "s", "simulation", RUN_SIMULATION),
        Choice("pole_cycle_time", "Poling cycle time", "s", "pole_analysis", RUN_POLES),
        Choice("poling_time", "Poling time (pole on the snow)", "s", "pole_analysis", RUN_POLES),
        Choice("poling_share", "Poling share of the cycle", "%", "pole_analysis", RUN_POLES),
        Choice("pole_pitch_plant", "Pole angle at plant (pitch)", "°", "pole_analysis", RUN_POLES),
        Choice("pole_pitch_lift", "Pole angle at lift (pitch)", "°", "pole_analysis", RUN_POLES),
    )
}

TECHNIQUE_FEATURE_SCALE = {"peak_timing": 100.0}  # fraction of the cycle → %
ANGLE_FEATURES = {"peak", "range_of_motion"}


@dataclass(frozen=True)
class SessionRef:
    id: int
    athlete_id: int
    athlete: str
    date: dt.date
    place: str

    def as_dict(self) -> dict[str, Any]:
        return {
            "session_id": self.id,
            "athlete_id": self.athlete_id,
            "athlete": self.athlete,
            "date": self.date.isoformat(),
            "place": self.place,
        }


@dataclass
class Found:
    """One session's stored result for the choice: ``cycles`` (n × 101) for a curve, ``values`` (one per
    cycle) for a metric; ``missing`` says why there is none; ``source`` names where it was read."""

    session: SessionRef
    cycles: np.ndarray | None = None
    values: np.ndarray | None = None
    unit: str = ""
    missing: str | None = None
    source: str = ""
    job_id: int | None = None
    extra: dict[str, Any] = field(default_factory=dict)


def normalise_cycle(y: np.ndarray, points: int = POINTS) -> np.ndarray:
    """One cycle resampled onto 0–100 % of its duration (linear interpolation over sample index)."""
    y = np.asarray(y, dtype=float)
    if y.size < 2:
        return np.full(points, np.nan)
    return np.interp(np.linspace(0.0, 1.0, points), np.linspace(0.0, 1.0, y.size), y)


# ---- sessions -------------------------------------------------------------------------------------


def session_refs(db: Session, sessions: Iterable[TrainingSession]) -> list[SessionRef]:
    out = []
    for s in sessions:
        athlete = db.get(Athlete, s.athlete_id)
        out.append(SessionRef(s.id, s.athlete_id, athlete.name if athlete else "", s.date, s.place or ""))
    return out


def team_sessions(db: Session, team_id: int) -> list[SessionRef]:
    rows = db.execute(
        select(TrainingSession, Athlete)
        .join(Athlete, Athlete.id == TrainingSession.athlete_id)
        .where(Athlete.team_id == team_id)
        .order_by(Athlete.name, Athlete.id, TrainingSession.date, TrainingSession.id)
    ).all()
    return [SessionRef(s.id, a.id, a.name, s.date, s.place or "") for s, a in rows]


def _trials_by_session(db: Session, session_ids: Sequence[int]) -> dict[int, set[int]]:
    out: dict[int, set[int]] = {sid: set() for sid in session_ids}
    if not session_ids:
        return out
    for tid, sid in db.execute(select(Trial.id, Trial.session_id).where(Trial.session_id.in_(session_ids))):
        out[int(sid)].add(int(tid))
    return out


def _latest_jobs(db: Session, team_id: int, kind: str, trials: Mapping[int, set[int]]) -> dict[int, Job]:
    """The newest succeeded job of ``kind`` per session (a simulation sweep only when nothing else)."""
    by_trial: dict[int, int] = {t: s for s, ts in trials.items() for t in ts}
    best: dict[int, tuple[bool, int, Job]] = {}
    for job in db.scalars(
        select(Job)
        .where(Job.team_id == team_id, Job.kind == kind, Job.status == "succeeded")
        .order_by(Job.id.desc())
        .limit(JOB_SCAN)
    ):
        plain = not (job.params or {}).get("sweep")
        for sid in {by_trial[int(t)] for t in job.trial_ids or [] if int(t) in by_trial}:
            rank = (plain, job.id, job)
            if sid not in best or (rank[0], rank[1]) > (best[sid][0], best[sid][1]):
                best[sid] = rank
    return {sid: r[2] for sid, r in best.items()}


# ---- technique (baseline comparisons) -------------------------------------------------------------


def _technique(db: Session, refs: Sequence[SessionRef], signal: str) -> dict[int, list[tuple[dict, str]]]:
    """Per session, the newest comparison of each recording with a baseline of ``signal``: (data, unit)."""
    ids = [r.id for r in refs]
    if not ids:
        return {}
    rows = db.execute(
        select(Comparison, Baseline, Trial)
        .join(Baseline, Baseline.id == Comparison.baseline_id)
        .join(Trial, Trial.id == Comparison.trial_id)
        .where(Trial.session_id.in_(ids), Baseline.signal == signal)
        .order_by(Comparison.id)
    ).all()
    latest: dict[int, tuple[int, dict, str]] = {}
    for comp, baseline, trial in rows:
        latest[trial.id] = (trial.session_id, comp.data or {}, str((baseline.data or {}).get("unit", "")))
    out: dict[int, list[tuple[dict, str]]] = {}
    for sid, data, unit in latest.values():
        out.setdefault(int(sid), []).append((data, unit))
    return out


def _floats(v: Any) -> np.ndarray:
    return np.asarray(
        [np.nan if x is None else x for x in np.ravel(np.asarray(v, dtype=object))], dtype=float
    )


def technique_unit(unit: str) -> str:
    return "°" if unit == "rad" else unit


def _technique_curve(items: list[tuple[dict, str]]) -> tuple[np.ndarray, str]:
    """Each cycle over 0–100 %: registered to the baseline (template + amplitude deviation, timing
    differences removed, as the technique chart shows it) when the comparison stored a registration,
    else its DTW-aligned cycle (which follows the template's timing and can flatten a higher peak)."""
    cycles = []
    for data, unit in items:
        k = DEG if unit == "rad" else 1.0
        at = data.get("amplitude_timing") or {}
        if at.get("amplitude") and at.get("template") and at.get("phase"):
            phase, template = _floats(at["phase"]), _floats(at["template"])
            for row in at["amplitude"]:
                y = (template + _floats(row)) * k
                cycles.append(np.interp(np.linspace(0.0, 1.0, POINTS), phase / max(phase[-1], 1e-12), y))
            continue
        for row in data.get("aligned") or []:
            cycles.append(normalise_cycle(_floats(row) * k))
    return np.asarray(cycles, dtype=float).reshape(-1, POINTS), technique_unit(items[0][1])


def _technique_metric(items: list[tuple[dict, str]], metric: str) -> tuple[np.ndarray, str]:
    values: list[float] = []
    unit = items[0][1]
    for data, u in items:
        if metric == "distance":
            values.extend(_floats(data.get("distances") or []))
            continue
        scale = TECHNIQUE_FEATURE_SCALE.get(metric, 1.0)
        if metric in ANGLE_FEATURES and u == "rad":
            scale = DEG
        values.extend(_floats((data.get("features") or {}).get(metric) or []) * scale)
    shown = METRICS[metric].unit or (technique_unit(unit) if metric in ANGLE_FEATURES else "")
    return np.asarray(values, dtype=float), shown


# ---- simulation and pole arrays -------------------------------------------------------------------


def _strokes(arrays: Mapping[str, np.ndarray]) -> list[np.ndarray]:
    idx = np.asarray(arrays["stroke_index"])
    n = int(np.asarray(arrays["stroke_start"]).size)
    return [m for m in (np.flatnonzero(idx == k) for k in range(n)) if m.size >= 2]


def simulation_curve(arrays: Mapping[str, np.ndarray]) -> np.ndarray:
    total = np.linalg.norm(np.asarray(arrays["ankle_force"], dtype=float), axis=1) / 1000.0
    return np.asarray([normalise_cycle(total[m]) for m in _strokes(arrays)]).reshape(-1, POINTS)


def simulation_metric(arrays: Mapping[str, np.ndarray], metric: str) -> np.ndarray:
    t = np.asarray(arrays["t"], dtype=float)
    total = np.linalg.norm(np.asarray(arrays["ankle_force"], dtype=float), axis=1)
    speed = np.asarray(arrays["com_speed"], dtype=float)
    fn: dict[str, Callable[[np.ndarray], float]] = {
        "mean_speed": lambda m: float(speed[m].mean()),
        "peak_leg_force": lambda m: float(total[m].max()) / 1000.0,
        "stroke_time": lambda m: float(t[m][-1] - t[m][0]),
    }
    return np.asarray([fn[metric](m) for m in _strokes(arrays)], dtype=float)


def pole_curve(arrays: Mapping[str, np.ndarray]) -> np.ndarray:
    """Pitch (°) from each plant to the next plant, normalised to 0–100 % of the poling cycle."""
    t = np.asarray(arrays["time"], dtype=float)
    pitch = np.asarray(arrays["pitch"], dtype=float) * DEG
    plant = np.asarray(arrays.get("cycle_plant_time", np.zeros(0)), dtype=float)
    ct = np.asarray(arrays.get("cycle_cycle_time", np.zeros(0)), dtype=float)
    out = []
    for p, c in zip(plant, ct, strict=False):
        if not (np.isfinite(p) and np.isfinite(c)) or c <= 0:
            continue
        m = (t >= p) & (t <= p + c)
        if m.sum() >= 2:
            out.append(np.interp(np.linspace(p, p + c, POINTS), t[m], pitch[m]))
    return np.asarray(out, dtype=float).reshape(-1, POINTS)


def pole_metric(arrays: Mapping[str, np.ndarray], metric: str) -> np.ndarray:
    def a(name: str) -> np.ndarray:
        return np.asarray(arrays.get(f"cycle_{name}", np.zeros(0)), dtype=float)

    if metric == "pole_cycle_time":
        return a("cycle_time")
    if metric == "poling_time":
        return a("contact_time")
    if metric == "poling_share":
        return 100.0 * a("contact_time") / a("cycle_time")
    if metric == "pole_pitch_plant":
        return a("pitch_plant") * DEG
    return a("pitch_lift") * DEG


# ---- one call per page ----------------------------------------------------------------------------


def _missing(choice: Choice, signal: str | None) -> str:
    what = choice.label.lower() + (f" of {signal}" if choice.source == "technique" and signal else "")
    return f"No stored result for {what} in this session: {choice.what_to_run}."


def find(
    db: Session,
    team_id: int,
    refs: Sequence[SessionRef],
    choice: Choice,
    *,
    curve: bool,
    signal: str | None,
    load_arrays: Callable[[Job], dict[str, np.ndarray]],
) -> list[Found]:
    """Each session's stored result for ``choice`` (a curve when ``curve``, else a metric)."""
    out = [Found(session=r) for r in refs]
    if choice.source == "technique":
        if not signal:
            raise ApiError(422, "choose the signal (signal=…) for a technique curve or metric")
        items = _technique(db, refs, signal)
        for f in out:
            got = items.get(f.session.id)
            if not got:
                f.missing = _missing(choice, signal)
                continue
            f.source = f"comparison with a baseline of {signal_label(signal).lower()}"
            if curve:
                f.cycles, f.unit = _technique_curve(got)
            else:
                f.values, f.unit = _technique_metric(got, choice.key)
    else:
        jobs = _latest_jobs(db, team_id, choice.source, _trials_by_session(db, [r.id for r in refs]))
        for f in out:
            job = jobs.get(f.session.id)
            if job is None:
                f.missing = _missing(choice, None)
                continue
            try:
                arrays = load_arrays(job)
            except ApiError as exc:
                f.missing = f"The result file of job {job.id} is missing ({exc.detail})."
                continue
            f.job_id, f.source, f.unit = job.id, f"job {job.id}", choice.unit
            try:
                if choice.source == "simulation":
                    got_c = simulation_curve(arrays) if curve else None
                    got_v = None if curve else simulation_metric(arrays, choice.key)
                else:
                    got_c = pole_curve(arrays) if curve else None
                    got_v = None if curve else pole_metric(arrays, choice.key)
            except KeyError as exc:
                f.missing = f"Job {job.id} stored no {exc.args[0]!r}; run it again with this version."
                continue
            f.cycles, f.values = got_c, got_v
    for f in out:
        data = f.cycles if curve else f.values
        if f.missing is None and (data is None or data.size == 0 or not np.isfinite(data).any()):
            f.missing = f"The stored result ({f.source}) holds no complete cycle for this choice."
            f.cycles = f.values = None
    return out


def summary_of(f: Found, curve: bool) -> dict[str, Any]:
    """JSON of one session's result: mean ± SD curve (0–100 %) or per-cycle values with mean and SD."""
    body: dict[str, Any] = {
        **f.session.as_dict(),
        "unit": f.unit,
        "missing": f.missing,
        "source": f.source,
        "job_id": f.job_id,
    }
    if curve and f.cycles is not None:
        body["n_cycles"] = int(f.cycles.shape[0])
        body["cycle_percent"] = np.linspace(0.0, 100.0, POINTS).tolist()
        body["mean"] = np.nanmean(f.cycles, axis=0).tolist()
        body["sd"] = (
            np.nanstd(f.cycles, axis=0, ddof=1) if f.cycles.shape[0] > 1 else np.full(POINTS, np.nan)
        ).tolist()
    elif not curve and f.values is not None:
        v = f.values[np.isfinite(f.values)]
        body["n_cycles"] = int(v.size)
        body["values"] = f.values.tolist()
        body["mean"] = float(v.mean())
        body["sd"] = float(v.std(ddof=1)) if v.size > 1 else None
    else:
        body["n_cycles"] = 0
    return body


def results_dir_loader(results_dir: Path) -> Callable[[Job], dict[str, np.ndarray]]:
    from xcski.api.routers.results import job_arrays

    return lambda job: job_arrays(results_dir, job)


def technique_signals(db: Session, team_id: int) -> list[dict[str, str]]:
    """The signals the team has baselines of (what a technique curve or metric can show)."""
    rows = db.execute(
        select(Baseline.signal, Baseline.data)
        .join(Athlete, Athlete.id == Baseline.athlete_id)
        .where(Athlete.team_id == team_id)
        .order_by(Baseline.id)
    ).all()
    seen: dict[str, str] = {}
    for signal, data in rows:
        seen.setdefault(signal, technique_unit(str((data or {}).get("unit", ""))))
    return [{"signal": s, "label": signal_label(s), "unit": u} for s, u in seen.items()]
