"""The headline card of a result page: 3–6 numbers a coach asks about, in words with units, each with
its change against the athlete's baseline or previous session and whether that change is outside the
usual spread, plus one sentence of what changed and where in the cycle.

Pure functions from a job's stored results (its JSON summary and its ``.npz`` arrays) to a dict::

    {"items": [{"label", "value", "unit", "text", "change", "change_text", "outside_spread",
                "spread", "note"}, ...],
     "sentence": str, "against": str | None, "caution": str | None}

``value``/``change``/``spread`` are numbers in ``unit`` (degrees, never radians); ``text`` and
``change_text`` are the same in words for the page and the report.  "Usual spread" is ±2 SD of the
quantity's variation: between the baseline's cycles (technique), between the strokes or cycles of the
session compared with (simulation, poles).  One module serves the API (``/jobs/{id}/headline``) and the
HTML report, so both say the same thing.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

G = 9.81  # m/s², for "× body weight"
SPREAD_SD = 2.0  # a change is "outside the usual spread" beyond ±2 SD


@dataclass(frozen=True)
class Previous:
    """What a result is compared with when it has no baseline of its own: the same kind of result of the
    athlete's previous session (``label`` says which, e.g. "the 12 Jan 2026 session")."""

    summary: Mapping[str, Any]
    arrays: Mapping[str, np.ndarray]
    label: str


def _finite(x: Any) -> float | None:
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def _num(v: float | None, digits: int = 3) -> str:
    if v is None:
        return "—"
    if v == 0:
        return "0"
    mag = math.floor(math.log10(abs(v)))
    decimals = max(0, digits - 1 - mag)
    return f"{v:.{decimals}f}"


def _signed(v: float, digits: int = 2) -> str:
    s = _num(abs(v), digits)
    return ("+" if v > 0 else "−" if v < 0 else "±") + s


def _sd(values: Sequence[float]) -> float | None:
    a = np.asarray([v for v in values if v is not None and math.isfinite(v)], dtype=float)
    return float(np.std(a, ddof=1)) if a.size > 1 else None


def item(
    label: str,
    value: float | None,
    unit: str,
    *,
    text: str | None = None,
    change: float | None = None,
    spread: float | None = None,
    against: str | None = None,
    note: str | None = None,
    digits: int = 3,
) -> dict[str, Any]:
    """One headline number. ``spread`` is one SD of the usual variation; the change is outside it when
    |change| > 2 SD (``None`` when there is nothing to compare with or no spread is known)."""
    unit_sp = "" if unit in ("°", "") else " "
    outside = (
        None if change is None or spread is None or spread <= 0 else bool(abs(change) > SPREAD_SD * spread)
    )
    change_text = None
    if change is not None:
        change_text = f"{_signed(change, 2)}{unit_sp}{unit}" + (f" vs {against}" if against else "")
        if outside is True:
            change_text += f", outside ±{SPREAD_SD:g} SD"
        elif outside is False:
            change_text += f", within ±{SPREAD_SD:g} SD"
    return {
        "label": label,
        "value": value,
        "unit": unit,
        "text": text if text is not None else f"{_num(value, digits)}{unit_sp}{unit}",
        "change": change,
        "change_text": change_text,
        "outside_spread": outside,
        "spread": spread,
        "note": note,
    }


def symmetry_index(left: float, right: float) -> float | None:
    """(L − R) / mean(L, R) × 100 %: > 0 the left side is larger (Robinson et al. 1987)."""
    mean = 0.5 * (left + right)
    if not math.isfinite(mean) or mean == 0:
        return None
    return 100.0 * (left - right) / mean


def _ranges(phase_pct: np.ndarray, mask: np.ndarray) -> list[tuple[float, float]]:
    """Contiguous runs of ``mask`` as (start %, end %) of the cycle."""
    out: list[tuple[float, float]] = []
    start = None
    for k, m in enumerate(mask):
        if m and start is None:
            start = k
        if (not m or k == mask.size - 1) and start is not None:
            end = k if m else k - 1
            out.append((float(phase_pct[start]), float(phase_pct[end])))
            start = None
    return out


def out_of_band(phase_pct: np.ndarray, deviation: np.ndarray, sd: np.ndarray) -> list[tuple[float, float]]:
    """Where in the cycle |deviation| leaves the band of one baseline SD, longest first; runs shorter than
    3 % of the cycle are dropped (one-sample spikes are not a change of technique)."""
    dev = np.asarray(deviation, dtype=float)
    band = np.asarray(sd, dtype=float)
    mask = np.isfinite(dev) & np.isfinite(band) & (np.abs(dev) > band)
    runs = [r for r in _ranges(np.asarray(phase_pct, dtype=float), mask) if r[1] - r[0] >= 3.0]
    return sorted(runs, key=lambda r: r[0] - r[1])


# ---- stroke forces (simulation) ---------------------------------------------------------------------


def _strokes(summary: Mapping[str, Any], arrays: Mapping[str, np.ndarray]) -> list[dict[str, Any]]:
    """Per stroke: side, duration (s), peak total / propulsive force (N), mean speed (m/s) and where in the
    stroke the total force peaks (% of the stroke), from the stored arrays."""
    t = np.asarray(arrays["t"], dtype=float)
    idx = np.asarray(arrays["stroke_index"])
    side = np.asarray(arrays["side"])
    force = np.asarray(arrays["ankle_force"], dtype=float)
    speed = np.asarray(arrays["com_speed"], dtype=float)
    total = np.linalg.norm(force, axis=1)
    out = []
    for k in range(int(np.asarray(arrays["stroke_start"]).size)):
        m = np.flatnonzero(idx == k)
        if m.size < 2:
            continue
        tk = t[m]
        peak_at = int(np.argmax(total[m]))
        out.append(
            {
                "number": k + 1,
                "side": "left" if int(side[m[0]]) > 0 else "right",
                "duration": float(tk[-1] - tk[0]),
                "peak_total": float(total[m].max()),
                "peak_propulsive": float(force[m, 0].max()),
                "mean_speed": float(speed[m].mean()),
                "peak_phase": 100.0 * (tk[peak_at] - tk[0]) / max(tk[-1] - tk[0], 1e-12),
            }
        )
    return out


def _mean(rows: Sequence[Mapping[str, Any]], key: str) -> float | None:
    vals = [r[key] for r in rows if _finite(r.get(key)) is not None]
    return float(np.mean(vals)) if vals else None


def simulation_headline(
    summary: Mapping[str, Any],
    arrays: Mapping[str, np.ndarray],
    previous: Previous | None = None,
    *,
    forces_from_model: bool = False,
) -> dict[str, Any]:
    """Speed, peak leg push (kN and × body weight), propulsive peak, stroke time, left/right symmetry of
    the push; against the athlete's previous simulated session when there is one."""
    strokes = _strokes(summary, arrays)
    mass = _finite((summary.get("params") or {}).get("mass"))
    prev = _strokes(previous.summary, previous.arrays) if previous else []
    against = previous.label if previous else None

    def change(key: str, now: float | None) -> tuple[float | None, float | None]:
        if not prev or now is None:
            return None, None
        before = _mean(prev, key)
        return (None if before is None else now - before), _sd([r[key] for r in prev])

    speed = _finite(summary.get("mean_speed"))
    if speed is None:
        speed = _finite(np.asarray(arrays.get("mean_speed", np.nan)))
    prev_speed = _finite(previous.summary.get("mean_speed")) if previous else None
    d_speed = None if speed is None or prev_speed is None else speed - prev_speed
    items = [
        item(
            "Mean speed",
            speed,
            "m/s",
            text=f"{_num(speed)} m/s ({_num(None if speed is None else 3.6 * speed)} km/h)",
            change=d_speed,
            spread=_sd([r["mean_speed"] for r in prev]) if prev else None,
            against=against,
        )
    ]
    push = _mean(strokes, "peak_total")
    bw = None if push is None or mass is None else push / (mass * G)
    d_push, sd_push = change("peak_total", push)
    items.append(
        item(
            "Peak leg force (gliding leg, per stroke)",
            None if push is None else push / 1000.0,
            "kN",
            text=f"{_num(None if push is None else push / 1000)} kN"
            + (f" ({_num(bw, 3)} × body weight)" if bw is not None else ""),
            change=None if d_push is None else d_push / 1000.0,
            spread=None if sd_push is None else sd_push / 1000.0,
            against=against,
        )
    )
    prop = _mean(strokes, "peak_propulsive")
    d_prop, sd_prop = change("peak_propulsive", prop)
    items.append(
        item("Peak propulsive force", prop, "N", change=d_prop, spread=sd_prop, against=against, digits=3)
    )
    dur = _mean(strokes, "duration")
    d_dur, sd_dur = change("duration", dur)
    items.append(item("Stroke time", dur, "s", change=d_dur, spread=sd_dur, against=against))
    left = [r["peak_total"] for r in strokes if r["side"] == "left"]
    right = [r["peak_total"] for r in strokes if r["side"] == "right"]
    si = None
    if left and right:
        si = symmetry_index(float(np.mean(left)), float(np.mean(right)))
        items.append(
            item(
                "Left/right symmetry of the peak leg force",
                si,
                "%",
                text=f"{_signed(si, 2)} %" if si is not None else "—",
                # no spread: a single session's L/R difference has no "usual" range to judge it by
                note="(L − R) / mean(L, R); > 0: the left leg pushes harder",
            )
        )
    phase = _mean(strokes, "peak_phase")
    words = []
    if push is not None and phase is not None:
        words.append(
            f"The leg force peaks at {_num(push / 1000)} kN"
            + (f" ({_num(bw, 3)} × body weight)" if bw is not None else "")
            + (
                " right at the start of the stroke, as the weight goes onto the gliding ski"
                if phase < 5
                else f" at {phase:.0f} % of the stroke"
            )
        )
    if d_speed is not None and speed is not None:
        words.append(
            f"mean speed {_num(speed)} m/s is {_num(abs(d_speed), 2)} m/s "
            f"{'faster' if d_speed >= 0 else 'slower'} than in {against}"
        )
    elif speed is not None:
        words.append(f"mean speed {_num(speed)} m/s (no earlier simulated session to compare with)")
    if si is not None and abs(si) >= 5:
        words.append(f"the {'left' if si > 0 else 'right'} leg pushes {abs(si):.0f} % harder")
    sentence = ("; ".join(words) + ".") if words else "No strokes to summarise."
    caution = None
    if forces_from_model:
        caution = (
            "The binding forces of this session were generated by the simulation model itself (synthetic "
            "demo data), so agreement between measured and simulated forces says nothing about accuracy."
        )
    out = {
        "items": items,
        "sentence": sentence[0].upper() + sentence[1:],
        "against": against,
        "caution": caution,
    }
    if "sweep_values" in arrays:
        out = _with_sweep(out, summary, arrays)
    return out


def _with_sweep(
    base: dict[str, Any], summary: Mapping[str, Any], arrays: Mapping[str, np.ndarray]
) -> dict[str, Any]:
    """A sweep result: the fastest and slowest variant against the run as recorded (the spread is the
    stroke-to-stroke speed variation of the recorded run, to judge whether a gain is more than noise)."""
    from xcski.figures.labels import param_label

    keys = list((summary.get("sweep") or {}).get("keys") or [])
    values = np.asarray(arrays["sweep_values"], dtype=float).reshape(-1, max(len(keys), 1))
    mean = np.asarray(arrays["sweep_mean_speed"], dtype=float)
    ok = np.isfinite(mean)
    base_speed = float(np.asarray(arrays["mean_speed"]))
    if not ok.any():
        return base
    best = int(np.nanargmax(np.where(ok, mean, -np.inf)))
    worst = int(np.nanargmin(np.where(ok, mean, np.inf)))
    stroke_sd = _sd([r["mean_speed"] for r in _strokes(summary, arrays)])

    def variant(k: int) -> str:
        return ", ".join(f"{param_label(key)} {_num(float(values[k, j]))}" for j, key in enumerate(keys))

    items = [
        base["items"][0],
        item(
            "Fastest variant",
            float(mean[best]),
            "m/s",
            change=float(mean[best]) - base_speed,
            spread=stroke_sd,
            against="the run as recorded",
            note=variant(best),
        ),
        item(
            "Slowest variant",
            float(mean[worst]),
            "m/s",
            change=float(mean[worst]) - base_speed,
            spread=stroke_sd,
            against="the run as recorded",
            note=variant(worst),
        ),
        item("Variants run", float(ok.sum()), "", text=f"{int(ok.sum())} of {mean.size}"),
    ]
    sentence = (
        f"Of {int(ok.sum())} variants the fastest ({variant(best)}) reaches {_num(float(mean[best]))} m/s, "
        f"{_signed(float(mean[best]) - base_speed, 2)} m/s against the run as recorded; the slowest "
        f"({variant(worst)}) {_num(float(mean[worst]))} m/s."
    )
    return {**base, "items": items, "sentence": sentence}


# ---- technique vs baseline (DTW compare) ------------------------------------------------------------

FEATURE_WORDS = {
    "peak": ("Peak {signal}", "°"),
    "peak_timing": ("Timing of the peak", "% of cycle"),
    "range_of_motion": ("Range of motion", "°"),
    "cycle_time": ("Cycle time", "s"),
}


def compare_headline(summary: Mapping[str, Any], arrays: Mapping[str, np.ndarray]) -> dict[str, Any]:
    """Key features of the (first) compared recording against the baseline: session mean, change against
    the baseline mean, outside ±2 SD of the baseline's cycle-to-cycle spread; the sentence says where in
    the cycle the registered session mean leaves the baseline band."""
    from xcski.engines import technique as dtw_engine
    from xcski.figures.labels import signal_label
    from xcski.jobs.signals import display_baseline, display_comparison

    baseline = dtw_engine.Baseline.from_dict(json.loads(str(arrays["baseline_json"])))
    comps = [dtw_engine.Comparison.from_dict(d) for d in json.loads(str(arrays["comparisons_json"]))]
    trials = list(summary.get("trials") or [])
    if not comps:
        return {"items": [], "sentence": "Nothing was compared.", "against": None, "caution": None}
    shown = display_baseline(baseline)
    # the latest session compared is the one the coach asks about (a job may hold several recordings)
    pick = max(
        range(len(comps)),
        key=lambda k: (str((trials[k] if k < len(trials) else {}).get("session_date") or ""), k),
    )
    c = display_comparison(comps[pick], baseline.unit)
    angle = shown.unit == "deg"
    unit_of_signal = "°" if angle else (shown.unit or "")
    signal = signal_label(shown.signal or "signal")
    against = "baseline"
    items = []
    changes: list[str] = []
    for feature, (label, unit) in FEATURE_WORDS.items():
        if feature not in c.feature_mean:
            continue
        scale = 100.0 if feature == "peak_timing" else 1.0
        u = unit if unit != "°" else unit_of_signal
        members = np.asarray(shown.member_features.get(feature, []), dtype=float) * scale
        sd = float(np.std(members, ddof=1)) if members.size > 1 else None
        value = _finite(c.feature_mean[feature])
        delta = _finite(c.feature_delta[feature])
        it = item(
            label.format(signal=signal.lower()),
            None if value is None else value * scale,
            u,
            change=None if delta is None else delta * scale,
            spread=sd,
            against=against,
        )
        items.append(it)
        if it["outside_spread"]:
            changes.append(f"{it['label'].lower()} {it['change_text'].split(' vs ')[0]}")
    where = technique_regions(shown, c)
    name = trials[pick].get("name", "the session") if pick < len(trials) else "the session"
    if where:
        a, b, direction, size = where[0]
        sentence = (
            f"{signal} is {_num(abs(size), 2)}{'°' if angle else ' ' + unit_of_signal} "
            f"{direction} than in the baseline from {a:.0f} to {b:.0f} % of the cycle"
        )
    else:
        sentence = f"{signal} stays within the baseline's ±1 SD band over the whole cycle"
    if changes:
        sentence += "; outside the usual spread: " + ", ".join(changes)
    sentence += f" ({name}" + (
        f", and {len(comps) - 1} more recording(s) in the tables)" if len(comps) > 1 else ")"
    )
    return {"items": items, "sentence": sentence + ".", "against": "the athlete's baseline", "caution": None}


def technique_regions(shown: Any, c: Any) -> list[tuple[float, float, str, float]]:
    """Where the session's mean curve leaves the baseline band (±1 SD): (start %, end %, "higher"/"lower",
    mean difference there) — after registration when the job has one (what the technique chart shows),
    else along the DTW-aligned mean."""
    at = c.amplitude_timing or {}
    if at.get("amplitude_mean") and at.get("amplitude_sd"):
        x = 100.0 * np.asarray(at["phase"], dtype=float)
        dev = np.asarray([np.nan if v is None else v for v in at["amplitude_mean"]], dtype=float)
        sd = np.asarray([np.nan if v is None else v for v in at["amplitude_sd"]], dtype=float)
    else:
        dev = np.asarray(c.aligned, dtype=float).mean(axis=0) - np.asarray(shown.envelope_mean, dtype=float)
        sd = np.asarray(shown.envelope_sd, dtype=float)
        x = 100.0 * np.arange(dev.size) / dev.size
    out = []
    for a, b in out_of_band(x, dev, sd):
        m = (x >= a) & (x <= b)
        d = float(np.nanmean(dev[m]))
        out.append((a, b, "higher" if d > 0 else "lower", d))
    return out


# ---- pole angles ------------------------------------------------------------------------------------


def _pole_cycles(arrays: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    keys = (
        "cycle_time",
        "contact_time",
        "pitch_plant",
        "pitch_lift",
        "roll_plant",
        "propulsive_force_peak",
        "power_cycle_mean",
    )
    return {k: np.asarray(arrays.get(f"cycle_{k}", np.zeros(0)), dtype=float) for k in keys}


def _key(key: str | None) -> str:
    if key is None:
        raise ValueError("internal: a headline item needs a stored key or a series")
    return key


def _fmean(a: np.ndarray) -> float | None:
    f = a[np.isfinite(a)]
    return float(f.mean()) if f.size else None


def _fsd(a: np.ndarray) -> float | None:
    f = a[np.isfinite(a)]
    return float(f.std(ddof=1)) if f.size > 1 else None


def poles_headline(
    summary: Mapping[str, Any], arrays: Mapping[str, np.ndarray], previous: Previous | None = None
) -> dict[str, Any]:
    """Cycle time, poling (contact) time and its share of the cycle, pole pitch at plant and at lift
    (degrees), propulsive force peak when a force channel exists; against the previous session."""
    now = _pole_cycles(arrays)
    before = _pole_cycles(previous.arrays) if previous else None
    against = previous.label if previous else None
    deg = 180.0 / math.pi
    share = now["contact_time"] / now["cycle_time"] * 100.0 if now["cycle_time"].size else np.zeros(0)

    def make(
        label: str, key: str | None, unit: str, scale: float = 1.0, series: np.ndarray | None = None
    ) -> dict:
        # a series is given for the derived metrics, a key for the stored ones
        a = series if series is not None else now[_key(key)] * scale
        value = _fmean(a)
        d = sd = None
        if before is not None:
            b = (
                before["contact_time"] / before["cycle_time"] * 100.0
                if series is not None
                else before[_key(key)] * scale
            )
            mb = _fmean(b)
            d = None if value is None or mb is None else value - mb
            sd = _fsd(b)
        return item(label, value, unit, change=d, spread=sd, against=against)

    items = [
        make("Cycle time", "cycle_time", "s"),
        make("Poling time (pole on the snow)", "contact_time", "s"),
        make("Poling share of the cycle", None, "%", series=share),
        make("Pole angle at plant (pitch)", "pitch_plant", "°", deg),
        make("Pole angle at lift (pitch)", "pitch_lift", "°", deg),
    ]
    if np.isfinite(now["propulsive_force_peak"]).any():
        items.append(make("Peak propulsive pole force", "propulsive_force_peak", "N"))
    if np.isfinite(now["power_cycle_mean"]).any():
        # P = F_prop·v averaged over the whole cycle (J·v / T); the speed and its source are in the sentence
        items.append(make("Pole power over the cycle", "power_cycle_mean", "W"))
    n = int(now["cycle_time"].size)
    ct, pt = _fmean(now["cycle_time"]), _fmean(now["contact_time"])
    pp, pl = _fmean(now["pitch_plant"] * deg), _fmean(now["pitch_lift"] * deg)
    if ct is None or pt is None:
        sentence = "No complete poling cycle was found."
    else:
        sentence = (
            f"{n} poling cycles of {_num(ct)} s; the pole is on the snow for {_num(pt)} s "
            f"({100 * pt / ct:.0f} % of the cycle, from plant at 0 % to lift at {100 * pt / ct:.0f} %)"
        )
        if pp is not None and pl is not None:
            sentence += f", tilting from {_num(pp, 2)}° at plant to {_num(pl, 2)}° at lift"
        outside = [i for i in items if i["outside_spread"]]
        if outside:
            sentence += "; outside the usual spread: " + ", ".join(
                f"{i['label'].lower()} {i['change_text'].split(' vs ')[0]}" for i in outside
            )
        elif against:
            sentence += f"; nothing outside the usual spread of {against}"
        else:
            sentence += " (no earlier pole session of this athlete to compare with)"
    power = summary.get("power")
    if isinstance(power, dict) and power.get("text"):
        sentence += ". " + str(power["text"]).rstrip(".")
    return {"items": items, "sentence": sentence + ".", "against": against, "caution": None}


def headline_for(
    kind: str,
    summary: Mapping[str, Any],
    arrays: Mapping[str, np.ndarray],
    previous: Previous | None = None,
    *,
    forces_from_model: bool = False,
) -> dict[str, Any] | None:
    """The headline of a result kind, or None for kinds without one (self-test, baseline build)."""
    if kind == "simulation" and "t" in arrays:
        return simulation_headline(summary, arrays, previous, forces_from_model=forces_from_model)
    if kind == "dtw_compare" and "comparisons_json" in arrays:
        return compare_headline(summary, arrays)
    if kind == "pole_analysis" and "cycle_cycle_time" in arrays:
        return poles_headline(summary, arrays, previous)
    return None
