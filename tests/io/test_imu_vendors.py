"""IMU text exports as vendors write them (issue #18 items 8-11), built from gaitmap's real foot IMU.

The left foot of ``gaitmap/imu_sample.csv`` (m/s², deg/s, 204.8 Hz; see its SOURCE.md) is rewritten in
each vendor's column names, units and extra rows; reading it back must give the same SI signals.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from xcski.io import DataError, IMURecording, OptionsNeededError, ReadError, UnitError, load, read_imu_csv

G0 = 9.80665
RATE = 204.8


@pytest.fixture(scope="module")
def foot(external_dir: Path) -> IMURecording:
    return read_imu_csv(
        external_dir / "gaitmap" / "imu_sample.csv", acc_unit="m/s^2", gyro_unit="deg/s", rate=RATE
    )


def _rows(cols: list[np.ndarray], n: int = 600) -> str:
    return "".join(",".join(f"{c[i]:.15g}" for c in cols) + "\n" for i in range(n))


def _left(foot: IMURecording, n: int = 600) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return foot.time[:n], foot.acc("left_sensor")[:n], foot.gyro("left_sensor")[:n]


def test_shimmer_consensys_names_cal_row_and_units_row(tmp_path: Path, foot: IMURecording) -> None:
    """Shimmer: ``Shimmer_<id>_Accel_LN_X_CAL``, then a CAL row and a units row under the names."""
    t, acc, gyr = _left(foot)
    names = ["Shimmer_5E3B_Timestamp_Unix_CAL"]
    names += [f"Shimmer_5E3B_Accel_LN_{a}_CAL" for a in "XYZ"] + [f"Shimmer_5E3B_Gyro_{a}_CAL" for a in "XYZ"]
    names += [f"Shimmer_5E3B_Accel_WR_{a}_CAL" for a in "XYZ"]  # a second accelerometer, ignored
    head = ",".join(names) + "\n" + ",".join(["CAL"] * 10) + "\n"
    head += ",".join(["ms"] + ["m/(s^2)"] * 3 + ["deg/s"] * 3 + ["m/(s^2)"] * 3) + "\n"
    ms = 1.7e12 + t * 1000.0  # Unix time in ms
    path = tmp_path / "shimmer.csv"
    path.write_text(head + _rows([ms, *acc.T, *np.rad2deg(gyr).T, *acc.T]))
    rec = load(path)
    assert isinstance(rec, IMURecording) and rec.sensors == ("shimmer_5e3b",)
    np.testing.assert_allclose(rec.acc(), acc, rtol=1e-9)
    np.testing.assert_allclose(rec.gyro(), gyr, rtol=1e-9)
    assert rec.rate == pytest.approx(RATE, rel=3e-3)  # 15 digits of Unix ms keep 10 µs of the 4.9 ms step
    assert len(rec.meta["ignored_columns"]) == 3


def test_xsens_dot_free_acceleration_and_quaternion(tmp_path: Path, foot: IMURecording) -> None:
    """Xsens DOT orientation export: SampleTimeFine (µs), Quat_W..Z, FreeAcc_X..Z; no raw gyro."""
    t, acc, _ = _left(foot)
    q = np.tile([1.0, 0.0, 0.0, 0.0], (t.size, 1))
    free = acc - np.array([0.0, 0.0, G0])
    head = "PacketCounter,SampleTimeFine,Quat_W,Quat_X,Quat_Y,Quat_Z,FreeAcc_X,FreeAcc_Y,FreeAcc_Z\n"
    path = tmp_path / "dot.csv"
    path.write_text(head + _rows([np.arange(t.size), 1e6 * t + 5e6, *q.T, *free.T]))
    rec = read_imu_csv(path, acc_unit="m/s^2")
    assert rec.meta["signals"] == ["free_acc", "quat"] and rec.meta["signals_missing"] == ["acc", "gyr"]
    np.testing.assert_allclose(rec.channel("free_acc_z"), free[:, 2], rtol=1e-9, atol=1e-9)
    assert rec.channels[-4:] == ("quat_w", "quat_x", "quat_y", "quat_z") and rec.units[-1] == "1"
    assert rec.rate == pytest.approx(RATE, rel=1e-6)
    with pytest.raises(KeyError, match="no gyroscope.*gyr_x"):  # item 11: the pole engine's question
        rec.gyro()


def test_accelerometer_only_file(tmp_path: Path, foot: IMURecording) -> None:
    t, acc, _ = _left(foot)
    path = tmp_path / "acc.csv"
    path.write_text("time [s],acc_x [g],acc_y [g],acc_z [g]\n" + _rows([t, *(acc / G0).T]))
    rec = read_imu_csv(path)
    np.testing.assert_allclose(rec.acc(), acc, rtol=1e-9)
    assert rec.meta["signals_missing"] == ["gyr"]


def test_metawear_axis_names_take_their_type_from_the_unit(tmp_path: Path, foot: IMURecording) -> None:
    """MetaWear: ``epoch (ms)``, ``timestamp (-0700)`` (text), ``elapsed (s)``, ``x-axis (g)``."""
    t, acc, _ = _left(foot, 50)
    stamps = [f"2024-01-05T10:00:{s:06.3f}" for s in t]
    lines = ["epoch (ms),timestamp (-0700),elapsed (s),x-axis (g),y-axis (g),z-axis (g)"]
    lines += [
        f"{1.7e12 + 1e3 * t[i]:.1f},{stamps[i]},{t[i]:.6f},{acc[i, 0] / G0:.9g},{acc[i, 1] / G0:.9g},"
        f"{acc[i, 2] / G0:.9g}"
        for i in range(t.size)
    ]
    path = tmp_path / "metawear.csv"
    path.write_text("\n".join(lines) + "\n")
    rec = read_imu_csv(path)
    np.testing.assert_allclose(rec.acc(), acc, rtol=1e-8)
    assert rec.meta["time_source"] == "time column (ms)"


def test_iso_time_and_a_label_column(tmp_path: Path, foot: IMURecording) -> None:
    """Item 10: a phone logger's ISO time column is the time axis; a 'part' label column is skipped."""
    t, acc, gyr = _left(foot, 200)
    lines = ["time,part,acc_x,acc_y,acc_z,gyr_x,gyr_y,gyr_z", "# units: acc m/s^2, gyro rad/s"][:1]
    for i in range(t.size):
        stamp = f"2024-01-05 10:00:{5 + t[i]:09.6f}"
        part = "warmup" if i < 100 else "sprint"
        lines.append(f"{stamp},{part}," + ",".join(f"{v:.10g}" for v in (*acc[i], *gyr[i])))
    path = tmp_path / "phone.csv"
    path.write_text("\n".join(lines) + "\n")
    rec = read_imu_csv(path, acc_unit="m/s^2", gyro_unit="rad/s")
    np.testing.assert_allclose(rec.time - rec.time[0], t - t[0], atol=2e-6)
    np.testing.assert_allclose(rec.gyro(), gyr, rtol=1e-9)
    assert rec.meta["text_columns"] == {"time": "iso_time", "part": "text"}
    assert "part" in rec.meta["ignored_columns"]


def test_every_missing_option_at_once_with_guesses(tmp_path: Path, foot: IMURecording) -> None:
    """Item 9: no units anywhere and no time column: acc_unit, gyro_unit and rate in one answer."""
    _, acc, gyr = _left(foot)
    path = tmp_path / "bare.csv"
    path.write_text("acc_x,acc_y,acc_z,gyr_x,gyr_y,gyr_z\n" + _rows([*acc.T, *np.rad2deg(gyr).T]))
    with pytest.raises(OptionsNeededError) as info:
        read_imu_csv(path)
    by_option = {o["option"]: o for o in info.value.options}
    assert list(by_option) == ["acc_unit", "gyro_unit", "rate"]
    assert by_option["acc_unit"]["guess"] == "m/s^2"  # |acc| at rest ≈ 9.81
    assert by_option["gyro_unit"]["guess"] == "deg/s"  # swing peaks of ~700 cannot be rad/s
    assert by_option["rate"]["guess"] is None and by_option["rate"]["choices"] == []
    assert all(o["guess_basis"].startswith("guess: ") for o in info.value.options if o["guess"])
    assert isinstance(info.value, UnitError) and isinstance(info.value, DataError)
    # in g and rad/s the guesses follow the data
    path.write_text("acc_x,acc_y,acc_z,gyr_x,gyr_y,gyr_z\n" + _rows([*(acc / G0).T, *gyr.T]))
    with pytest.raises(OptionsNeededError) as info:
        read_imu_csv(path, rate=RATE)
    assert [(o["option"], o["guess"]) for o in info.value.options] == [
        ("acc_unit", "g"),
        ("gyro_unit", "rad/s"),
    ]
    rec = read_imu_csv(path, rate=RATE, acc_unit="g", gyro_unit="rad/s")
    np.testing.assert_allclose(rec.acc(), acc, rtol=1e-9)


def test_time_unit_guess_from_the_median_step(tmp_path: Path, foot: IMURecording) -> None:
    t, acc, gyr = _left(foot)
    path = tmp_path / "t.csv"
    head = "timestamp,acc_x [m/s^2],acc_y [m/s^2],acc_z [m/s^2],gyr_x [rad/s],gyr_y [rad/s],gyr_z [rad/s]\n"
    path.write_text(head + _rows([1e3 * t, *acc.T, *gyr.T]))
    with pytest.raises(OptionsNeededError) as info:
        read_imu_csv(path)
    (opt,) = info.value.options
    assert (opt["option"], opt["guess"]) == ("time_unit", "ms")  # 4.88 ms steps: 204.8 Hz in ms


def test_column_map_for_unrecognised_names(tmp_path: Path, foot: IMURecording) -> None:
    """Item 8: ``columns=`` reads a file whose names mean nothing to the detector."""
    t, acc, gyr = _left(foot)
    path = tmp_path / "odd.csv"
    path.write_text("t_ms,ch1,ch2,ch3,ch4,ch5,ch6,battery\n" + _rows([1e3 * t, *acc.T, *gyr.T, 0 * t + 3.7]))
    cmap = {"time": 0, "acc_x": 1, "acc_y": 2, "acc_z": 3, "gyro_x": 4, "gyr_y": 5, "gyr_z": 6}
    rec = load(path, kind="imu_csv", columns=cmap, acc_unit="m/s^2", gyro_unit="rad/s", time_unit="ms")
    np.testing.assert_allclose(rec.acc(), acc, rtol=1e-9)
    np.testing.assert_allclose(rec.gyro(), gyr, rtol=1e-9)
    with pytest.raises(ReadError, match="unknown signal 'speed'"):
        read_imu_csv(path, columns={"speed": 1})
    with pytest.raises(ReadError, match="outside 0..7"):
        read_imu_csv(path, columns={"acc_x": 9})


def test_upload_answer_lists_the_options(tmp_path: Path, foot: IMURecording) -> None:
    """The API turns OptionsNeededError into {"code": "import_options_needed", "options": [...]}."""
    from xcski.api.errors import read_error_answer

    _, acc, gyr = _left(foot)
    path = tmp_path / "bare.csv"
    path.write_text("acc_x,acc_y,acc_z,gyr_x,gyr_y,gyr_z\n" + _rows([*acc.T, *np.rad2deg(gyr).T]))
    with pytest.raises(OptionsNeededError) as info:
        read_imu_csv(path)
    err = read_error_answer(info.value, str(path), "bare.csv")
    assert err.status == 422 and err.code == "import_options_needed"
    assert [o["option"] for o in err.extra["options"]] == ["acc_unit", "gyro_unit", "rate"]
    assert str(path) not in err.detail and "bare.csv" in err.detail


def test_auto_detect_and_kind_name_the_same_header_line(tmp_path: Path) -> None:
    """Item 10: one header row, one line number, whichever way the file is opened."""
    path = tmp_path / "odd.csv"
    path.write_text("# logger v2\nt_ms,ch1,ch2,ch3\n" + "".join(f"{i},{i},{i},{i}\n" for i in range(5)))
    with pytest.raises(ReadError) as auto:
        load(path)
    with pytest.raises(ReadError) as kind:
        load(path, kind="imu_csv")
    assert auto.value.where == kind.value.where == "line 2"
    assert "columns=" in str(kind.value)


def test_a_label_column_that_changes_mid_file_is_named(tmp_path: Path) -> None:
    """Item 10: a non-numeric cell in a numeric column is named with its column and line."""
    lines = ["time [s],acc_x [g],acc_y [g],acc_z [g]"]
    lines += [f"{i / 100},0,0,{'1' if i != 7 else 'n/a?'}" for i in range(20)]
    path = tmp_path / "bad.csv"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(DataError, match=r"'n/a\?' in column 4") as info:
        read_imu_csv(path)
    assert info.value.where == "line 9"
