"""Pole-force handle logs (issue 23): header forms, column map, units, and errors naming file and line."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from xcski import io as readers
from xcski.io import DataError, ReadError, UnitError


def _write(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


def test_two_poles_with_units_in_the_header(tmp_path: Path) -> None:
    p = _write(
        tmp_path / "handle.csv",
        "time [ms],Left force [N],Right force [N]\n0,1.5,2\n2,3,4.25\n4,5,6\n",
    )
    assert readers.detect_kind(p) == "pole_force"
    rec = readers.load(p)
    assert rec.kind == "pole_force" and rec.channels == ("left", "right") and rec.units == ("N", "N")
    assert rec.rate == pytest.approx(500.0)
    np.testing.assert_allclose(rec.time, [0.0, 0.002, 0.004])
    np.testing.assert_allclose(rec.side("left"), [1.5, 3, 5])
    np.testing.assert_allclose(rec.side("right"), [2, 4.25, 6])


def test_one_pole_in_kilonewtons_with_decimal_comma(tmp_path: Path) -> None:
    p = _write(
        tmp_path / "right_pole.txt",
        "t_s;axial force [kN]\n0,0;0,10\n0,01;0,25\n0,02;0,05\n",
    )
    rec = readers.load(p)
    assert rec.channels == ("force",)
    np.testing.assert_allclose(rec.side("right"), [100.0, 250.0, 50.0])  # one column answers for any side
    np.testing.assert_allclose(rec.side("left"), rec.channel("force"))


def test_writer_round_trip_and_unit_option(tmp_path: Path) -> None:
    t = np.arange(5) / 200.0
    f = np.array([0.0, 10.0, 120.5, 30.0, 1.0])
    readers.write_pole_force(tmp_path / "w.csv", t, {"left": f})
    rec = readers.read_pole_force(tmp_path / "w.csv")
    np.testing.assert_allclose(rec.channel("left"), f)
    assert rec.rate == pytest.approx(200.0)
    p = _write(tmp_path / "nounit.csv", "time_s,left,right\n0,1,2\n0.01,3,4\n")
    with pytest.raises(UnitError, match="unit not declared") as exc:
        readers.load(p, kind="pole_force")
    assert "nounit.csv" in str(exc.value) and "line 1" in str(exc.value)
    rec = readers.load(p, kind="pole_force", unit="kgf")
    np.testing.assert_allclose(rec.channel("right"), [2 * 9.80665, 4 * 9.80665])


def test_headerless_file_needs_a_column_map(tmp_path: Path) -> None:
    p = _write(tmp_path / "raw.csv", "0,11,12\n0.001,13,14\n0.002,15,16\n")
    with pytest.raises(DataError, match="columns=") as exc:
        readers.read_pole_force(p)
    assert "raw.csv" in str(exc.value) and "line 1" in str(exc.value)
    rec = readers.load(p, kind="pole_force", columns={"time": 0, "right": 2}, unit="N", time_unit="s")
    assert rec.channels == ("right",)
    np.testing.assert_allclose(rec.channel("right"), [12, 14, 16])
    with pytest.raises(ReadError, match="unknown channel 'middle'"):
        readers.load(p, kind="pole_force", columns={"middle": 1}, unit="N")
    with pytest.raises(ReadError, match="outside 0..2"):
        readers.load(p, kind="pole_force", columns={"left": 7}, unit="N")


def test_bad_values_and_time_are_located(tmp_path: Path) -> None:
    p = _write(tmp_path / "gap.csv", "time [s],left [N]\n0,1\n0.01,\n0.02,3\n")
    with pytest.raises(DataError, match="left force") as exc:
        readers.load(p)
    assert "gap.csv" in str(exc.value) and "line 3" in str(exc.value)
    p = _write(tmp_path / "back.csv", "time [s],left [N]\n0,1\n0.02,2\n0.01,3\n")
    with pytest.raises(ReadError) as exc:
        readers.load(p)
    assert "back.csv" in str(exc.value) and "line 4" in str(exc.value)
    p = _write(tmp_path / "two.csv", "time [s],force [N],left [N]\n0,1,2\n0.01,3,4\n")
    with pytest.raises(DataError, match="which pole"):
        readers.load(p, kind="pole_force")
