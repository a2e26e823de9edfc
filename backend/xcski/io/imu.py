"""IMU CSV reader: YEI 3-Space exports (thesis §5.4) and a generic layout.

Columns are recognised by name: an optional time column (``time``, ``t``, ``timestamp``, ``millis``),
then accelerometer (``acc``/``accel``/``accelerometer``), gyroscope (``gyr``/``gyro``/``gyroscope``)
and magnetometer (``mag``/``compass``/``magnetometer``) axes x, y, z, optionally prefixed with a
sensor name (``left/acc_x``) or given as two header rows (sensor row, axis row, as gaitmap writes).
Units come from the header (``acc_x [g]``, ``gyr_x (deg/s)``, a ``# acc_unit: g`` line) or from
parameters; a unit that is neither declared nor passed is an error, never a guess. YEI's *Corrected*
components carry the vendor's documented units (gyro rad/s, accelerometer g, compass gauss).
Non-monotonic or duplicated timestamps raise :class:`TimestampError` unless ``repair_timestamps=True``.
"""

from __future__ import annotations

from collections.abc import Callable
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
from xcski.io.errors import DataError, ReadError, TimestampError, UnitError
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
}
_SHORT = {"a": "acc", "g": "gyr", "w": "gyr", "m": "mag"}  # only glued to an axis: ax, gy, mz
_TIME_WORDS = {"time", "t", "timestamp", "millis", "micros", "ts"}
_YEI_DEFAULT = {"acc": "g", "gyr": "rad/s", "mag": "gauss"}  # YEI 3-Space manual, corrected components
_TABLES = {"acc": units_.ACC_UNITS, "gyr": units_.GYRO_UNITS, "mag": units_.MAG_UNITS}


_FORCE_UNITS = {"n": 1.0, "kn": 1000.0}


def _classify(cell: str) -> tuple[str, str, str, str | None, bool] | None:
    """Header cell → (type, axis, sensor prefix, unit, yei_corrected) or None; type 'time' for time."""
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
            elif "micros" in toks:
                unit = "us"
        return ("time", "", "", unit, False)
    axis = toks[-1] if toks[-1] in ("x", "y", "z") else None
    body = toks[:-1]
    if axis is None:
        # "accx", "gyrox": type and axis glued together
        last = toks[-1]
        if last[-1:] in ("x", "y", "z") and (last[:-1] in _TYPE_WORDS or last[:-1] in _SHORT):
            axis, body = last[-1], [*toks[:-1], _SHORT.get(last[:-1], last[:-1])]
        else:
            return None
    kinds = [i for i, t in enumerate(body) if t in _TYPE_WORDS]
    if not kinds:
        return None
    k = kinds[-1]
    kind = _TYPE_WORDS[body[k]]
    yei = "corrected" in body
    prefix_tokens = [
        t for t in body[:k] if t not in ("corrected", "raw", "normalized", "calibrated", "sensor")
    ]
    if body[:k] and body[:k][-1] == "sensor" and prefix_tokens:
        prefix_tokens = [*prefix_tokens, "sensor"]
    return (kind, axis, "_".join(prefix_tokens), unit, yei)


def _names_from_rows(rows: list[list[str]]) -> list[str]:
    """Merge a sensor row above an axis row (gaitmap layout) into ``sensor/axis`` names."""
    if len(rows) >= 2:
        top, bottom = rows[-2], rows[-1]
        if len(set(top[1:])) > 1 or (top[1:] and top[1] != bottom[1]):
            return [f"{a}/{b}" if j > 0 else b for j, (a, b) in enumerate(zip(top, bottom, strict=True))]
    return rows[-1]


def _declared_unit(meta: dict[str, str], kind: str) -> str | None:
    words = {
        "acc": ("acc", "accel", "accelerometer"),
        "gyr": ("gyr", "gyro", "gyroscope"),
        "mag": ("mag", "compass"),
    }
    words["time"] = ("time", "timestamp")
    for key, value in meta.items():
        toks = units_.tokens(key)
        if ("unit" in toks or "units" in toks) and any(w in toks for w in words[kind]):
            return value
    return None


def read_imu_csv(
    path: str | Path,
    *,
    acc_unit: str | None = None,
    gyro_unit: str | None = None,
    mag_unit: str | None = None,
    time_unit: str | None = None,
    rate: float | None = None,
    repair_timestamps: bool = False,
    max_bytes: int | None = None,
    progress: Callable[[float, str], None] | None = None,
) -> IMURecording:
    """Read an IMU CSV into m/s², rad/s and T; time in s (as recorded, converted to seconds)."""
    path = Path(path)
    check_size(path, DEFAULT_MAX_BYTES if max_bytes is None else max_bytes)
    layout = sniff(path)
    if not layout.name_rows:
        raise DataError(
            path, "no header row naming the columns (acc_x, gyr_x, ...)", f"line {layout.first_data_line}"
        )
    names = _names_from_rows(layout.name_rows)
    params = {"acc": acc_unit, "gyr": gyro_unit, "mag": mag_unit}
    header_line = layout.first_data_line - 1
    time_col: int | None = None
    t_unit: str | None = None
    cols: list[tuple[int, str, str, str]] = []  # (column, sensor, kind, axis)
    kind_units: dict[tuple[str, str], str] = {}
    ignored: list[str] = []
    yei = False
    force_col: int | None = None
    force_unit: str | None = None
    for j, cell in enumerate(names):
        c = _classify(cell)
        if c is None:
            name, unit = units_.split_name_unit(cell)
            if force_col is None and "force" in units_.tokens(name):
                # An axial pole-force channel logged with the IMU (thesis ch. 5): kept, in newtons.
                force_col, force_unit = j, unit
                continue
            ignored.append(cell)
            continue
        kind, axis, sensor, unit, is_yei = c
        if kind == "time":
            if time_col is None:
                time_col, t_unit = j, unit
            continue
        yei = yei or is_yei
        cols.append((j, sensor, kind, axis))
        key = (sensor, kind)
        if unit is not None:
            if key in kind_units and units_.norm_unit(kind_units[key]) != units_.norm_unit(unit):
                raise UnitError(
                    path,
                    f"column {cell!r} unit {unit!r} differs from {kind_units[key]!r}",
                    f"line {header_line}",
                )
            kind_units[key] = unit
    if not cols:
        raise DataError(
            path, "no accelerometer/gyroscope columns recognised in the header", f"line {header_line}"
        )
    sensors = list(dict.fromkeys(s for _, s, _, _ in cols))
    have = {
        (s, k): sorted(a for _, s2, k2, a in cols if s2 == s and k2 == k)
        for s in sensors
        for k in ("acc", "gyr", "mag")
    }
    for s in sensors:
        for k in ("acc", "gyr"):
            if have[(s, k)] != ["x", "y", "z"]:
                label = f"{s + '/' if s else ''}{k}"
                raise DataError(
                    path, f"{label} needs x, y and z columns, found {have[(s, k)]}", f"line {header_line}"
                )
    unit_source: dict[str, str] = {}
    factors: dict[tuple[str, str], float] = {}
    for s in sensors:
        for k in ("acc", "gyr", "mag"):
            if not have[(s, k)]:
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
            if unit is None and yei:
                unit, source = _YEI_DEFAULT[k], "YEI 3-Space corrected-component convention"
            if unit is None:
                opt = {"acc": "acc_unit", "gyr": "gyro_unit", "mag": "mag_unit"}[k]
                raise UnitError(
                    path,
                    f"{k} unit not declared in the header; pass {opt}= (e.g. {opt}='m/s^2' or 'g')"
                    if k == "acc"
                    else f"{k} unit not declared in the header; pass {opt}= (e.g. {opt}='deg/s' or 'rad/s')"
                    if k == "gyr"
                    else f"{k} unit not declared in the header; pass {opt}= (e.g. 'uT' or 'gauss')",
                    f"line {header_line}",
                )
            factors[(s, k)] = units_.factor(path, _TABLES[k], unit, k, f"line {header_line}")
            unit_source[f"{s + '/' if s else ''}{k}"] = f"{unit} ({source})"
    if progress:
        progress(0.05, "imu header parsed")
    raw = read_numeric(layout)
    if progress:
        progress(0.8, "imu values parsed")
    order = sorted(cols, key=lambda c: (sensors.index(c[1]), ("acc", "gyr", "mag").index(c[2]), c[3]))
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
    if ignored:
        meta["ignored_columns"] = ignored[:50]
    time, rate_out, info = _time_axis(path, layout, raw, time_col, t_unit, time_unit, rate, repair_timestamps)
    meta.update(info)
    if "kept_rows" in info:
        data = data[info.pop("kept_rows")]
        meta.pop("kept_rows", None)
    if progress:
        progress(1.0, "imu done")
    units = tuple(units_.SI_NAME[k] for _, _, k, _ in order) + (("N",) if force_col is not None else ())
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
