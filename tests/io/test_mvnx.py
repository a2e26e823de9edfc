"""MVNX reader: round trip through our writer, calibration frames, hardened XML, streaming memory."""

from __future__ import annotations

import tracemalloc
from pathlib import Path

import numpy as np
import pytest
from xcski.io import CorruptFileError, DataError, MVNXRecording, load, read_mvnx, write_mvnx

SEGMENTS = ["Pelvis", "L5", "RightUpperLeg", "RightLowerLeg", "RightFoot"]
JOINTS = ["jL5S1", "jRightHip", "jRightKnee", "jRightAnkle"]
SENSORS = ["Pelvis", "RightUpperLeg", "RightLowerLeg"]


def _quat_z(angle: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation by ``angle`` about z."""
    return np.stack([np.cos(angle / 2), 0 * angle, 0 * angle, np.sin(angle / 2)], axis=-1)


def make_mvnx(path: Path, n: int = 240, rate: float = 120.0) -> dict[str, np.ndarray]:
    t = np.arange(n) / rate
    knee = np.deg2rad(35.0) * (1 - np.cos(2 * np.pi * t))  # a gait-like knee flexion, rad
    angles = np.zeros((n, len(JOINTS), 3))
    angles[:, 2, 2] = knee  # ZXY: third value is the rotation about z = flexion/extension
    angles[:, 1, 0] = 0.1 * np.sin(2 * np.pi * t)
    heading = 0.3 * t[:, None] + np.zeros((n, len(SEGMENTS)))
    orientation = _quat_z(heading)
    position = np.zeros((n, len(SEGMENTS), 3))
    position[:, :, 0] = 1.2 * t[:, None]
    position[:, :, 2] = np.linspace(1.0, 0.05, len(SEGMENTS))[None, :]
    free = np.zeros((n, len(SENSORS), 3))
    free[:, :, 0] = np.sin(2 * np.pi * t)[:, None]
    calibration = {
        "identity": {
            "orientation": _quat_z(np.zeros(len(SEGMENTS))),
            "position": np.zeros((len(SEGMENTS), 3)),
        },
        "npose": {
            "orientation": _quat_z(np.full(len(SEGMENTS), 0.5)),
            "position": np.ones((len(SEGMENTS), 3)),
        },
    }
    write_mvnx(
        path,
        rate=rate,
        segments=SEGMENTS,
        joints=JOINTS,
        joint_angles=angles,
        orientation=orientation,
        position=position,
        sensors=SENSORS,
        free_acceleration=free,
        calibration=calibration,
    )
    return {"angles": angles, "orientation": orientation, "position": position, "free": free}


def test_round_trip_values_and_metadata(tmp_path: Path) -> None:
    path = tmp_path / "walk.mvnx"
    ref = make_mvnx(path)
    rec = load(path)
    assert isinstance(rec, MVNXRecording)
    assert (rec.kind, rec.rate, rec.n_frames) == ("mvnx", 120.0, 240)
    assert rec.segments == tuple(SEGMENTS) and rec.joints == tuple(JOINTS) and rec.sensors == tuple(SENSORS)
    np.testing.assert_allclose(rec.joint_angles, ref["angles"], atol=1e-6)  # written as 6-digit degrees
    np.testing.assert_allclose(rec.channel("jRightKnee.z"), ref["angles"][:, 2, 2], atol=1e-6)
    np.testing.assert_allclose(rec.orientation, ref["orientation"], atol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(rec.orientation, axis=2), 1.0, atol=1e-5)
    np.testing.assert_allclose(rec.position, ref["position"], atol=1e-6)
    np.testing.assert_allclose(rec.free_acceleration, ref["free"], atol=1e-6)
    np.testing.assert_allclose(rec.time, np.round(np.arange(240) / 120.0 * 1000) / 1000)
    s = rec.summary()
    assert s["calibration_frames"] == ["identity", "npose"]
    assert s["joint_count"] == 4 and s["segment_count"] == 5 and s["has_free_acceleration"]
    assert s["duration_s"] == pytest.approx(2.0)
    # calibration frames are separated from the motion: none of them is in the data
    np.testing.assert_allclose(rec.calibration["npose"]["position"], 1.0)


def test_billion_laughs_refused(tmp_path: Path) -> None:
    path = tmp_path / "lol.mvnx"
    ents = "".join(f'<!ENTITY l{i} "{f"&l{i - 1};" * 10}">' for i in range(1, 10))
    path.write_text(f'<?xml version="1.0"?><!DOCTYPE mvnx [<!ENTITY l0 "lol">{ents}]><mvnx>&l9;</mvnx>')
    with pytest.raises(CorruptFileError, match="refused"):
        load(path)


def test_external_entity_refused(tmp_path: Path) -> None:
    secret = tmp_path / "secret.txt"
    secret.write_text("password")
    path = tmp_path / "xxe.mvnx"
    path.write_text(
        f'<?xml version="1.0"?><!DOCTYPE mvnx [<!ENTITY x SYSTEM "file://{secret}">]><mvnx>&x;</mvnx>'
    )
    with pytest.raises(CorruptFileError, match="refused"):
        read_mvnx(path)


def test_truncated_xml_names_line(tmp_path: Path) -> None:
    path = tmp_path / "cut.mvnx"
    make_mvnx(path, n=50)
    text = path.read_text()
    path.write_text(text[: len(text) * 2 // 3])
    with pytest.raises(CorruptFileError, match=r"line \d+, column \d+"):
        read_mvnx(path)


def test_wrong_value_count_names_frame(tmp_path: Path) -> None:
    path = tmp_path / "count.mvnx"
    make_mvnx(path, n=30)
    lines = path.read_text().splitlines()
    k = next(i for i, line in enumerate(lines) if 'index="7"' in line)
    lines[k] = lines[k].replace("<jointAngle>", "<jointAngle>1 ", 1)
    path.write_text("\n".join(lines))
    with pytest.raises(DataError, match=r"frame 7.*jointAngle|jointAngle.*frame 7"):
        read_mvnx(path)


def test_non_numeric_value_names_frame(tmp_path: Path) -> None:
    path = tmp_path / "nan.mvnx"
    make_mvnx(path, n=30)
    text = path.read_text().replace(
        'index="3" type="normal"><orientation>', 'index="3" type="normal"><orientation>abc '
    )
    path.write_text(text)
    with pytest.raises(DataError, match="frame 3"):
        read_mvnx(path)


def test_other_xml_root_rejected(tmp_path: Path) -> None:
    path = tmp_path / "other.xml"
    path.write_text("<?xml version='1.0'?><gpx><trk/></gpx>")
    with pytest.raises(CorruptFileError, match="not <mvnx>"):
        read_mvnx(path)


def test_only_calibration_frames_is_an_error(tmp_path: Path) -> None:
    path = tmp_path / "calib.mvnx"
    write_mvnx(
        path,
        rate=60,
        segments=["Pelvis"],
        joints=[],
        joint_angles=np.zeros((0, 0, 3)),
        orientation=np.zeros((0, 1, 4)),
        position=np.zeros((0, 1, 3)),
        calibration={"tpose": {"orientation": np.array([[1.0, 0, 0, 0]]), "position": np.zeros((1, 3))}},
    )
    with pytest.raises(DataError, match="no normal"):
        read_mvnx(path)


def test_streaming_memory_stays_near_output_size(tmp_path: Path) -> None:
    """Peak traced memory while parsing < 3× the arrays returned (issue 3), on a ~2.5 MB file."""
    path = tmp_path / "long.mvnx"
    make_mvnx(path, n=6000)
    assert path.stat().st_size > 2e6
    tracemalloc.start()
    rec = read_mvnx(path)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    out = rec.data.nbytes + rec.orientation.nbytes + rec.position.nbytes + rec.time.nbytes
    out += rec.free_acceleration.nbytes if rec.free_acceleration is not None else 0
    assert peak < 3 * out, (peak, out)
    # the whole-tree (DOM) approach holds every element at once: streaming must stay below it
    from defusedxml.ElementTree import parse as dom_parse

    tracemalloc.start()
    tree = dom_parse(str(path))
    _, dom_peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    del tree
    assert peak < dom_peak, (peak, dom_peak)
