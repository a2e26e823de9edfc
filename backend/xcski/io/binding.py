"""Ski-binding force plates (thesis §2.5): LabVIEW / Excel text exports, per ski a 3-axis force.

The thesis rig (two force-plate pairs under the bindings, an eight-channel amplifier, NI 9205 A/D at
1 kHz, LabVIEW 8.5) gives, per ski, the force in the binding frame: x along the ski (propulsive),
y lateral, z normal to the ski. Files are tab, semicolon or comma delimited, may start with header
lines (LabVIEW's ``Delta_X``, ``Sample rate (Hz): 1000`` …), may use a decimal comma (Excel in a
Finnish locale), and have either a time column or a rate (header or parameter). Calibration turns raw
amplifier output into newtons per channel, ``F = gain · (raw − offset)``, from a mapping (an inline
JSON object, or a JSON/YAML file read by :func:`read_calibration` or sent as the upload's
``calibration`` part). Column conventions: ``docs/formats.md``.
"""

from __future__ import annotations

import json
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
from xcski.io.errors import DataError, ReadError, UnitError
from xcski.io.recording import BindingForceRecording

CHANNELS: tuple[str, ...] = ("left_fx", "left_fy", "left_fz", "right_fx", "right_fy", "right_fz")
_SIDES = {"left": "left", "l": "left", "vasen": "left", "right": "right", "r": "right", "oikea": "right"}
_RATE_KEYS = (
    "rate",
    "sample rate",
    "sampling rate",
    "sample_rate",
    "sampling_rate",
    "fs",
    "frequency",
    "samplerate",
)
_DT_KEYS = ("delta_x", "dt", "delta t", "sample interval", "sampling interval")
MAX_CALIBRATION_BYTES = 1 << 16


def _channel_name(cell: str) -> tuple[str | None, str | None]:
    """``"Left Fz [N]"``, ``"L_Fz"``, ``"fz_right"`` → (``"left_fz"``, unit); time → (``"time"``, unit)."""
    name, unit = units_.split_name_unit(cell)
    toks = units_.tokens(name)
    if not toks:
        return None, unit
    if toks[0] in ("time", "t", "timestamp") and len(toks) <= 2:
        if unit is None and len(toks) == 2 and toks[1] in units_.TIME_UNITS:
            unit = toks[1]
        return "time", unit
    side = next((_SIDES[t] for t in toks if t in _SIDES), None)
    axis = None
    for t in toks:
        if t in ("fx", "fy", "fz"):
            axis = t[1]
        elif t in ("x", "y", "z") and ("f" in toks or "force" in toks):
            axis = t
    if side is None:
        for t in toks:  # glued forms: "lfz", "rfx", "fzl"
            if len(t) == 3 and t[0] in "lr" and t[1:] in ("fx", "fy", "fz"):
                side, axis = _SIDES[t[0]], t[2]
            elif len(t) == 3 and t[2] in "lr" and t[:2] in ("fx", "fy", "fz"):
                side, axis = _SIDES[t[2]], t[1]
    if side and axis:
        return f"{side}_f{axis}", unit
    return None, unit


def parse_calibration_text(text: str, source: str, suffix: str = "") -> Any:
    """A calibration document (JSON, or YAML unless ``suffix`` is ``.json``) → its raw mapping.

    ``source`` names the document in errors (the uploaded part's filename, or a local path). The
    document's own text is never quoted back: a parse error says where it broke, not what it read.
    """
    if len(text.encode("utf-8")) > MAX_CALIBRATION_BYTES:
        raise ReadError(Path(source), f"calibration larger than {MAX_CALIBRATION_BYTES} bytes")
    try:
        if suffix.lower() == ".json" or text.lstrip().startswith("{"):
            return json.loads(text)
        import yaml  # type: ignore[import-untyped]  # only for YAML calibrations (a rare, slow import); no stubs installed

        return yaml.safe_load(text)  # safe_load: no object construction from tags
    except json.JSONDecodeError as exc:
        raise ReadError(
            Path(source), "calibration is not valid JSON", f"line {exc.lineno}, column {exc.colno}"
        ) from None
    except Exception as exc:  # noqa: BLE001 - yaml's errors have several types
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}" if mark is not None else "calibration"
        raise ReadError(Path(source), "calibration is not valid JSON/YAML", where) from None


def read_calibration(path: str | Path) -> Any:
    """A local calibration file (JSON/YAML) → the mapping that ``calibration=`` takes.

    For the Python API and command-line tools on the user's own machine. Readers themselves never
    open a path given as an option: upload options come from the network, and a path there would let
    a client make the server read its own files (issue #16).
    """
    cal_path = Path(path)
    try:
        if cal_path.stat().st_size > MAX_CALIBRATION_BYTES:
            raise ReadError(cal_path, f"calibration file larger than {MAX_CALIBRATION_BYTES} bytes")
        text = cal_path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ReadError(cal_path, f"cannot read calibration file: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise ReadError(cal_path, "calibration file is not UTF-8 text") from None
    return parse_calibration_text(text, str(cal_path), cal_path.suffix)


def _quoted(name: object) -> str:
    """A channel name from the calibration, shortened: errors name it without echoing a document."""
    text = repr(str(name))
    return text if len(text) <= 40 else text[:37] + "…'"


def load_calibration(path: Path, calibration: Mapping[str, Any] | None) -> dict[str, tuple[float, float]]:
    """Per-channel (gain, offset) from a mapping ``{channel: {gain:, offset:}}`` (or ``{channels: …}``).

    Schema: keys are channel names of :data:`CHANNELS`; values are objects with optional numeric
    ``gain`` (default 1, finite, non-zero) and ``offset`` (default 0, finite) and nothing else.
    """
    if calibration is None:
        return {}
    where = "option calibration"
    raw: Any = calibration
    if isinstance(raw, str | Path):
        raise ReadError(
            path,
            "calibration must be an object {channel: {gain, offset}}, not a file name; "
            "send the calibration file itself (read_calibration(), or the upload's 'calibration' part)",
            where,
        )
    if isinstance(raw, Mapping) and "channels" in raw and isinstance(raw["channels"], Mapping):
        raw = raw["channels"]
    if not isinstance(raw, Mapping):
        raise ReadError(path, "calibration must map channel names to {gain, offset}", where)
    if len(raw) > len(CHANNELS):
        raise ReadError(
            path, f"calibration has {len(raw)} entries; channels are {', '.join(CHANNELS)}", where
        )
    out: dict[str, tuple[float, float]] = {}
    for name, spec in raw.items():
        if name not in CHANNELS:
            raise ReadError(
                path,
                f"calibration names unknown channel {_quoted(name)}; channels are {', '.join(CHANNELS)}",
                where,
            )
        if not isinstance(spec, Mapping):
            raise ReadError(path, f"calibration for {name} must be {{gain, offset}}", where)
        extra = set(spec) - {"gain", "offset"}
        if extra:
            raise ReadError(path, f"calibration for {name} takes only gain and offset", where)
        try:
            gain = float(spec.get("gain", 1.0))
            offset = float(spec.get("offset", 0.0))
        except (TypeError, ValueError):
            raise ReadError(path, f"calibration gain/offset for {name} is not a number", where) from None
        if isinstance(spec.get("gain"), bool) or isinstance(spec.get("offset"), bool):
            raise ReadError(path, f"calibration gain/offset for {name} is not a number", where)
        if not (np.isfinite(gain) and np.isfinite(offset)) or gain == 0:
            raise ReadError(path, f"calibration for {name}: gain must be finite and non-zero", where)
        out[str(name)] = (gain, offset)
    return out


def _header_rate(layout: TextLayout) -> float | None:
    for key, value in layout.header_meta.items():
        k = key.replace("(hz)", "").replace("[hz]", "").strip()
        try:
            number = float(value.replace(",", ".").split()[0]) if value else None
        except (ValueError, IndexError):
            continue
        if number is None:
            continue
        if k in _RATE_KEYS:
            return number
        if k in _DT_KEYS and number > 0:
            return 1.0 / number
    return None


def read_binding_force(
    path: str | Path,
    *,
    rate: float | None = None,
    unit: str | None = None,
    calibration: Mapping[str, Any] | None = None,
    columns: Mapping[str, int] | None = None,
    time_unit: str | None = None,
    max_bytes: int | None = None,
    progress: Callable[[float, str], None] | None = None,
) -> BindingForceRecording:
    """Read binding forces into newtons (channels ``left_fx … right_fz``).

    ``columns`` maps channel names (and optionally ``"time"``) to 0-based column indices for files
    without a header row. ``unit`` declares the force unit when the header does not (``"N"``; raw
    units such as ``"V"`` need ``calibration``).
    """
    path = Path(path)
    check_size(path, DEFAULT_MAX_BYTES if max_bytes is None else max_bytes)
    layout = sniff(path)
    header_line = max(layout.first_data_line - 1, 1)
    mapping: dict[str, int] = {}
    units: dict[str, str | None] = {}
    if columns is not None:
        for name, idx in columns.items():
            if name not in (*CHANNELS, "time"):
                raise ReadError(path, f"columns names unknown channel {name!r}", "option columns")
            if not isinstance(idx, int) or not 0 <= idx < layout.n_fields:
                raise ReadError(
                    path, f"column {idx!r} for {name} is outside 0..{layout.n_fields - 1}", "option columns"
                )
            mapping[name] = idx
    elif layout.column_names:
        for j, cell in enumerate(layout.column_names):
            found, u = _channel_name(cell)
            if found and found not in mapping:
                name = found
                mapping[name] = j
                units[name] = u
    else:
        n = layout.n_fields
        if n == 7:
            mapping = {"time": 0, **{c: i + 1 for i, c in enumerate(CHANNELS)}}
        elif n == 6:
            mapping = {c: i for i, c in enumerate(CHANNELS)}
        else:
            raise DataError(
                path,
                f"no header row and {n} columns; expected 6 (left xyz, right xyz) or 7 (time first), "
                "or pass columns=",
                f"line {layout.first_data_line}",
            )
    forces = [c for c in CHANNELS if c in mapping]
    if not forces:
        raise DataError(
            path,
            "no force columns recognised (left_fx … right_fz); rename them or pass "
            "columns={'left_fz': 3, ...}",
            f"line {header_line}",
        )
    cal = load_calibration(path, calibration)
    declared = {u for c in forces if (u := units.get(c)) is not None}
    if len(declared) > 1:
        raise UnitError(
            path, f"force columns declare different units {sorted(declared)}", f"line {header_line}"
        )
    file_unit = declared.pop() if declared else None
    if file_unit and unit and units_.norm_unit(file_unit) != units_.norm_unit(unit):
        raise UnitError(
            path, f"unit {unit!r} passed, but the header declares {file_unit!r}", f"line {header_line}"
        )
    force_unit = file_unit or unit
    if force_unit is None and not cal:
        raise UnitError(
            path,
            "force unit not declared: name columns like 'left_fz [N]', pass unit='N', or give calibration=",
            f"line {header_line}",
        )
    raw_unit = force_unit is not None and units_.norm_unit(force_unit) in units_.RAW_UNITS
    if raw_unit and not cal:
        raise UnitError(
            path,
            f"forces are raw ({force_unit}); a calibration (gain, offset) is required",
            f"line {header_line}",
        )
    if raw_unit:
        missing = [c for c in forces if c not in cal]
        if missing:
            raise UnitError(
                path, f"raw channels without calibration: {', '.join(missing)}", f"channel {missing[0]}"
            )
        scale = 1.0
    elif force_unit is not None:
        scale = units_.factor(path, units_.FORCE_UNITS, force_unit, "force", f"line {header_line}")
    else:
        scale = 1.0  # calibration alone: its gains produce newtons
    raw = read_numeric(layout)
    if progress:
        progress(0.8, "binding force parsed")
    data = np.empty((raw.shape[0], len(forces)))
    with np.errstate(over="ignore", invalid="ignore"):  # overflow → inf, reported below with its line
        for j, c in enumerate(forces):
            gain, offset = cal.get(c, (1.0, 0.0))
            data[:, j] = gain * (raw[:, mapping[c]] - offset) * scale  # calibration: F = gain·(raw − offset)
    require_finite_channels(path, data, forces, layout.first_data_line)
    meta: dict[str, Any] = {
        "delimiter": layout.delimiter,
        "decimal": layout.decimal,
        "unit_declared": force_unit,
    }
    if cal:
        meta["calibration"] = {c: {"gain": g, "offset": o} for c, (g, o) in cal.items()}
    if rate is not None:
        try:
            rate_value = float(rate)
        except (TypeError, ValueError):
            raise ReadError(path, f"rate option {rate!r} is not a number", "option rate") from None
        rate = check_rate(path, rate_value, "option rate")
    if "time" in mapping:
        t_unit = units.get("time") or time_unit or "s"  # a bare "time" column in these exports is seconds
        t = raw[:, mapping["time"]] * units_.factor(path, units_.TIME_UNITS, t_unit, "time", "time column")
        if not np.isfinite(t).all():
            k = int(np.flatnonzero(~np.isfinite(t))[0])
            raise DataError(path, "missing or non-finite time value", f"line {layout.first_data_line + k}")
        bad = np.flatnonzero(~(np.diff(t) > 0))
        if bad.size:
            raise DataError(
                path,
                "time column not strictly increasing",
                f"line {layout.first_data_line + int(bad[0]) + 1}",
            )
        est = rate_from_time(path, t, "time column")
        if rate is not None and abs(est - rate) > 0.02 * rate:
            raise DataError(
                path, f"rate={rate:g} Hz passed, but the time column gives {est:.6g} Hz", "time column"
            )
        rate_out = rate if rate is not None else est
        meta["time_source"] = "time column"
    else:
        hdr = _header_rate(layout)
        if rate is None and hdr is None:
            raise DataError(
                path, "no time column and no rate in the header; pass rate= (Hz)", f"line {header_line}"
            )
        if rate is not None and hdr is not None and abs(hdr - rate) > 0.02 * rate:
            raise DataError(path, f"rate={rate:g} Hz passed, header says {hdr:g} Hz", f"line {header_line}")
        given = rate if rate is not None else hdr
        assert given is not None  # one of rate and hdr is set here (checked above)
        rate_out = check_rate(path, float(given), "header rate")
        t = np.arange(raw.shape[0]) / rate_out
        meta["time_source"] = "rate parameter" if rate is not None else "header rate"
    if progress:
        progress(1.0, "binding force done")
    return BindingForceRecording(
        kind="binding_force",
        rate=float(rate_out),
        time=t,
        channels=tuple(forces),
        units=tuple("N" for _ in forces),
        data=data,
        meta=meta,
        source=str(path),
    )


def write_binding_force(
    path: str | Path,
    time: np.ndarray,
    left_force: np.ndarray,
    right_force: np.ndarray,
    *,
    delimiter: str = "\t",
    decimal: str = ".",
    rate_header: bool = True,
    time_column: bool = True,
    raw_calibration: Mapping[str, Mapping[str, float]] | None = None,
) -> None:
    """Write the documented binding-force text layout (forces in N, (n, 3) per ski).

    With ``raw_calibration`` the file holds amplifier output ``raw = F/gain + offset`` in V, as the
    rig records it before calibration, and the header says ``[V]``.
    """
    left = np.asarray(left_force, dtype=np.float64)
    right = np.asarray(right_force, dtype=np.float64)
    time = np.asarray(time, dtype=np.float64)
    if left.shape != right.shape or left.ndim != 2 or left.shape[1] != 3 or left.shape[0] != time.size:
        raise ValueError("write_binding_force: time (n,), left_force and right_force (n, 3) must agree")
    values = np.column_stack([left, right])
    unit = "N"
    if raw_calibration is not None:
        unit = "V"
        for j, c in enumerate(CHANNELS):
            spec = raw_calibration.get(c, {"gain": 1.0, "offset": 0.0})
            values[:, j] = values[:, j] / float(spec.get("gain", 1.0)) + float(spec.get("offset", 0.0))
    header = ["XC Ski Lab binding force export", "device: ski binding force plates (2 skis × 3 axes)"]
    if rate_header and time.size > 1:
        header.append(f"sample rate (Hz): {1.0 / float(np.median(np.diff(time))):.9g}")
    names = [f"{c} [{unit}]" for c in CHANNELS]
    if time_column:
        names.insert(0, "time [s]")
        values = np.column_stack([time, values])
    header.append(delimiter.join(names))
    write_table(Path(path), header, values, delimiter=delimiter, decimal=decimal)


def looks_like_binding_force(layout: TextLayout) -> bool:
    if not layout.column_names:
        return False
    found = {_channel_name(c)[0] for c in layout.column_names}
    return len(found & set(CHANNELS)) >= 3
