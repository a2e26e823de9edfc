"""Contact-button log: debouncing against a sample-by-sample reference, event time stamps, bad logs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from xcski.io import (
    ButtonLogRecording,
    DataError,
    UnitError,
    debounce,
    load,
    read_button_log,
    write_button_log,
)


def reference_debounce(state: list[int], m: int) -> tuple[list[int], list[tuple[int, int]]]:
    """Plain state machine: accept a new level once it has held for m samples; date it at the run start."""
    n = len(state)
    runs = []
    i = 0
    while i < n:
        j = i
        while j < n and state[j] == state[i]:
            j += 1
        runs.append((i, j - i, state[i]))
        i = j
    stable = [(s, v) for s, length, v in runs if length >= m]
    if not stable:
        return [state[0]] * n, []
    current = stable[0][1]
    events = []
    for s, v in stable[1:]:
        if v != current:
            events.append((s, v))
            current = v
    clean = []
    level = stable[0][1]
    k = 0
    for i in range(n):
        while k < len(events) and events[k][0] <= i:
            level = events[k][1]
            k += 1
        clean.append(level)
    return clean, events


@settings(max_examples=200, deadline=None)
@given(st.lists(st.integers(0, 1), min_size=1, max_size=300), st.integers(1, 6))
def test_debounce_matches_reference_state_machine(state: list[int], m: int) -> None:
    clean, idx, new = debounce(np.array(state), m)
    ref_clean, ref_events = reference_debounce(state, m)
    assert clean.tolist() == ref_clean
    assert list(zip(idx.tolist(), new.tolist(), strict=True)) == ref_events


def _bouncy_log(rate: float = 100.0) -> tuple[np.ndarray, np.ndarray, list[float], list[float]]:
    """Pole contacts 0.5 s long every 1.2 s, each make and break preceded by 1-sample bounces."""
    n = int(12 * rate)
    t = np.arange(n) / rate
    state = np.zeros(n, dtype=int)
    plants, lifts = [], []
    for k in range(1, 9):
        a = int(round(k * 1.2 * rate))
        b = a + int(0.5 * rate)
        state[a:b] = 1
        state[a - 3] = 1  # bounce before the make: 1 sample high, then low again
        state[b + 2] = 1  # bounce after the break
        plants.append(t[a])
        lifts.append(t[b])
    return t, state, plants, lifts


def test_events_at_first_sample_of_stable_run(tmp_path: Path) -> None:
    t, state, plants, lifts = _bouncy_log()
    path = tmp_path / "button.csv"
    write_button_log(path, t, state)
    rec = load(path)
    assert isinstance(rec, ButtonLogRecording) and rec.rate == pytest.approx(100.0)
    np.testing.assert_allclose(rec.plant_times, plants, atol=1e-9)
    np.testing.assert_allclose(rec.lift_times, lifts, atol=1e-9)
    assert rec.meta["bounces_removed"] == 2 * 2 * 8  # each bounce is two raw transitions
    assert rec.meta["quantisation_sd_s"] == pytest.approx(0.01 / np.sqrt(12))
    s = rec.summary()
    assert s["plant_count"] == 8 and s["lift_count"] == 8
    np.testing.assert_array_equal(rec.raw_state, state)
    assert set(np.unique(rec.data[:, 0])) == {0.0, 1.0}


def test_min_stable_changes_what_counts_as_bounce(tmp_path: Path) -> None:
    t = np.arange(40) / 100.0
    state = np.zeros(40, dtype=int)
    state[10:13] = 1  # 30 ms press
    state[25:40] = 1
    path = tmp_path / "b.csv"
    write_button_log(path, t, state)
    assert read_button_log(path, min_stable=0.02).plant_times.tolist() == pytest.approx([0.10, 0.25])
    assert read_button_log(path, min_stable=0.04).plant_times.tolist() == pytest.approx([0.25])


def test_seconds_header_and_headerless_logs(tmp_path: Path) -> None:
    path = tmp_path / "s.csv"
    path.write_text("time [s],contact\n0.00,0\n0.01,0\n0.02,1\n0.03,1\n0.04,1\n")
    assert read_button_log(path).plant_times.tolist() == pytest.approx([0.02])
    bare = tmp_path / "bare.csv"
    bare.write_text("1000,0\n1010,0\n1020,1\n1030,1\n")
    with pytest.raises(UnitError, match="time_unit="):
        read_button_log(bare)
    assert read_button_log(bare, time_unit="ms").plant_times.tolist() == pytest.approx([1.02])


def test_state_other_than_zero_one_names_line(tmp_path: Path) -> None:
    path = tmp_path / "bad.csv"
    path.write_text("millis,state\n0,0\n10,1\n20,7\n30,1\n")
    with pytest.raises(DataError, match=r"line 4.*|not 0 or 1"):
        read_button_log(path)


def test_arduino_millis_going_back_is_reported(tmp_path: Path) -> None:
    path = tmp_path / "back.csv"
    path.write_text("millis,state\n0,0\n10,1\n20,1\n15,1\n30,0\n40,0\n")
    with pytest.raises(Exception, match="line 5") as info:
        read_button_log(path)
    assert type(info.value).__name__ == "TimestampError"
    rec = read_button_log(path, repair_timestamps=True)
    assert rec.n_frames == 6 and (np.diff(rec.time) > 0).all()
