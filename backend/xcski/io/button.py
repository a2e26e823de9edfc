"""Pole contact-button log (Arduino + SD card, ~100 Hz: timestamp, 0/1 state) with debouncing.

A mechanical switch bounces for a few ms at each make and break. A new state is accepted only when it
stays unchanged for at least ``min_stable`` seconds (``M = round(min_stable · rate)`` samples, at least
1), and the event is time-stamped at the *first* sample of that stable run, not at the sample where
the run is confirmed; otherwise every event would carry a +M/rate bias (notes/poles.md §1.4 g). At
100 Hz the time stamps still carry ±5 ms of quantisation (SD = 10 ms/√12 ≈ 2.9 ms), which is kept in
``meta["quantisation_sd_s"]`` so validation against the IMU can report it. Events: ``plant`` (0→1,
contact begins) and ``lift`` (1→0).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from xcski.io import _units as units_
from xcski.io._text import DEFAULT_MAX_BYTES, TextLayout, check_size, read_numeric, sniff, write_table
from xcski.io.errors import DataError, ReadError
from xcski.io.imu import _time_axis
from xcski.io.recording import ButtonLogRecording, Event

_STATE_WORDS = {"state", "button", "contact", "pressed", "switch", "value"}
_TIME_WORDS = {"time", "t", "timestamp", "millis", "micros", "ms", "us"}


def debounce(state: np.ndarray, min_samples: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Debounced 0/1 signal, indices where it changes, and the new state at each change.

    Runs of equal raw samples shorter than ``min_samples`` are bounces and take the previous stable
    state; a change is placed at the first sample of the first run that is long enough.
    """
    state = np.asarray(state, dtype=np.int8)
    n = state.size
    if n == 0:
        return state.copy(), np.zeros(0, dtype=np.intp), np.zeros(0, dtype=np.int8)
    starts = np.concatenate([[0], np.flatnonzero(np.diff(state)) + 1])
    lengths = np.diff(np.concatenate([starts, [n]]))
    stable = lengths >= max(1, int(min_samples))
    if not stable.any():  # never settles: the whole log is one bounce; keep the first value
        return np.full(n, state[0], dtype=np.int8), np.zeros(0, dtype=np.intp), np.zeros(0, dtype=np.int8)
    s_starts = starts[stable]
    s_states = state[s_starts]
    # consecutive stable runs with the same state (separated only by bounces) merge into one
    change = np.concatenate([[True], s_states[1:] != s_states[:-1]])
    c_starts = s_starts[change]
    c_states = s_states[change]
    clean = np.empty(n, dtype=np.int8)
    idx = np.searchsorted(c_starts, np.arange(n), side="right") - 1
    clean[:] = c_states[np.maximum(idx, 0)]  # before the first stable run: its state
    return clean, c_starts[1:], c_states[1:]


def read_button_log(
    path: str | Path,
    *,
    min_stable: float = 0.02,
    time_unit: str | None = None,
    repair_timestamps: bool = False,
    max_bytes: int | None = None,
    progress: Callable[[float, str], None] | None = None,
) -> ButtonLogRecording:
    """Read a button log; ``data[:, 0]`` is the debounced state, events are plant/lift times (s)."""
    path = Path(path)
    check_size(path, DEFAULT_MAX_BYTES if max_bytes is None else max_bytes)
    try:
        min_stable = float(min_stable)
    except (TypeError, ValueError):
        raise ReadError(path, f"min_stable {min_stable!r} is not a number", "option min_stable") from None
    if not (math.isfinite(min_stable) and 0 <= min_stable <= 10):
        raise ReadError(path, f"min_stable {min_stable} s outside 0..10 s", "option min_stable")
    layout = sniff(path)
    time_col, state_col, t_unit = _columns(path, layout)
    raw = read_numeric(layout)
    state = raw[:, state_col]
    bad = np.flatnonzero(~np.isin(state, (0.0, 1.0)))
    if bad.size:
        k = int(bad[0])
        raise DataError(
            path, f"button state {state[k]!r} is not 0 or 1", f"line {layout.first_data_line + k}"
        )
    time, rate, info = _time_axis(path, layout, raw, time_col, t_unit, time_unit, None, repair_timestamps)
    if "kept_rows" in info:
        state = state[info.pop("kept_rows")]
    raw_state = state.astype(np.int8)
    m = max(1, round(min_stable * rate))
    clean, idx, new = debounce(raw_state, m)
    events = tuple(
        Event(time=float(time[i]), label="plant" if s == 1 else "lift") for i, s in zip(idx, new, strict=True)
    )
    raw_changes = int(np.count_nonzero(np.diff(raw_state)))
    meta: dict[str, Any] = {
        **info,
        "min_stable_s": min_stable,
        "min_stable_samples": m,
        "raw_transitions": raw_changes,
        "bounces_removed": raw_changes - len(events),
        "quantisation_sd_s": 1.0 / rate / math.sqrt(12.0),  # uniform ±dt/2 error
    }
    if progress:
        progress(1.0, "button log done")
    return ButtonLogRecording(
        kind="button_log",
        rate=rate,
        time=time,
        channels=("contact",),
        units=("1",),
        data=clean.astype(np.float64)[:, None],
        meta=meta,
        events=events,
        source=str(path),
        raw_state=raw_state,
    )


def _columns(path: Path, layout: TextLayout) -> tuple[int | None, int, str | None]:
    names = layout.column_names
    if names is None:
        if layout.n_fields != 2:
            raise DataError(
                path,
                f"no header and {layout.n_fields} columns; a button log is 'time,state'",
                f"line {layout.first_data_line}",
            )
        return 0, 1, None
    time_col = state_col = None
    unit: str | None = None
    for j, cell in enumerate(names):
        name, u = units_.split_name_unit(cell)
        toks = units_.tokens(name)
        if time_col is None and toks and toks[0] in _TIME_WORDS:
            time_col = j
            unit = u
            if unit is None:
                if toks[0] in ("millis", "ms"):
                    unit = "ms"  # Arduino millis(): named for its unit
                elif toks[0] in ("micros", "us"):
                    unit = "us"
                elif len(toks) > 1 and toks[-1] in units_.TIME_UNITS:
                    unit = toks[-1]
        elif state_col is None and set(toks) & _STATE_WORDS:
            state_col = j
    if state_col is None:
        raise DataError(
            path, "no state column (state/button/contact) in the header", f"line {layout.first_data_line - 1}"
        )
    return time_col, state_col, unit


def write_button_log(path: str | Path, time: np.ndarray, state: np.ndarray, *, time_unit: str = "ms") -> None:
    """Write an Arduino-style log: header ``millis,state`` (or ``time [unit],state``), one row per sample."""
    time = np.asarray(time, dtype=np.float64)
    state = np.asarray(state)
    if time.shape != state.shape or time.ndim != 1:
        raise ValueError("write_button_log: time and state must be 1-D of equal length")
    if not np.isin(state, (0, 1)).all():
        raise ValueError("write_button_log: state must be 0/1")
    scale = units_.TIME_UNITS[units_.norm_unit(time_unit)]
    header = "millis,state" if time_unit == "ms" else f"time [{time_unit}],state"
    t = time / scale
    if time_unit == "ms":
        t = np.round(t)  # millis() is an integer counter
    write_table(Path(path), [header], np.column_stack([t, state.astype(np.float64)]), delimiter=",")


def looks_like_button_log(layout: TextLayout) -> bool:
    names = layout.column_names
    if names is not None:
        toks = [set(units_.tokens(units_.split_name_unit(c)[0])) for c in names]
        return len(names) <= 3 and any(t & _STATE_WORDS for t in toks) and any(t & _TIME_WORDS for t in toks)
    return layout.n_fields == 2 and layout.first_values[1] in (0.0, 1.0)
