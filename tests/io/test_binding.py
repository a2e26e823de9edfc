"""Binding-force text reader: delimiters, decimal comma, header rate, calibration, real pushrim export."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from xcski.io import (
    BindingForceRecording,
    DataError,
    LimitExceededError,
    ReadError,
    UnitError,
    load,
    read_binding_force,
    read_calibration,
    write_binding_force,
)
from xcski.io.binding import CHANNELS


def _forces(n: int = 1500, rate: float = 1000.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = np.arange(n) / rate
    phase = 2 * np.pi * t / 1.2  # one stroke per 1.2 s
    left = np.column_stack([60 * np.sin(phase), 15 * np.cos(phase), 800 * np.clip(np.sin(phase), 0, None)])
    right = np.column_stack(
        [60 * np.sin(phase + np.pi), -15 * np.cos(phase), 800 * np.clip(-np.sin(phase), 0, None)]
    )
    return t, left, right


@pytest.mark.parametrize(("delimiter", "decimal"), [("\t", "."), (";", ","), (",", "."), ("\t", ",")])
def test_round_trip_every_delimiter(tmp_path: Path, delimiter: str, decimal: str) -> None:
    t, left, right = _forces()
    path = tmp_path / "bf.txt"
    write_binding_force(path, t, left, right, delimiter=delimiter, decimal=decimal)
    rec = load(path)
    assert isinstance(rec, BindingForceRecording)
    assert rec.channels == CHANNELS and rec.rate == 1000.0 and rec.meta["decimal"] == decimal
    np.testing.assert_allclose(rec.left(), left, rtol=1e-8, atol=1e-6)
    np.testing.assert_allclose(rec.right(), right, rtol=1e-8, atol=1e-6)


def test_rate_from_header_without_time_column(tmp_path: Path) -> None:
    t, left, right = _forces(200)
    path = tmp_path / "bf.txt"
    write_binding_force(path, t, left, right, time_column=False)
    rec = read_binding_force(path)
    assert rec.rate == 1000.0 and rec.meta["time_source"] == "header rate"
    np.testing.assert_allclose(rec.time, t)
    with pytest.raises(DataError, match="header says 1000"):
        read_binding_force(path, rate=500.0)


def test_labview_delta_x_header(tmp_path: Path) -> None:
    path = tmp_path / "lv.lvm"
    rows = "\n".join(f"{i}\t{i * 2}\t{i * 3}\t{i}\t{i}\t{i}" for i in range(10))
    path.write_text(
        "LabVIEW Measurement\nWriter_Version\t2\nDelta_X\t0.001\n***End_of_Header***\n"
        f"left_fx [N]\tleft_fy [N]\tleft_fz [N]\tright_fx [N]\tright_fy [N]\tright_fz [N]\n{rows}\n"
    )
    rec = load(path)
    assert rec.kind == "binding_force" and rec.rate == 1000.0
    np.testing.assert_array_equal(rec.channel("left_fz"), 3.0 * np.arange(10))


@pytest.mark.parametrize("fmt", ["json", "yaml"])
def test_raw_volts_calibrated(tmp_path: Path, fmt: str) -> None:
    t, left, right = _forces(300)
    cal = {c: {"gain": 400.0 + 10 * i, "offset": 0.05 * (i + 1)} for i, c in enumerate(CHANNELS)}
    path = tmp_path / "raw.txt"
    write_binding_force(path, t, left, right, raw_calibration=cal)
    with pytest.raises(UnitError, match="calibration"):
        read_binding_force(path)
    cal_path = tmp_path / f"cal.{fmt}"
    if fmt == "json":
        cal_path.write_text(json.dumps(cal))
    else:
        cal_path.write_text(
            "".join(f"{c}:\n  gain: {v['gain']}\n  offset: {v['offset']}\n" for c, v in cal.items())
        )
    rec = read_binding_force(path, calibration=read_calibration(cal_path))
    np.testing.assert_allclose(rec.left(), left, atol=1e-4)  # F = gain·(raw − offset)
    np.testing.assert_allclose(rec.right(), right, atol=1e-4)
    assert rec.summary()["calibrated"] is True


def test_partial_calibration_of_raw_channels_rejected(tmp_path: Path) -> None:
    t, left, right = _forces(50)
    path = tmp_path / "raw.txt"
    write_binding_force(path, t, left, right, raw_calibration={})
    with pytest.raises(UnitError, match="without calibration"):
        read_binding_force(path, calibration={"left_fz": {"gain": 2.0, "offset": 0.0}})


def test_bad_calibration_files(tmp_path: Path) -> None:
    t, left, right = _forces(50)
    path = tmp_path / "bf.txt"
    write_binding_force(path, t, left, right)
    bad = tmp_path / "cal.json"
    bad.write_text("{not json")
    with pytest.raises(ReadError, match="not valid JSON") as info:
        read_binding_force(path, calibration=read_calibration(bad))
    assert "line 1, column 2" in str(info.value) and "not json" not in str(info.value)
    with pytest.raises(ReadError, match="unknown channel 'knee'"):
        read_binding_force(path, calibration={"knee": {"gain": 1}})
    with pytest.raises(ReadError, match="non-zero"):
        read_binding_force(path, calibration={"left_fz": {"gain": 0}})


def test_pushrim_smartwheel_export_with_column_map(external_dir: Path) -> None:
    """kineticstoolkit's real semicolon export: no header, 25 columns, 240 Hz; Fx, Fy, Fz in columns 18–20."""
    path = external_dir / "kineticstoolkit" / "pushrimkinetics_propulsion.csv"
    rec = read_binding_force(
        path, rate=240.0, unit="N", columns={"left_fx": 18, "left_fy": 19, "left_fz": 20}
    )
    assert rec.n_frames == 7777 and rec.duration == pytest.approx(32.4, abs=0.05)
    left = rec.left()
    # ranges from SOURCE.md: Fx −53…68 N, Fy −160…61 N, Fz −2…43 N
    for axis, (lo, hi) in enumerate([(-53, 68), (-160, 61), (-2, 43)]):
        assert left[:, axis].min() == pytest.approx(lo, abs=1.0)
        assert left[:, axis].max() == pytest.approx(hi, abs=1.0)


def test_missing_unit_and_rate_are_explained(tmp_path: Path) -> None:
    path = tmp_path / "bare.txt"
    path.write_text("1\t2\t3\t4\t5\t6\n1\t2\t3\t4\t5\t6\n")
    with pytest.raises(UnitError, match="unit='N'"):
        read_binding_force(path)
    with pytest.raises(DataError, match="rate="):
        read_binding_force(path, unit="N")
    with pytest.raises(LimitExceededError, match="absurd sampling rate"):
        read_binding_force(path, unit="N", rate=1e12)
    assert read_binding_force(path, unit="kN", rate=1000).channel("right_fz")[0] == 6000.0


def test_non_numeric_cell_names_line_and_column(tmp_path: Path) -> None:
    t, left, right = _forces(20)
    path = tmp_path / "bf.txt"
    write_binding_force(path, t, left, right)
    lines = path.read_text().splitlines()
    lines[10] = (
        lines[10].replace("\t", "\tERR\t", 1).split("\t", 1)[0]
        + "\tERR"
        + lines[10][lines[10].index("\t", lines[10].index("\t") + 1) :]
    )
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(DataError, match=r"line 11"):
        read_binding_force(path)
