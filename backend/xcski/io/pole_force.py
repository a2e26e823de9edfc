"""Pole-force handle logs (issue 23): time and the axial force of one or both poles, in newtons.

A force handle (a load cell between grip and shaft) logs the axial force along the pole, compression
positive. Text layouts as for the other CSVs (``sniff``: delimiter, decimal comma, header lines): a time
column (``time [s]``, ``t_ms`` …) or a ``rate`` option, and one force column per pole named ``left``/
``right`` (``Left force [N]``, ``F_R``, ``force_l``) or a single ``force``/``axial`` column. Files without
a header need ``columns`` (``{"time": 0, "left": 1, "right": 2}`` or ``{"force": 1}``). The unit comes
from the header (``[N]``, ``[kN]``, ``[kgf]``) or the ``unit`` option. Channels of the recording:
``left``, ``right`` and/or ``force`` (N). Every error names the file and the line or option.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np

from xcski.io import _units as units_
from xcski.io._text import (
    DEFAULT_MAX_BYTES,
    TextLayout,
    check_size,
    read_numeric,
    require_finite_channels,
    sniff,
    write_table,
)
from xcski.io.errors import DataError, ReadError, UnitError
from xcski.io.recording import PoleForceRecording

CHANNELS: tuple[str, ...] = ("left", "right", "force")
_SIDES = {"left": "left", "l": "left", "right": "right", "r": "right"}
_FORCE_WORDS = {"force", "f", "axial", "fax", "load", "pole"}
_TIME_WORDS = {"time", "t", "timestamp", "millis", "micros"}


def _channel(cell: str) -> tuple[str | None, str | None]:
    """``"Left force [N]"`` → (``"left"``, ``"N"``); ``"time [ms]"`` → (``"time"``, ``"ms"``)."""
    name, unit = units_.split_name_unit(cell)
    toks = units_.tokens(name)
    if not toks:
        return None, unit
    if toks[0] in _TIME_WORDS and len(toks) <= 2:
        if unit is None:
            if toks[0] == "millis":
                unit = "ms"
            elif toks[0] == "micros":
                unit = "us"
            elif len(toks) == 2 and toks[1] in units_.TIME_UNITS:
                unit = toks[1]
        return "time", unit
    if not set(toks) & _FORCE_WORDS and not (len(toks) == 1 and toks[0] in _SIDES):
        return None, unit
    if unit is None and toks[-1] in units_.FORCE_UNITS and len(toks) > 1:
        unit = toks[-1]
    side = next((_SIDES[t] for t in toks if t in _SIDES), None)
    return side or "force", unit


def looks_like_pole_force(layout: TextLayout) -> bool:
    """A header with a time column and 1–2 force columns (and nothing that says IMU, binding or button)."""
    names = layout.column_names
    if not names or len(names) > 4:
        return False
    found = [_channel(c)[0] for c in names]
    forces = [f for f in found if f in CHANNELS]
    return "time" in found and 1 <= len(forces) <= 2 and len(set(forces)) == len(forces)


def read_pole_force(
    path: str | Path,
    *,
    rate: float | None = None,
    unit: str | None = None,
    time_unit: str | None = None,
    columns: Mapping[str, int] | None = None,
    max_bytes: int | None = None,
    progress: Callable[[float, str], None] | None = None,
) -> PoleForceRecording:
    """Read a pole-force log into newtons (channels ``left``/``right`` or ``force``)."""
    from xcski.io.imu import _time_axis  # the IMU/button time-axis rules (units, monotonicity)

    path = Path(path)
    check_size(path, DEFAULT_MAX_BYTES if max_bytes is None else max_bytes)
    layout = sniff(path)
    header_line = max(layout.first_data_line - 1, 1)
    mapping: dict[str, int] = {}
    units: dict[str, str | None] = {}
    if columns is not None:
        for name, idx in columns.items():
            if name not in (*CHANNELS, "time"):
                raise ReadError(
                    path,
                    f"columns names unknown channel {name!r} (time, left, right, force)",
                    "option columns",
                )
            if not isinstance(idx, int) or not 0 <= idx < layout.n_fields:
                raise ReadError(
                    path, f"column {idx!r} for {name} is outside 0..{layout.n_fields - 1}", "option columns"
                )
            mapping[name] = idx
    elif layout.column_names:
        for j, cell in enumerate(layout.column_names):
            found, u = _channel(cell)
            if found is None:
                continue
            if found in mapping:
                raise DataError(path, f"two columns for the {found} force ({cell!r})", f"line {header_line}")
            mapping[found], units[found] = j, u
    else:
        raise DataError(
            path,
            f"no header row ({layout.n_fields} columns); name them 'time [s], left [N], right [N]' or pass "
            "columns={'time': 0, 'left': 1, 'right': 2}",
            f"line {layout.first_data_line}",
        )
    forces = [c for c in CHANNELS if c in mapping]
    if not forces:
        raise DataError(
            path,
            "no force column (left, right or force) recognised; rename it or pass columns=",
            f"line {header_line}",
        )
    if "force" in forces and len(forces) > 1:
        raise DataError(
            path, "a 'force' column beside left/right: say which pole it is", f"line {header_line}"
        )
    declared = {units_.norm_unit(u) for c in forces if (u := units.get(c))}
    if len(declared) > 1:
        raise UnitError(
            path, f"force columns declare different units {sorted(declared)}", f"line {header_line}"
        )
    file_unit = declared.pop() if declared else None
    if file_unit and unit and file_unit != units_.norm_unit(unit):
        raise UnitError(
            path, f"unit {unit!r} passed, but the header declares {file_unit!r}", f"line {header_line}"
        )
    force_unit = file_unit or unit
    if force_unit is None:
        raise UnitError(
            path,
            "force unit not declared: name columns like 'left [N]' or pass unit='N'",
            f"line {header_line}",
        )
    scale = units_.factor(path, units_.FORCE_UNITS, force_unit, "force", f"line {header_line}")
    raw = read_numeric(layout)
    if raw.shape[0] < 2:
        raise DataError(path, "need at least two samples", f"line {layout.first_data_line}")
    time, fs, info = _time_axis(
        path, layout, raw, mapping.get("time"), units.get("time"), time_unit, rate, False
    )
    data = np.empty((raw.shape[0], len(forces)))
    with np.errstate(over="ignore", invalid="ignore"):
        for j, c in enumerate(forces):
            data[:, j] = raw[:, mapping[c]] * scale
    bad = ~np.isfinite(data)
    if bad.any():
        row, col = (int(v[0]) for v in np.nonzero(bad))
        raise DataError(
            path, f"missing or non-numeric {forces[col]} force", f"line {layout.first_data_line + row}"
        )
    require_finite_channels(path, data, forces, layout.first_data_line)
    if progress:
        progress(1.0, "pole force done")
    return PoleForceRecording(
        kind="pole_force",
        rate=fs,
        time=time,
        channels=tuple(forces),
        units=tuple("N" for _ in forces),
        data=data,
        meta={**info, "force_unit": force_unit},
        source=str(path),
    )


def write_pole_force(
    path: str | Path, time: np.ndarray, forces: Mapping[str, np.ndarray], *, time_unit: str = "s"
) -> None:
    """Write ``time [unit],<side> [N]…`` (``forces``: channel name → N per sample)."""
    time = np.asarray(time, dtype=np.float64)
    for name, f in forces.items():
        if name not in CHANNELS or np.shape(f) != time.shape:
            raise ValueError(
                f"write_pole_force: channel {name!r} must be one of {CHANNELS} with time's shape"
            )
    scale = units_.TIME_UNITS[units_.norm_unit(time_unit)]
    header = ",".join([f"time [{time_unit}]", *(f"{n} [N]" for n in forces)])
    cols = [time / scale, *(np.asarray(f, dtype=np.float64) for f in forces.values())]
    write_table(Path(path), [header], np.column_stack(cols), delimiter=",")
