"""Plain labels at the edge: column names with units for CSV (``peak_knee_flexion_deg``), the same in
words for a person ("Peak knee flexion (°)"), degrees instead of radians, strokes numbered from 1.

The job kinds' ``tables()`` keep their internal column keys; :func:`tidy_table` turns one table into
what the API, the page and the report show, so a CSV opened in a spreadsheet says what every column is
and in which unit.  Radians stay inside the ``.npz`` arrays only.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from typing import Any

import numpy as np

# Trailing unit tokens of a column name, longest first, and how a person reads them.
UNIT_SUFFIXES: tuple[tuple[str, str], ...] = (
    ("_m_per_s", "m/s"),
    ("_km_per_h", "km/h"),
    ("_percent", "%"),
    ("_per_min", "per min"),  # the pole engine's cycle rate (cycles per minute)
    ("_pct", "%"),  # the pole engine's shares and symmetry indices
    ("_deg", "°"),
    ("_kN", "kN"),
    ("_Ns", "N·s"),
    ("_ms", "ms"),
    ("_m2", "m²"),
    ("_kg", "kg"),
    ("_Hz", "Hz"),
    ("_N", "N"),
    ("_W", "W"),
    ("_J", "J"),
    ("_s", "s"),
    ("_m", "m"),
)

PARAMS = {
    "mu": ("friction coefficient μ", ""),
    "cd_a": ("drag area cd·A", "m²"),
    "mass": ("body mass", "kg"),
    "slope_deg": ("slope", "°"),
    "skating_angle_deg": ("skating angle", "°"),
}


def param_label(key: str) -> str:
    words, unit = PARAMS.get(key, (key.replace("_", " "), ""))
    return f"{words} ({unit})" if unit else words


def param_column(key: str) -> str:
    return {"cd_a": "cd_a_m2", "mass": "mass_kg"}.get(key, key)


SIDES = {"R": "right", "L": "left"}
JOINT_AXES = {
    "Knee": "knee flexion",
    "Hip": "hip flexion",
    "Ankle": "ankle dorsiflexion",
    "Elbow": "elbow flexion",
}


def signal_label(signal: str) -> str:
    """ "RKneeAngles.x" → "Right knee flexion"; "knee_flexion" → "Knee flexion";
    "left_sensor/gyr_y" → "Left sensor, gyro y"."""
    m = re.fullmatch(r"([LR])(Knee|Hip|Ankle|Elbow)Angles\.x", signal)
    if m:
        s = f"{SIDES[m.group(1)]} {JOINT_AXES[m.group(2)]}"
        return s[:1].upper() + s[1:]
    s = signal.replace("/", ", ").replace("gyr_", "gyro ").replace("acc_", "acceleration ").replace("_", " ")
    return s[:1].upper() + s[1:]


def header_label(column: str) -> str:
    """A CSV column name in words with its unit: "peak_propulsive_force_N" → "Peak propulsive force (N)"."""
    name, unit = column, ""
    for suffix, shown in UNIT_SUFFIXES:
        if column.endswith(suffix) and len(column) > len(suffix):
            name, unit = column[: -len(suffix)], shown
            break
    words = re.sub(r"_+", " ", name).strip()
    words = words.replace("dtw", "DTW").replace("pearson r", "Pearson r").replace(" sd", " SD")
    words = words[:1].upper() + words[1:]
    return f"{words} ({unit})" if unit else words


STROKE_COLUMNS = {
    "stroke": "stroke",
    "side": "side",
    "start": "start_s",
    "peak_propulsive": "peak_propulsive_force_N",
    "peak_lateral": "peak_lateral_force_N",
    "peak_vertical": "peak_vertical_force_N",
    "peak_total": "peak_total_force_N",
    "mean_speed": "mean_speed_m_per_s",
}

STEADY_COLUMNS = {
    "effort": "effort",
    "mean_speed": "steady_speed_m_per_s",
    "start_speed": "start_speed_m_per_s",
    "time_to_95": "time_to_95_percent_s",
    "push_scale": "push_scale",
    "mean_propulsive_power": "mean_propulsive_power_W",
}

EFFORT_WORDS = {"same_force_profile": "same force profile", "same_power": "same mean propulsive power"}

FEATURE_WORDS = {
    "peak": "peak",
    "peak_timing": "timing of the peak",
    "range_of_motion": "range of motion",
    "cycle_time": "cycle time",
    "dtw_distance": "DTW distance to the baseline",
}


def _finite_or_none(v: Any) -> Any:
    return None if isinstance(v, float) and not math.isfinite(v) else v


def symmetry_rows(strokes: Sequence[dict[str, Any]]) -> list[list[Any]]:
    """Per metric: mean of the left strokes, of the right strokes, and (L − R) / mean(L, R) × 100 %."""
    from xcski.figures.headline import symmetry_index

    rows = []
    for key, col in STROKE_COLUMNS.items():
        if not col.endswith(("_N", "_m_per_s")):
            continue
        left = [s[key] for s in strokes if s.get("side") == "left" and s.get(key) is not None]
        right = [s[key] for s in strokes if s.get("side") == "right" and s.get(key) is not None]
        if not left or not right:
            continue
        lm, rm = float(np.mean(left)), float(np.mean(right))
        rows.append([header_label(col), lm, rm, symmetry_index(lm, rm), len(left), len(right)])
    return rows


OUTLIER_MAD = 3.5  # robust z (0.6745 · |x − median| / MAD) beyond which a cycle is marked (Iglewicz–Hoaglin)
# the per-cycle columns judged for outliers, by table: what a coach would question first
OUTLIER_COLUMNS = {
    ("simulation", "strokes"): ("peak_total_force_N", "peak_propulsive_force_N", "mean_speed_m_per_s"),
    ("pole_analysis", "cycles"): ("cycle_time_s", "contact_time_s", "pitch_plant_deg", "pitch_lift_deg"),
    ("pole_analysis", "cycles_right"): (
        "cycle_time_s",
        "contact_time_s",
        "pitch_plant_deg",
        "pitch_lift_deg",
    ),
}


def _with_outlier_words(title: str) -> str:
    """ "Per-cycle timing (angles …)" → "Per-cycle timing, outliers marked with why (angles …)": the method
    note stays last, where the page folds it under the heading."""
    head, sep, rest = title.partition(" (")
    return f"{head}, outliers marked with why{sep}{rest}"


def mark_outliers(columns: list[str], rows: list[list[Any]], judged: Sequence[str]) -> list[list[Any]]:
    """Rows with an ``outlier_why`` column added: for each judged column whose value lies more than
    ``OUTLIER_MAD`` robust SDs (median absolute deviation) from the table's median, the sentence of why;
    None for an ordinary row. Only marked, never removed: the coach decides."""
    found: list[list[str]] = [[] for _ in rows]
    for name in judged:
        if name not in columns:
            continue
        j = columns.index(name)
        vals = np.asarray([r[j] if isinstance(r[j], int | float) else np.nan for r in rows], dtype=float)
        ok = np.isfinite(vals)
        if ok.sum() < 5:
            continue
        med = float(np.median(vals[ok]))
        mad = float(np.median(np.abs(vals[ok] - med)))
        if mad <= 0:
            continue
        z = 0.6745 * (vals - med) / mad
        words, _, unit = header_label(name).rstrip(")").partition(" (")
        unit = "" if not unit else unit if unit in ("°", "%") else f" {unit}"
        for i in np.flatnonzero(ok & (np.abs(z) > OUTLIER_MAD)):
            side = "above" if z[i] > 0 else "below"
            found[i].append(
                f"{words.lower()} {vals[i]:.4g}{unit}, "
                f"{abs(z[i]):.1f} robust SD {side} the median {med:.4g}{unit}"
            )
    return [[*r, "; ".join(f) if f else None] for r, f in zip(rows, found, strict=True)]


def tidy_table(
    kind: str, name: str, title: str, columns: list[str], rows: list[list[Any]], summary: dict[str, Any]
) -> list[tuple[str, str, list[str], list[list[Any]]]]:
    """One job table as (name, title, CSV columns with units, rows), plus any table derived from it
    (left/right symmetry of the strokes)."""
    rows = [[_finite_or_none(v) for v in r] for r in rows]
    if kind == "simulation" and name == "strokes":
        cols = [STROKE_COLUMNS.get(c, c) for c in columns]
        k = columns.index("stroke") if "stroke" in columns else None
        out_rows = [[(v + 1 if j == k and isinstance(v, int) else v) for j, v in enumerate(r)] for r in rows]
        judged = OUTLIER_COLUMNS[(kind, name)]
        out_rows, cols = mark_outliers(cols, out_rows, judged), [*cols, "outlier_why"]
        out = [
            (
                name,
                "Per stroke: peak binding forces and mean speed (strokes from 1; outliers marked with why)",
                cols,
                out_rows,
            )
        ]
        sym = symmetry_rows(summary.get("strokes") or [])
        if sym:
            out.append(
                (
                    "symmetry",
                    "Left/right symmetry: (L − R) / mean(L, R) × 100 % (> 0: left larger)",
                    [
                        "metric",
                        "left_mean",
                        "right_mean",
                        "symmetry_index_percent",
                        "left_strokes",
                        "right_strokes",
                    ],
                    sym,
                )
            )
        return out
    if kind == "simulation" and name == "sweep":
        cols = [param_column(c) for c in columns]
        cols = [
            {
                "mean_speed": "mean_speed_m_per_s",
                "final_speed": "final_speed_m_per_s",
                "delta_mean_speed": "change_of_mean_speed_m_per_s",
            }.get(c, c)
            for c in cols
        ]
        return [(name, "Parameter sweep: speed of every variant and its change against the run", cols, rows)]
    if kind == "simulation" and name == "steady_state":
        cols = [STEADY_COLUMNS.get(c, c) for c in columns]
        out_rows = [[EFFORT_WORDS.get(r[0], r[0]), *r[1:]] for r in rows]
        return [(name, "Steady speed under two effort assumptions", cols, out_rows)]
    if kind == "simulation" and name == "energy_budget":
        return [(name, title, ["term", "energy_J"], rows)]
    if kind == "simulation" and name == "bland_altman":
        cols = [c if c in ("n",) else f"{c}_N" for c in columns]
        return [(name, title, cols, rows)]
    if kind == "pole_analysis" and name == "validation":
        ren = {
            "n_reference": "reference_events_count",
            "n_detected": "detected_events_count",
            "n_matched": "matched_events_count",
            "false_events": "false_events_count",
            "false_per_100_cycles": "false_events_per_100_cycles",
            "detection_rate": "detection_rate_percent",
        }
        k = columns.index("detection_rate") if "detection_rate" in columns else None
        out_rows = [
            [(100.0 * v if j == k and isinstance(v, float) else v) for j, v in enumerate(r)] for r in rows
        ]
        return [
            (
                name,
                "Agreement of the detected events with the push-button",
                [ren.get(c, c) for c in columns],
                out_rows,
            )
        ]
    if kind == "dtw_compare" and name == "features":
        return [(name, _features_title(summary), *_features(columns, rows, summary))]
    if kind == "dtw_compare" and name == "cycles":
        cols = [{"outlier": "outlier_why", "excluded": "left_out"}.get(c, c) for c in columns]
        return [(name, "Cycles (from 1); outliers marked with why", cols, rows)]
    if kind == "dtw_compare" and name == "amplitude_timing":
        cols = [c.replace("_rad", "_deg") for c in columns]
        return [(name, title, cols, rows)]
    if (kind, name) in OUTLIER_COLUMNS and "outlier_why" not in columns:
        return [
            (
                name,
                _with_outlier_words(title),
                [*columns, "outlier_why"],
                mark_outliers(columns, rows, OUTLIER_COLUMNS[(kind, name)]),
            )
        ]
    return [(name, title, columns, rows)]


def _features_title(summary: dict[str, Any]) -> str:
    return (
        "Key features against the baseline; effect = change / SD of one baseline cycle; z = change / SE of "
        "the session mean; p from the session test"
    )


def _features(
    columns: list[str], rows: list[list[Any]], summary: dict[str, Any]
) -> tuple[list[str], list[list]]:
    """Feature rows in the coach's words, each with its unit; the peak's timing in % of the cycle."""
    unit = summary.get("unit") or ""
    angle_unit = "°" if unit in ("rad", "deg") else unit
    per = {
        "peak": angle_unit,
        "range_of_motion": angle_unit,
        "peak_timing": "% of cycle",
        "cycle_time": "s",
        "dtw_distance": "",
    }
    cols = [
        "recording",
        "feature",
        "unit",
        "session_mean",
        "baseline_mean",
        "baseline_sd",
        "change",
        "effect_sd",
        "z",
        "p",
        "verdict",
        "test",
    ]
    out = []
    for r in rows:
        rec, feature, *numbers = r
        scale = 100.0 if feature == "peak_timing" else 1.0
        vals = [(v * scale if isinstance(v, float) and j < 4 else v) for j, v in enumerate(numbers)]
        out.append(
            [rec, FEATURE_WORDS.get(feature, str(feature).replace("_", " ")), per.get(feature, ""), *vals]
        )
    return cols, out


def evolution_csv(points: list[dict[str, Any]], unit: str) -> tuple[list[str], list[list[Any]]]:
    """The evolution CSV in degrees (the screen's unit) with units in the headers."""
    k = 180.0 / math.pi if unit == "rad" else 1.0
    u = "deg" if unit in ("rad", "deg") else (unit or "")
    suffix = {
        "peak": f"_{u}" if u else "",
        "range_of_motion": f"_{u}" if u else "",
        "peak_timing": "_percent",
        "cycle_time": "_s",
    }
    scale = {"peak": k, "range_of_motion": k, "peak_timing": 100.0, "cycle_time": 1.0}
    names = sorted({f for p in points for f in p["features"]})
    columns = ["session_id", "date", "dtw_distance", "dtw_distance_z"]
    columns += [f"{n}{suffix.get(n, '')}" for n in names] + [f"{n}_z" for n in names]

    def scaled(n: str, v: Any) -> Any:
        return v * scale.get(n, 1.0) if isinstance(v, (int, float)) and v is not None else v

    rows = [
        [p["session_id"], p["date"], p["distance"], p["distance_z"]]
        + [scaled(n, p["features"].get(n)) for n in names]
        + [p["feature_z"].get(n) for n in names]
        for p in points
    ]
    return columns, rows
