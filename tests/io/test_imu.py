"""IMU CSV reader: gaitmap's real foot IMUs, our writer, YEI headers, units, timestamps."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from xcski.io import DataError, IMURecording, TimestampError, UnitError, load, read_imu_csv, write_imu_csv

G0 = 9.80665


@pytest.fixture(scope="module")
def gaitmap(external_dir: Path) -> IMURecording:
    return read_imu_csv(
        external_dir / "gaitmap" / "imu_sample.csv", acc_unit="m/s^2", gyro_unit="deg/s", rate=204.8
    )


def test_gaitmap_metadata_from_source_md(gaitmap: IMURecording) -> None:
    s = gaitmap.summary()
    assert (s["kind"], s["rate_hz"], s["n_frames"]) == ("imu_csv", 204.8, 7928)
    assert s["duration_s"] == pytest.approx(38.7, abs=0.05)
    assert s["sensors"] == ["left_sensor", "right_sensor"]
    assert len(s["channels"]) == 12 and {c["unit"] for c in s["channels"]} == {"m/s^2", "rad/s"}


def test_gaitmap_physics(gaitmap: IMURecording) -> None:
    # at rest at the start the accelerometer reads gravity
    for sensor in gaitmap.sensors:
        norm = np.linalg.norm(gaitmap.acc(sensor)[:50], axis=1)
        assert np.median(norm) == pytest.approx(G0, abs=0.3)
    # SOURCE.md: |gyr| peaks at about 600–720 deg/s in swing
    peak = max(np.rad2deg(np.abs(gaitmap.gyro(s)).max()) for s in gaitmap.sensors)
    assert 600 <= peak <= 730


def test_gaitmap_without_units_says_which_option(external_dir: Path) -> None:
    with pytest.raises(UnitError, match="acc_unit="):
        load(external_dir / "gaitmap" / "imu_sample.csv")
    with pytest.raises(DataError, match="rate="):
        load(external_dir / "gaitmap" / "imu_sample.csv", acc_unit="m/s^2", gyro_unit="deg/s")


def _signals(n: int = 500, rate: float = 1000.0) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    t = np.arange(n) / rate
    rng = np.random.default_rng(1)
    acc = np.column_stack([np.zeros(n), np.zeros(n), np.full(n, G0)]) + rng.normal(0, 0.1, (n, 3))
    gyro = rng.normal(0, 2.0, (n, 3))
    mag = rng.normal(0, 40e-6, (n, 3))
    return t, acc, gyro, mag


@pytest.mark.parametrize(
    ("acc_unit", "gyro_unit", "mag_unit"), [("g", "deg/s", "gauss"), ("m/s^2", "rad/s", "uT")]
)
def test_written_units_convert_back_to_si(
    tmp_path: Path, acc_unit: str, gyro_unit: str, mag_unit: str
) -> None:
    t, acc, gyro, mag = _signals()
    path = tmp_path / "imu.csv"
    write_imu_csv(path, t, acc, gyro, mag, acc_unit=acc_unit, gyro_unit=gyro_unit, mag_unit=mag_unit)
    rec = load(path)
    assert isinstance(rec, IMURecording) and rec.rate == 1000.0
    np.testing.assert_allclose(rec.acc(), acc, rtol=1e-12)
    np.testing.assert_allclose(rec.gyro(), gyro, rtol=1e-12)
    np.testing.assert_allclose(rec.mag(), mag, rtol=1e-12)
    np.testing.assert_allclose(rec.time, t, atol=1e-15)


def test_header_in_g_reads_gravity_as_one_g(tmp_path: Path) -> None:
    path = tmp_path / "g.csv"
    path.write_text(
        "time [s],acc_x [g],acc_y [g],acc_z [g],gyr_x [deg/s],gyr_y [deg/s],gyr_z [deg/s]\n"
        "0,0,0,1,180,0,0\n0.01,0,0,1,0,0,-90\n"
    )
    rec = read_imu_csv(path)
    assert rec.acc()[0, 2] == G0 and rec.gyro()[0, 0] == pytest.approx(np.pi) and rec.rate == 100.0


def test_yei_corrected_columns_use_vendor_units(tmp_path: Path) -> None:
    path = tmp_path / "yei.csv"
    path.write_text(
        "TimeStamp (us),Corrected Gyro X,Corrected Gyro Y,Corrected Gyro Z,Corrected Accelerometer X,"
        "Corrected Accelerometer Y,Corrected Accelerometer Z,Corrected Compass X,Corrected Compass Y,"
        "Corrected Compass Z\n"
        "1000000,0.5,0,0,0,0,1,0.2,0,0.4\n1010000,0.5,0,0,0,0,1,0.2,0,0.4\n1020000,0.5,0,0,0,0,1,0.2,0,0.4\n"
    )
    rec = load(path)
    assert rec.meta["layout"] == "yei" and rec.rate == 100.0
    assert rec.acc()[0, 2] == G0  # corrected accelerometer is in g
    assert rec.gyro()[0, 0] == 0.5  # corrected gyro is in rad/s
    assert rec.mag()[0, 2] == pytest.approx(0.4e-4)  # compass in gauss → T
    assert rec.time[0] == pytest.approx(1.0)


def test_unit_conflict_between_header_and_parameter(tmp_path: Path) -> None:
    t, acc, gyro, _ = _signals(20)
    path = tmp_path / "imu.csv"
    write_imu_csv(path, t, acc, gyro, acc_unit="g")
    with pytest.raises(UnitError, match="header declares 'g'"):
        read_imu_csv(path, acc_unit="m/s^2")


def test_unknown_unit_lists_accepted(tmp_path: Path) -> None:
    path = tmp_path / "u.csv"
    path.write_text(
        "t [s],ax [furlong],ay [furlong],az [furlong],gx [rad/s],gy [rad/s],gz [rad/s]\n0,1,1,1,1,1,1\n"
    )
    with pytest.raises(UnitError, match="furlong.*accepted"):
        read_imu_csv(path)


def test_duplicate_timestamps_reported_then_repaired(tmp_path: Path) -> None:
    t, acc, gyro, _ = _signals(100, rate=100.0)
    t = t.copy()
    t[40] = t[39]  # duplicated sample
    t[70], t[71] = t[71], t[70]  # out of order
    path = tmp_path / "dup.csv"
    write_imu_csv(path, t, acc, gyro)
    with pytest.raises(
        TimestampError, match=r"line 42.*1 duplicated, 1 going back|1 duplicated, 1 going back"
    ):
        read_imu_csv(path)
    try:
        read_imu_csv(path)
    except TimestampError as exc:
        assert exc.where == "line 42"  # header is line 1, sample 40 (0-based) is line 42
    rec = read_imu_csv(path, repair_timestamps=True)
    assert rec.n_frames == 99 and (np.diff(rec.time) > 0).all()
    assert rec.meta["timestamp_repair"] == {"duplicates_dropped": 1, "backward_steps_sorted": 1}
    # rows follow their timestamps: after dropping sample 40, index 69 holds time t70, logged in row 71
    assert rec.time[69] == pytest.approx(0.70)
    np.testing.assert_allclose(rec.acc()[69], acc[71])


def test_nan_only_channel_named(tmp_path: Path) -> None:
    path = tmp_path / "nan.csv"
    path.write_text(
        "time_s,acc_x [g],acc_y [g],acc_z [g],gyr_x [dps],gyr_y [dps],gyr_z [dps]\n"
        "0,0,,1,0,0,0\n0.01,0,,1,0,0,0\n"
    )
    with pytest.raises(DataError, match="channel acc_y"):
        read_imu_csv(path)


def test_mixed_delimiters_name_line(tmp_path: Path) -> None:
    path = tmp_path / "mixed.csv"
    path.write_text(
        "time_s,acc_x [g],acc_y [g],acc_z [g],gyr_x [dps],gyr_y [dps],gyr_z [dps]\n"
        "0,0,0,1,0,0,0\n0.01,0,0,1,0,0,0\n0.02;0;0;1;0;0;0\n"
    )
    with pytest.raises(DataError, match=r"line 4.*mixed delimiters|mixed delimiters"):
        read_imu_csv(path)


def test_missing_axis_rejected(tmp_path: Path) -> None:
    path = tmp_path / "axis.csv"
    path.write_text("time_s,acc_x [g],acc_y [g],gyr_x [dps],gyr_y [dps],gyr_z [dps]\n0,0,0,0,0,0\n")
    with pytest.raises(DataError, match=r"acc needs x, y and z"):
        read_imu_csv(path)


def test_infinite_value_names_line_and_channel(tmp_path: Path) -> None:
    path = tmp_path / "inf.csv"
    path.write_text(
        "time_s,acc_x [g],acc_y [g],acc_z [g],gyr_x [dps],gyr_y [dps],gyr_z [dps]\n"
        "0,0,0,1,0,0,0\n0.01,0,0,1e308,0,0,0\n"
    )
    with pytest.raises(DataError, match="out of range") as info:
        read_imu_csv(path)
    assert info.value.where == "line 3, channel acc_z"


def test_axial_force_column_is_kept_in_newtons(tmp_path) -> None:
    """A pole logger's extra 'force' column (thesis ch. 5) is read with its declared unit."""
    import pytest
    from xcski.io import UnitError, read_imu_csv

    head = ("time [s],acc_x [g],acc_y [g],acc_z [g],gyr_x [deg/s],gyr_y [deg/s],gyr_z [deg/s],"
            "axial force [kN]\n")
    rows = "".join(f"{k / 100:.2f},0,0,1,0,0,0,{0.1 * k:.1f}\n" for k in range(20))
    path = tmp_path / "pole.csv"
    path.write_text(head + rows)
    rec = read_imu_csv(path)
    assert rec.channels[-1] == "force" and rec.units[-1] == "N"
    assert rec.channel("force")[5] == pytest.approx(500.0)  # 0.5 kN
    path.write_text(head.replace(" [kN]", "") + rows)
    with pytest.raises(UnitError, match="force"):
        read_imu_csv(path)
