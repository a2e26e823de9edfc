"""IMU CSV reader: YEI 3-Space exports (thesis §5.4) and a generic layout.

Columns are recognised by name: an optional time column (``time``, ``t``, ``timestamp``, ``millis``),
then accelerometer (``acc``/``accel``/``accelerometer``), gyroscope (``gyr``/``gyro``/``gyroscope``)
and magnetometer (``mag``/``compass``/``magnetometer``) axes x, y, z, optionally prefixed with a
sensor name (``left/acc_x``) or given as two header rows (sensor row, axis row, as gaitmap writes).
Vendor names are recognised wherever the axis letter stands (Shimmer ``Accel_LN_X_CAL``, Xsens
``Acc_X`` / ``FreeAcc_E`` / ``Quat_W``, ``acc_x``), a units row under the header (Shimmer) is read as
units, and ``columns=`` maps columns by number when names are not recognised. Units come from the
header (``acc_x [g]``, ``gyr_x (deg/s)``, a ``# acc_unit: g`` line, a units row) or from parameters; a
unit that is neither declared nor passed is never silently assumed: every missing option is reported
at once (:class:`OptionsNeededError`), with a guess labelled as such where the data make one safe.
Accelerometer-only and orientation-only exports read as such (``meta["signals_missing"]``). YEI's *Corrected*
components carry the vendor's documented units (gyro rad/s, accelerometer g, compass gauss).
Non-monotonic or duplicated timestamps raise :class:`TimestampError` unless ``repair_timestamps=True``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from xcski.io import _units as units_
from xcski.io._text import (
    DEFAULT_MAX_BYTES,
    TextLayout,
    check_rate,
    check_size,
    rate_from_time,
    read_numeric,
    require_finite_channels,
    sniff,
    write_table,
)
from xcski.io.errors import DataError, OptionsNeededError, ReadError, TimestampError, UnitError
from xcski.io.recording import IMURecording

_TYPE_WORDS = {
    "acc": "acc",
    "accel": "acc",
    "accelerometer": "acc",
    "acceleration": "acc",
    "gyr": "gyr",
    "gyro": "gyr",
    "gyroscope": "gyr",
    "rate": "gyr",
    "mag": "mag",
    "compass": "mag",
    "magnetometer": "mag",
    "freeacc": "free_acc",  # Xsens: acceleration with gravity removed, in the local (E, N, U) frame
    "quat": "quat",
    "quaternion": "quat",
    "orientation": "quat",
}
_SHORT = {"a": "acc", "g": "gyr", "w": "gyr", "m": "mag", "q": "quat"}  # only glued to an axis: ax, gy, q0
_TIME_WORDS = {"time", "t", "timestamp", "millis", "micros", "ts", "epoch", "elapsed", "sampletimefine"}
# axis tokens per signal; Xsens writes free acceleration along E, N, U and quaternions as q0..q3
_AXES = {
    "quat": {"w": "w", "x": "x", "y": "y", "z": "z", "q0": "w", "q1": "x", "q2": "y", "q3": "z"},
    "free_acc": {"x": "x", "y": "y", "z": "z", "e": "x", "n": "y", "u": "z"},
}
_XYZ = {"x": "x", "y": "y", "z": "z"}
_KINDS = ("acc", "gyr", "mag", "free_acc", "quat")
_KIND_AXES = {"quat": ["w", "x", "y", "z"]}
_YEI_DEFAULT = {"acc": "g", "gyr": "rad/s", "mag": "gauss"}  # YEI 3-Space manual, corrected components
_TABLES = {
    "acc": units_.ACC_UNITS,
    "gyr": units_.GYRO_UNITS,
    "mag": units_.MAG_UNITS,
    "free_acc": units_.ACC_UNITS,
    "quat": {"1": 1.0, "": 1.0, "-": 1.0},
}
_OPTION = {"acc": "acc_unit", "gyr": "gyro_unit", "mag": "mag_unit", "free_acc": "acc_unit"}
_CHOICES = {
    "acc_unit": ["m/s^2", "g", "mg"],
    "gyro_unit": ["deg/s", "rad/s"],
    "mag_unit": ["uT", "gauss", "nT", "mG"],
    "time_unit": ["s", "ms", "us"],
}
_DROP = {
    "corrected",
    "raw",
    "normalized",
    "calibrated",
    "sensor",
    "cal",
    "uncal",
    "ln",
    "wr",
    "lsm303",
    "mpu9150",
}


_FORCE_UNITS = {"n": 1.0, "kn": 1000.0}


def _classify(cell: str) -> tuple[str, str, str, str | None, bool] | None:
    """Header cell → (type, axis, sensor prefix, unit, yei_corrected) or None; type 'time' for time.

    The type word (``acc``, ``Accel``, ``Gyro``, ``FreeAcc``, ``Quat``…) and the axis letter may stand
    anywhere in the name (``Shimmer_5E3B_Accel_LN_X_CAL``, ``acc_x``, ``FreeAcc_E``, ``Quat_q0``); the words
    before the type word name the sensor. A name with an axis but no type word (MetaWear's
    ``x-axis (g)``) takes its type from its unit.
    """
    name, unit = units_.split_name_unit(cell)
    toks = units_.tokens(name)
    if not toks:
        return None
    if any(t in _TIME_WORDS for t in toks) and not any(t in _TYPE_WORDS for t in toks):
        if unit is None:
            for t in toks[1:]:
                if t in units_.TIME_UNITS:
                    unit = t
            if "millis" in toks:
                unit = "ms"  # Arduino millis() / micros() are named for their unit
            elif "micros" in toks or "sampletimefine" in toks:
                unit = "us"  # Xsens SampleTimeFine counts microseconds
        return ("time", "", "", unit, False)
    # "accx", "gyrox", "q0": type and axis glued together in one token
    glued: list[str] = []
    for t in toks:
        if t[-1:] in ("x", "y", "z") and (t[:-1] in _TYPE_WORDS or t[:-1] in _SHORT):
            glued += [_SHORT.get(t[:-1], t[:-1]), t[-1]]
        elif len(t) == 2 and t[0] == "q" and t[1] in "0123" and "quat" not in toks:
            glued += ["quat", t]
        else:
            glued.append(t)
    toks = glued
    kinds = [i for i, t in enumerate(toks) if t in _TYPE_WORDS]
    if not kinds:
        axis_only = [t for t in toks if t in _XYZ]
        if len(axis_only) == 1 and unit is not None:
            key = units_.norm_unit(unit)
            for kind in ("acc", "gyr", "mag"):
                if key in _TABLES[kind]:
                    return (kind, axis_only[0], "", unit, False)
        return None
    k = kinds[0]
    kind = _TYPE_WORDS[toks[k]]
    if toks[k] in ("acc", "acceleration") and k > 0 and toks[k - 1] == "free":
        kind, k = "free_acc", k - 1
    axes = _AXES.get(kind, _XYZ)
    found = [axes[t] for t in toks[k + 1 :] if t in axes] or [axes[t] for t in toks[:k] if t in axes]
    if not found:
        return None
    yei = "corrected" in toks
    prefix_tokens = [t for t in toks[:k] if t not in _DROP and t not in axes]
    if toks[:k] and toks[:k][-1] == "sensor" and prefix_tokens:
        prefix_tokens = [*prefix_tokens, "sensor"]
    return (kind, found[0], "_".join(prefix_tokens), unit, yei)


def names_line(layout: TextLayout) -> int:
    """The line that names the columns (above a units row or a CAL row): the one every message cites."""
    name_rows, _ = _split_unit_rows(layout.name_rows)
    if name_rows and len(layout.name_lines) >= len(name_rows):
        return layout.name_lines[len(name_rows) - 1]
    return layout.first_data_line - 1


def _known_unit(cell: str) -> bool:
    key = units_.norm_unit(cell.strip().strip("[]()"))
    tables = (units_.ACC_UNITS, units_.GYRO_UNITS, units_.MAG_UNITS, units_.TIME_UNITS, _FORCE_UNITS)
    return any(key in t for t in tables) or key in units_.OTHER_UNITS


def _split_unit_rows(rows: list[list[str]]) -> tuple[list[list[str]], list[str] | None]:
    """Header rows → (name rows, units row or None). Shimmer Consensys writes a names row, a 'CAL' row
    and a units row ('ms', 'm/(s^2)', 'deg/s'); those rows must not be taken for column names."""
    units: list[str] | None = None
    rows = list(rows)
    while len(rows) >= 2:
        cells = [c.strip() for c in rows[-1] if c.strip()]
        if cells and all(c.upper() in ("CAL", "RAW", "UNCAL") for c in cells):
            rows.pop()
        elif cells and sum(_known_unit(c) for c in cells) >= max(1, len(cells) // 2) and units is None:
            units = rows.pop()
        else:
            break
    return rows, units


def _names_from_rows(rows: list[list[str]]) -> list[str]:
    """Merge a sensor row above an axis row (gaitmap layout) into ``sensor/axis`` names."""
    rows, _ = _split_unit_rows(rows)
    if len(rows) >= 2:
        top, bottom = rows[-2], rows[-1]
        if len(set(top[1:])) > 1 or (top[1:] and top[1] != bottom[1]):
            return [f"{a}/{b}" if j > 0 else b for j, (a, b) in enumerate(zip(top, bottom, strict=True))]
    return rows[-1]


def _declared_unit(meta: dict[str, str], kind: str) -> str | None:
    words = {
        "acc": ("acc", "accel", "accelerometer"),
        "free_acc": ("freeacc",),
        "gyr": ("gyr", "gyro", "gyroscope"),
        "mag": ("mag", "compass"),
        "quat": ("quat",),
    }
    words["time"] = ("time", "timestamp")
    for key, value in meta.items():
        toks = units_.tokens(key)
        if ("unit" in toks or "units" in toks) and any(w in toks for w in words[kind]):
            return value
    return None


_COLUMN_KEYS = {
    **{f"{k}_{a}": (k, a) for k in ("acc", "gyr", "mag", "free_acc") for a in "xyz"},
    **{f"gyro_{a}": ("gyr", a) for a in "xyz"},
    **{f"quat_{a}": ("quat", a) for a in "wxyz"},
}


def _guess(option: str, values: np.ndarray | None) -> tuple[str | None, str]:
    """A safe guess for a missing unit from the data, and why; (None, reason) when it is not safe."""
    if values is None or values.size == 0:
        return None, "no data to guess from"
    finite = values[np.isfinite(values).all(axis=1)] if values.ndim == 2 else values[np.isfinite(values)]
    if finite.size == 0:
        return None, "no finite values"
    if option == "acc_unit":
        # at rest an accelerometer reads gravity: the median |acc| is 9.81 in m/s², 1 in g, 981 in mg
        m = float(np.median(np.linalg.norm(finite, axis=1)))
        for unit, g in (("m/s^2", units_.G0), ("g", 1.0), ("mg", 1000.0)):
            if 0.7 * g < m < 1.4 * g:
                return unit, f"median |acc| = {m:.4g} ≈ gravity in {unit}"
        return None, f"median |acc| = {m:.4g} is gravity in no known unit"
    if option == "gyro_unit":
        # human segments turn at up to ~2000 deg/s ≈ 35 rad/s: a 99th percentile above 40 cannot be
        # rad/s; between 0.5 and 40, deg/s would mean a near-still sensor, so rad/s is the guess
        p99 = float(np.percentile(np.linalg.norm(finite, axis=1), 99))
        if p99 > 40.0:
            return "deg/s", f"99th percentile |gyro| = {p99:.4g}, too fast for rad/s"
        if p99 > 0.5:
            return (
                "rad/s",
                f"99th percentile |gyro| = {p99:.4g}: rad/s, or a sensor that barely turns in deg/s",
            )
        return None, f"99th percentile |gyro| = {p99:.4g}: too still to tell"
    if option == "mag_unit":
        m = float(np.median(np.linalg.norm(finite, axis=1)))  # the Earth's field is 25-65 µT
        for unit, f in (("uT", 1.0), ("gauss", 1e-2), ("mG", 10.0), ("nT", 1e3)):
            if 20 * f < m < 70 * f:
                return unit, f"median |mag| = {m:.4g} ≈ the Earth's field in {unit}"
        return None, f"median |mag| = {m:.4g} is the Earth's field in no known unit"
    if option == "time_unit":
        # the unit that puts the median step at a plausible IMU rate (10 Hz .. 5 kHz), if only one does
        step = float(np.median(np.diff(finite.ravel())))
        fits = [
            u for u in ("s", "ms", "us") if step > 0 and 10.0 <= 1.0 / (step * units_.TIME_UNITS[u]) <= 5000.0
        ]
        if len(fits) == 1:
            rate = 1.0 / (step * units_.TIME_UNITS[fits[0]])
            return fits[0], f"median time step {step:.6g} → {rate:.6g} Hz in {fits[0]}"
        return None, f"median time step {step:.6g} fits {fits or 'no unit'}"
    return None, "no column to guess from"


def read_imu_csv(
    path: str | Path,
    *,
    acc_unit: str | None = None,
    gyro_unit: str | None = None,
    mag_unit: str | None = None,
    time_unit: str | None = None,
    rate: float | None = None,
    columns: Mapping[str, int] | None = None,
    repair_timestamps: bool = False,
    max_bytes: int | None = None,
    progress: Callable[[float, str], None] | None = None,
) -> IMURecording:
    """Read an IMU CSV into m/s², rad/s and T; time in s (as recorded, converted to seconds).

    ``columns`` maps ``time``, ``acc_x`` … ``gyr_z`` (or ``gyro_x``), ``mag_*``, ``free_acc_*`` and
    ``quat_w`` … ``quat_z`` to 0-based column numbers, for files whose header names are not recognised;
    only the mapped columns are read. Every option the file needs but lacks is reported at once in an
    :class:`OptionsNeededError`, with a guess from the data where one is safe.
    """
    path = Path(path)
    check_size(path, DEFAULT_MAX_BYTES if max_bytes is None else max_bytes)
    layout = sniff(path)
    header_line = names_line(layout)
    name_rows, unit_row = _split_unit_rows(layout.name_rows)
    if not name_rows and columns is None:
        raise DataError(
            path,
            "no header row naming the columns (acc_x, gyr_x, ...); name them or pass columns=",
            f"line {layout.first_data_line}",
        )
    names = (
        _names_from_rows(layout.name_rows)
        if name_rows
        else [f"column {j + 1}" for j in range(layout.n_fields)]
    )
    row_units = [u.strip().strip("[]()") or None for u in unit_row] if unit_row else [None] * len(names)
    params = {"acc": acc_unit, "gyr": gyro_unit, "mag": mag_unit, "free_acc": acc_unit, "quat": None}
    time_col: int | None = None
    t_unit: str | None = None
    cols: list[tuple[int, str, str, str]] = []  # (column, sensor, kind, axis)
    kind_units: dict[tuple[str, str], str] = {}
    ignored: list[str] = []
    yei = False
    force_col: int | None = None
    force_unit: str | None = None
    if columns is not None:
        classified: list[tuple[str, str, str, str | None, bool] | None] = [None] * len(names)
        for key, j in columns.items():
            if not 0 <= j < layout.n_fields:
                raise ReadError(
                    path, f"column {j!r} for {key} is outside 0..{layout.n_fields - 1}", "option columns"
                )
            if key == "time":
                classified[j] = ("time", "", "", units_.split_name_unit(names[j])[1], False)
            elif key in _COLUMN_KEYS:
                kind, axis = _COLUMN_KEYS[key]
                classified[j] = (kind, axis, "", units_.split_name_unit(names[j])[1], False)
            else:
                raise ReadError(
                    path,
                    f"columns names unknown signal {key!r}; use time, acc_x..z, gyr_x..z, mag_x..z, "
                    "free_acc_x..z, quat_w..z",
                    "option columns",
                )
    else:
        classified = [_classify(cell) for cell in names]
    seen: set[tuple[str, str, str]] = set()
    for j, cell in enumerate(names):
        c = classified[j]
        if layout.text_columns.get(j) == "iso_time" and (c is None or c[0] == "time"):
            if time_col is None:  # ISO 8601 text: already seconds since the epoch
                time_col, t_unit = j, "s"
            else:
                ignored.append(cell)
            continue
        if layout.text_columns.get(j) == "text":
            ignored.append(cell)
            continue
        if c is None:
            name, unit = units_.split_name_unit(cell)
            if force_col is None and "force" in units_.tokens(name) and columns is None:
                # An axial pole-force channel logged with the IMU (thesis ch. 5): kept, in newtons.
                force_col, force_unit = j, unit or row_units[j]
                continue
            if columns is None:
                ignored.append(cell)
            continue
        kind, axis, sensor, unit, is_yei = c
        unit = unit or row_units[j]
        if kind == "time":
            if time_col is None:
                time_col, t_unit = j, unit
            continue
        if (sensor, kind, axis) in seen:  # Shimmer's wide-range accelerometer after the low-noise one
            ignored.append(cell)
            continue
        seen.add((sensor, kind, axis))
        yei = yei or is_yei
        cols.append((j, sensor, kind, axis))
        sensor_kind = (sensor, kind)
        if unit is not None:
            if sensor_kind in kind_units and units_.norm_unit(kind_units[sensor_kind]) != units_.norm_unit(
                unit
            ):
                raise UnitError(
                    path,
                    f"column {cell!r} unit {unit!r} differs from {kind_units[sensor_kind]!r}",
                    f"line {header_line}",
                )
            kind_units[sensor_kind] = unit
    if not cols:
        raise DataError(
            path,
            "no accelerometer, gyroscope or orientation columns recognised in the header "
            f"({', '.join(names[:8])}); pass columns={{'acc_x': 1, ...}}",
            f"line {header_line}",
        )
    sensors = list(dict.fromkeys(s for _, s, _, _ in cols))
    have = {
        (s, k): sorted(a for _, s2, k2, a in cols if s2 == s and k2 == k) for s in sensors for k in _KINDS
    }
    for s in sensors:
        for k in _KINDS:
            want = _KIND_AXES.get(k, ["x", "y", "z"])
            if have[(s, k)] and have[(s, k)] != sorted(want):
                label = f"{s + '/' if s else ''}{k}"
                raise DataError(
                    path,
                    f"{label} needs {', '.join(want[:-1])} and {want[-1]} columns, found {have[(s, k)]}",
                    f"line {header_line}",
                )
        if not (have[(s, "acc")] or have[(s, "free_acc")] or have[(s, "quat")]):
            raise DataError(
                path,
                f"sensor {s or '(unnamed)'} has no accelerometer or orientation columns",
                f"line {header_line}",
            )
    unit_source: dict[str, str] = {}
    factors: dict[tuple[str, str], float] = {}
    needed: dict[str, dict[str, Any]] = {}
    for s in sensors:
        for k in _KINDS:
            if not have[(s, k)]:
                continue
            if k == "quat":
                factors[(s, k)] = 1.0
                continue
            from_header = kind_units.get((s, k)) or _declared_unit(layout.header_meta, k)
            from_param = params[k]
            if from_header and from_param and units_.norm_unit(from_header) != units_.norm_unit(from_param):
                raise UnitError(
                    path,
                    f"{k} unit {from_param!r} passed, but the header declares {from_header!r}",
                    f"line {header_line}",
                )
            unit = from_header or from_param
            source = "header" if from_header else "parameter"
            if unit is None and yei and k in _YEI_DEFAULT:
                unit, source = _YEI_DEFAULT[k], "YEI 3-Space corrected-component convention"
            if unit is None:
                opt = _OPTION[k]
                needed.setdefault(
                    opt,
                    {
                        "option": opt,
                        "why": f"{k} unit not declared in the header",
                        "choices": _CHOICES[opt],
                        "kind": k,
                    },
                )
                continue
            factors[(s, k)] = units_.factor(path, _TABLES[k], unit, k, f"line {header_line}")
            unit_source[f"{s + '/' if s else ''}{k}"] = f"{unit} ({source})"
    if time_col is None and rate is None:
        needed["rate"] = {"option": "rate", "why": "no time column", "choices": [], "kind": "rate"}
    if time_col is not None and t_unit is None and time_unit is None:
        needed["time_unit"] = {
            "option": "time_unit",
            "why": f"time column {names[time_col]!r} has no unit",
            "choices": _CHOICES["time_unit"],
            "kind": "time",
        }
    if progress:
        progress(0.05, "imu header parsed")
    try:
        raw = read_numeric(layout)
    except ReadError:
        if needed:
            _raise_needed(path, needed, None, cols, time_col, header_line)
        raise
    if needed:
        _raise_needed(path, needed, raw, cols, time_col, header_line)
    if progress:
        progress(0.8, "imu values parsed")
    order = sorted(cols, key=lambda c: (sensors.index(c[1]), _KINDS.index(c[2]), _axis_rank(c[2], c[3])))
    channels = tuple(f"{s + '/' if s else ''}{k}_{a}" for _, s, k, a in order)
    data = raw[:, [c[0] for c in order]]
    with np.errstate(over="ignore"):  # overflow → inf, reported below with its line
        data *= np.array([factors[(s, k)] for _, s, k, _ in order])[None, :]
    if force_col is not None:
        if force_unit is None:
            raise UnitError(
                path, f"column {names[force_col]!r}: write its unit, e.g. 'force [N]'", f"line {header_line}"
            )
        scale = _FORCE_UNITS.get(units_.norm_unit(force_unit))
        if scale is None:
            raise UnitError(
                path,
                f"column {names[force_col]!r}: force unit {force_unit!r} is not N or kN",
                f"line {header_line}",
            )
        channels = (*channels, "force")
        data = np.column_stack([data, raw[:, force_col] * scale])
    require_finite_channels(path, data, list(channels), layout.first_data_line)
    meta: dict[str, Any] = {"layout": "yei" if yei else "generic", "units_declared": unit_source}
    present = sorted({k for _, _, k, _ in cols}, key=_KINDS.index)
    meta["signals"] = present
    missing = [k for k in ("acc", "gyr") if k not in present]
    if missing:
        meta["signals_missing"] = missing  # e.g. an orientation export without raw gyro
    if "free_acc" in present and any(
        names[j].lower().rstrip()[-1:] in "enu" for j, _, k, _ in cols if k == "free_acc"
    ):
        meta["free_acc_frame"] = "local E, N, U as x, y, z"
    if ignored:
        meta["ignored_columns"] = ignored[:50]
    if layout.text_columns:
        meta["text_columns"] = {names[j]: kind for j, kind in layout.text_columns.items()}
    time, rate_out, info = _time_axis(path, layout, raw, time_col, t_unit, time_unit, rate, repair_timestamps)
    meta.update(info)
    if "kept_rows" in info:
        data = data[info.pop("kept_rows")]
        meta.pop("kept_rows", None)
    if progress:
        progress(1.0, "imu done")
    units = tuple(_SI[k] for _, _, k, _ in order) + (("N",) if force_col is not None else ())
    return IMURecording(
        kind="imu_csv",
        rate=rate_out,
        time=time,
        channels=channels,
        units=units,
        data=data,
        meta=meta,
        source=str(path),
        sensors=tuple(sensors),
    )


_SI = {**units_.SI_NAME, "free_acc": "m/s^2", "quat": "1"}


def _axis_rank(kind: str, axis: str) -> int:
    return _KIND_AXES.get(kind, ["x", "y", "z"]).index(axis)


def _raise_needed(
    path: Path,
    needed: dict[str, dict[str, Any]],
    raw: np.ndarray | None,
    cols: list[tuple[int, str, str, str]],
    time_col: int | None,
    header_line: int,
) -> None:
    """Every missing option in one error, each with a guess from the data where one is safe."""
    first_sensor = cols[0][1]
    options = []
    for item in needed.values():
        kind = item.pop("kind")
        values: np.ndarray | None = None
        if raw is not None and kind in ("acc", "gyr", "mag", "free_acc"):
            idx = [j for j, s, k, _ in sorted(cols, key=lambda c: c[3]) if k == kind and s == first_sensor]
            values = raw[:, idx] if len(idx) == 3 else None
        elif raw is not None and kind == "time" and time_col is not None:
            values = raw[:, time_col]
        guess, reason = (
            _guess(item["option"], values) if kind != "rate" else (None, "nothing in the file gives it")
        )
        options.append({**item, "guess": guess, "guess_basis": f"guess: {reason}" if guess else reason})
    parts = [
        f"{o['option']}= ({o['why']}"
        + (f"; guess {o['guess']!r} from {o['guess_basis'][7:]}" if o["guess"] else "")
        + ")"
        for o in options
    ]
    raise OptionsNeededError(
        path, "the file needs these options: " + "; ".join(parts), f"line {header_line}", options
    )


def _time_axis(
    path: Path,
    layout: TextLayout,
    raw: np.ndarray,
    time_col: int | None,
    header_unit: str | None,
    time_unit: str | None,
    rate: float | None,
    repair: bool,
) -> tuple[np.ndarray, float, dict[str, Any]]:
    """Time in s and rate; timestamps checked for monotonicity (shared by IMU and button logs)."""
    info: dict[str, Any] = {}
    n = raw.shape[0]
    if rate is not None:
        try:
            rate = float(rate)
        except (TypeError, ValueError):
            raise ReadError(path, f"rate option {rate!r} is not a number", "option rate") from None
        rate = check_rate(path, rate, "option rate")
    if time_col is None:
        if rate is None:
            raise DataError(path, "no time column; pass rate= (Hz)", f"line {layout.first_data_line - 1}")
        return np.arange(n) / rate, rate, {"time_source": "rate parameter"}
    unit = header_unit or time_unit
    if header_unit and time_unit and units_.norm_unit(header_unit) != units_.norm_unit(time_unit):
        raise UnitError(path, f"time unit {time_unit!r} passed, header says {header_unit!r}", "time column")
    if unit is None:
        raise UnitError(
            path, "time column has no unit; name it time_s / time [ms] or pass time_unit=", "time column"
        )
    t = raw[:, time_col] * units_.factor(path, units_.TIME_UNITS, unit, "time", "time column")
    if not np.isfinite(t).all():
        k = int(np.flatnonzero(~np.isfinite(t))[0])
        raise DataError(path, "missing or non-finite timestamp", f"line {layout.first_data_line + k}")
    dt = np.diff(t)
    bad = dt <= 0
    if bad.any():
        k = int(np.flatnonzero(bad)[0]) + 1
        n_dup = int((dt == 0).sum())
        n_back = int((dt < 0).sum())
        if not repair:
            raise TimestampError(
                path,
                f"timestamps not strictly increasing: {n_dup} duplicated, {n_back} going back; "
                "pass repair_timestamps=True to sort them and drop duplicates",
                f"line {layout.first_data_line + k}",
            )
        order = np.argsort(t, kind="stable")
        ts = t[order]
        keep = np.concatenate([[True], np.diff(ts) > 0])
        info["kept_rows"] = order[keep]
        info["timestamp_repair"] = {"duplicates_dropped": int((~keep).sum()), "backward_steps_sorted": n_back}
        t = ts[keep]
    est = rate_from_time(path, t, "time column")
    if rate is not None and abs(est - rate) > 0.02 * rate:
        raise DataError(
            path, f"rate={rate:g} Hz passed, but the time column gives {est:.6g} Hz", "time column"
        )
    info["time_source"] = f"time column ({unit})"
    if t.size > 1:
        info["max_gap_s"] = float(np.max(np.diff(t)))
    return t, rate if rate is not None else est, info


def write_imu_csv(
    path: str | Path,
    time: np.ndarray,
    acc: np.ndarray,
    gyro: np.ndarray,
    mag: np.ndarray | None = None,
    *,
    acc_unit: str = "m/s^2",
    gyro_unit: str = "rad/s",
    mag_unit: str = "uT",
    time_unit: str = "s",
) -> None:
    """Write the generic IMU layout. Inputs are SI (s, m/s², rad/s, T); the file uses the given units."""
    acc = np.asarray(acc, dtype=np.float64)
    gyro = np.asarray(gyro, dtype=np.float64)
    if acc.shape != gyro.shape or acc.ndim != 2 or acc.shape[1] != 3 or len(time) != acc.shape[0]:
        raise ValueError("write_imu_csv: time (n,), acc (n,3) and gyro (n,3) must agree")
    cols = [np.asarray(time, dtype=np.float64) / units_.TIME_UNITS[units_.norm_unit(time_unit)]]
    names = [f"time [{time_unit}]"]
    fa = units_.ACC_UNITS[units_.norm_unit(acc_unit)]
    fg = units_.GYRO_UNITS[units_.norm_unit(gyro_unit)]
    cols += [acc[:, i] / fa for i in range(3)] + [gyro[:, i] / fg for i in range(3)]
    names += [f"acc_{a} [{acc_unit}]" for a in "xyz"] + [f"gyr_{a} [{gyro_unit}]" for a in "xyz"]
    if mag is not None:
        mag = np.asarray(mag, dtype=np.float64)
        fm = units_.MAG_UNITS[units_.norm_unit(mag_unit)]
        cols += [mag[:, i] / fm for i in range(3)]
        names += [f"mag_{a} [{mag_unit}]" for a in "xyz"]
    write_table(Path(path), [",".join(names)], np.column_stack(cols), delimiter=",")


def looks_like_imu(layout: TextLayout) -> bool:
    if not layout.name_rows:
        return False
    names = _names_from_rows(layout.name_rows)
    kinds = {c[0] for c in (_classify(n) for n in names) if c is not None}
    return bool({"acc", "gyr"} & kinds)
