"""load / detect_kind / summary / export_csv / `xcski inspect` across all kinds and the example files."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from xcski.cli import main
from xcski.io import (
    KINDS,
    CorruptFileError,
    LimitExceededError,
    ReadError,
    UnknownFormatError,
    detect_kind,
    export_csv,
    load,
    read_calibration,
)

from ..conftest import REPO

EXAMPLES = REPO / "docs" / "examples"
EXPECTED_KIND = {
    "binding_force.txt": "binding_force",
    "binding_force_excel.csv": "binding_force",
    "binding_force_raw_volts.txt": "binding_force",
    "imu.csv": "imu_csv",
    "imu_yei.csv": "imu_csv",
    "button_log.csv": "button_log",
    "walk.mvnx": "mvnx",
    "markers.c3d": "c3d",
}
OPTIONS = {
    "binding_force_raw_volts.txt": {"calibration": read_calibration(EXAMPLES / "binding_calibration.yaml")}
}


@pytest.mark.parametrize("name", sorted(EXPECTED_KIND))
def test_every_documented_example_loads(name: str) -> None:
    path = EXAMPLES / name
    assert detect_kind(path) == EXPECTED_KIND[name]
    rec = load(path, **OPTIONS.get(name, {}))
    assert rec.kind == EXPECTED_KIND[name] and rec.n_frames > 0 and rec.rate > 0
    summary = rec.summary()
    again = json.loads(json.dumps(summary, allow_nan=False))  # strictly JSON (no NaN/inf, no numpy)
    assert again["kind"] == rec.kind and again["n_frames"] == rec.n_frames
    assert {"kind", "rate_hz", "n_frames", "duration_s", "channels", "events", "meta"} <= set(again)
    assert all(set(c) == {"name", "unit"} for c in again["channels"])


def test_raw_and_calibrated_examples_agree() -> None:
    cal = EXAMPLES / "binding_calibration.json"
    calibrated = load(EXAMPLES / "binding_force_raw_volts.txt", calibration=read_calibration(cal))
    reference = load(EXAMPLES / "binding_force.txt")
    np.testing.assert_allclose(calibrated.data, reference.data[: calibrated.n_frames], atol=1e-3)


def test_examples_are_in_si() -> None:
    imu = load(EXAMPLES / "imu.csv")
    assert np.linalg.norm(imu.acc(), axis=1).min() == pytest.approx(9.80665, abs=0.01)  # written as 1 g
    assert np.rad2deg(np.abs(imu.gyro()[:, 0]).max()) == pytest.approx(90.0, abs=0.5)
    assert np.abs(imu.mag()).max() == pytest.approx(45e-6)
    yei = load(EXAMPLES / "imu_yei.csv")
    np.testing.assert_allclose(yei.acc(), imu.acc()[:50], atol=1e-5)
    c3d = load(EXAMPLES / "markers.c3d")
    np.testing.assert_allclose(c3d.point("LKNE")[:, 2], 0.48)
    assert np.rad2deg(np.nanmax(c3d.point("LKneeAngles")[:, 0])) == pytest.approx(20.0, abs=0.1)


@pytest.mark.parametrize(
    ("folder", "name"),
    [
        ("opensim-core", "subject01_walk1_grf.mot"),
        ("opensim-core", "std_walking2_grfs.sto"),
        ("broad", "07_undisturbed_fast_rotation_B.hdf5"),
        ("gaitmap", "mocap_sample.csv"),
        ("gaitmap", "SOURCE.md"),
        ("kineticstoolkit", "pushrimkinetics_propulsion.csv"),
    ],
)
def test_other_formats_rejected_with_accepted_list(external_dir: Path, folder: str, name: str) -> None:
    with pytest.raises(UnknownFormatError, match="accepted formats: c3d") as info:
        load(external_dir / folder / name)
    assert str(external_dir / folder / name) in str(info.value)


def test_real_files_detected(external_dir: Path) -> None:
    for path in sorted(external_dir.glob("*/*.c3d")):
        assert detect_kind(path) == "c3d"
    assert detect_kind(external_dir / "gaitmap" / "imu_sample.csv") == "imu_csv"


def test_empty_and_missing_files(tmp_path: Path) -> None:
    empty = tmp_path / "empty.csv"
    empty.write_bytes(b"")
    with pytest.raises(CorruptFileError, match="empty"):
        load(empty)
    with pytest.raises(ReadError, match="cannot open"):
        load(tmp_path / "missing.c3d")
    with pytest.raises(ReadError, match="not a regular file"):
        load(tmp_path)


def test_two_gigabyte_text_rejected_without_reading(tmp_path: Path) -> None:
    path = tmp_path / "huge.csv"
    path.write_text(
        "time [s],acc_x [g],acc_y [g],acc_z [g],gyr_x [dps],gyr_y [dps],gyr_z [dps]\n"
        "0,0,0,1,0,0,0\n0.01,0,0,1,0,0,0\n"
    )
    with open(path, "r+b") as fh:
        fh.truncate(2 * 1024**3)
    with pytest.raises(LimitExceededError, match="over the"):
        load(path)
    with pytest.raises(LimitExceededError):
        load(path, kind="mvnx")


def test_unknown_kind_and_option_are_read_errors(tmp_path: Path) -> None:
    path = EXAMPLES / "imu.csv"
    with pytest.raises(UnknownFormatError, match="kinds are"):
        load(path, kind="gpx")
    with pytest.raises(ReadError, match="no option 'colour'; options are acc_unit"):
        load(path, colour="red")
    with pytest.raises(ReadError, match="not a number") as info:
        load(path, rate="fast")
    assert info.value.where == "option rate"
    with pytest.raises(ReadError, match="must be text"):
        load(path, acc_unit=9.81)
    with pytest.raises(ReadError, match="columns must map"):
        load(EXAMPLES / "binding_force.txt", columns="left")
    # form-style strings are accepted for numbers and flags
    rec = load(EXAMPLES / "button_log.csv", min_stable="0.03", repair_timestamps="false")
    assert rec.meta["min_stable_s"] == 0.03
    assert set(KINDS) == {"c3d", "binding_force", "mvnx", "imu_csv", "button_log", "pole_force"}


def test_binary_garbage_and_foreign_xml(tmp_path: Path) -> None:
    junk = tmp_path / "junk.bin"
    junk.write_bytes(bytes(range(256)) * 4)
    with pytest.raises(UnknownFormatError, match="binary"):
        load(junk)
    svg = tmp_path / "a.svg"
    svg.write_text('<?xml version="1.0"?><svg xmlns="http://www.w3.org/2000/svg"/>')
    with pytest.raises(UnknownFormatError, match="not MVNX"):
        load(svg)


ROUND_TRIP = ["imu.csv", "walk.mvnx", "markers.c3d", "button_log.csv", "binding_force.txt"]


@pytest.mark.parametrize("name", ROUND_TRIP)
def test_export_csv_round_trip(tmp_path: Path, name: str) -> None:
    rec = load(EXAMPLES / name)
    out = tmp_path / "out.csv"
    export_csv(rec, out)
    header = out.read_text().splitlines()[0].split(",")
    assert header[0] == "time [s]"
    assert header[1:] == [f"{c} [{u}]" for c, u in zip(rec.channels, rec.units, strict=True)]
    back = np.genfromtxt(out, delimiter=",", skip_header=1)  # an independent CSV parser
    back = back.reshape(rec.n_frames, -1)
    np.testing.assert_allclose(back[:, 0], rec.time)
    np.testing.assert_allclose(back[:, 1:], rec.data, equal_nan=True)


def test_export_c3d_analog_part(tmp_path: Path, external_dir: Path) -> None:
    rec = load(external_dir / "opensim-core" / "walking2.c3d")
    out = tmp_path / "analog.csv"
    export_csv(rec, out, part="analog")
    back = np.genfromtxt(out, delimiter=",", skip_header=1)
    assert back.shape == (9992, 13)
    np.testing.assert_allclose(back[:, 1:], rec.analog)
    with pytest.raises(ValueError, match="only for c3d"):
        export_csv(load(EXAMPLES / "imu.csv"), out, part="analog")


def test_cli_inspect_json(capsys: pytest.CaptureFixture[str], external_dir: Path) -> None:
    assert main(["inspect", str(external_dir / "pyomeca-ezc3d" / "Qualisys.c3d"), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert (out["kind"], out["rate_hz"], out["n_frames"], out["force_plate_count"]) == ("c3d", 200.0, 340, 2)
    assert [e["label"] for e in out["events"]] == ["LHS", "RTO", "RHS", "LTO", "LHS", "RTO", "RHS"]


def test_cli_inspect_options_and_errors(capsys: pytest.CaptureFixture[str], external_dir: Path) -> None:
    path = str(external_dir / "gaitmap" / "imu_sample.csv")
    assert main(["inspect", path]) == 1
    assert "acc_unit=" in capsys.readouterr().err
    code = main(["inspect", path, "-o", "rate=204.8", "-o", "acc_unit=m/s^2", "-o", "gyro_unit=deg/s"])
    assert code == 0
    text = capsys.readouterr().out
    assert "imu_csv, 204.8 Hz, 7928 frames" in text


@pytest.mark.parametrize("name", sorted(EXPECTED_KIND))
def test_progress_reaches_one(name: str) -> None:
    seen: list[tuple[float, str]] = []
    load(EXAMPLES / name, progress=lambda f, stage: seen.append((f, stage)), **OPTIONS.get(name, {}))
    fractions = [f for f, _ in seen]
    assert fractions and fractions[-1] == 1.0 and fractions == sorted(fractions)
    assert all(isinstance(stage, str) and stage for _, stage in seen)


def test_non_finite_timestamp_named(tmp_path: Path) -> None:
    path = tmp_path / "inf.csv"
    path.write_text("millis,state\n0,0\n10,1\ninf,1\n30,0\n")
    with pytest.raises(ReadError, match="non-finite") as info:
        load(path)
    assert info.value.where == "line 4"
