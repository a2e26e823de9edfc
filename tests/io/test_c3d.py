"""c3d reader on the real third-party files (metadata from SOURCE.md and ezc3d) and on written files."""

from __future__ import annotations

import math
import struct
from pathlib import Path

import ezc3d
import numpy as np
import pytest
from xcski.io import C3DRecording, CorruptFileError, LimitExceededError, ReadError, load, read_c3d

from ..conftest import REPO
from .helpers import find_parameter, write_small_c3d


@pytest.fixture(scope="module")
def walk(external_dir: Path) -> C3DRecording:
    return read_c3d(external_dir / "kineticstoolkit" / "walk.c3d")


@pytest.fixture(scope="module")
def walking2(external_dir: Path) -> C3DRecording:
    return read_c3d(external_dir / "opensim-core" / "walking2.c3d")


# (folder, file, labels, rate, frames, analog channels, analog rate, plates, events) from each SOURCE.md
REAL = [
    ("kineticstoolkit", "walk.c3d", 96, 100.0, 221, 248, 2000.0, 4, 8),
    ("opensim-core", "walking2.c3d", 44, 250.0, 1249, 12, 2000.0, 2, 0),
    ("pyomeca-ezc3d", "Vicon.c3d", 51, 100.0, 580, 38, 2000.0, 0, 0),
    ("pyomeca-ezc3d", "Qualisys.c3d", 55, 200.0, 340, 69, 2000.0, 2, 7),
]


@pytest.mark.parametrize(
    ("folder", "name", "n_labels", "rate", "frames", "n_analog", "a_rate", "plates", "events"), REAL
)
def test_real_c3d_metadata_matches_source_md(
    external_dir: Path,
    folder: str,
    name: str,
    n_labels: int,
    rate: float,
    frames: int,
    n_analog: int,
    a_rate: float,
    plates: int,
    events: int,
) -> None:
    rec = load(external_dir / folder / name)
    assert isinstance(rec, C3DRecording)
    s = rec.summary()
    assert (s["kind"], s["rate_hz"], s["n_frames"], s["point_count"]) == ("c3d", rate, frames, n_labels)
    assert s["duration_s"] == pytest.approx(frames / rate)
    assert (s["analog_count"], s["analog_rate_hz"]) == (n_analog, a_rate)
    assert s["analog_frames"] == frames * a_rate / rate
    assert s["force_plate_count"] == plates
    assert len(s["events"]) == events
    assert len(s["channels"]) == 3 * n_labels
    # the same numbers straight from ezc3d (independent of our conversion)
    ref = ezc3d.c3d(str(external_dir / folder / name))
    assert ref["header"]["points"]["frame_rate"] == rec.rate
    lengths = [i for i, t in enumerate(rec.point_types) if t in ("marker", "modeled_marker")]
    np.testing.assert_allclose(
        rec.points[:, lengths, :] * 1000.0, np.transpose(ref["data"]["points"][:3, lengths], (2, 1, 0))
    )


@pytest.mark.parametrize(("folder", "name"), [(f, n) for f, n, *_ in REAL])
def test_numpy_decoder_matches_ezc3d(external_dir: Path, folder: str, name: str) -> None:
    """Our data-section decoder against ezc3d's full parse of the same real file."""
    path = external_dir / folder / name
    ours = read_c3d(path, force_plates=False)
    ref = read_c3d(path, engine="ezc3d", force_plates=False)
    assert ours.meta["engine"] == "numpy" and ref.meta["engine"] == "ezc3d"
    assert (ours.channels, ours.units, ours.events) == (ref.channels, ref.units, ref.events)
    np.testing.assert_array_equal(np.isnan(ours.data), np.isnan(ref.data))
    np.testing.assert_allclose(ours.data, ref.data, rtol=1e-6, equal_nan=True)
    np.testing.assert_allclose(ours.analog, ref.analog, rtol=1e-5, atol=1e-9)
    assert (ours.analog_channels, ours.analog_units) == (ref.analog_channels, ref.analog_units)
    np.testing.assert_allclose(ours.time, ref.time)
    np.testing.assert_allclose(ours.analog_time, ref.analog_time)
    if name != "Qualisys.c3d":
        # ezc3d reports 0 for every Qualisys residual; the residual words hold 19–24 × |scale| ≈ 1.5 mm
        np.testing.assert_allclose(ours.residuals, ref.residuals, equal_nan=True)


def test_qualisys_residuals_follow_the_residual_word(external_dir: Path) -> None:
    rec = read_c3d(external_dir / "pyomeca-ezc3d" / "Qualisys.c3d", force_plates=False)
    blob = (external_dir / "pyomeca-ezc3d" / "Qualisys.c3d").read_bytes()
    start = (struct.unpack("<H", blob[16:18])[0] - 1) * 512  # header word 9: first data block
    (word,) = struct.unpack("<f", blob[start + 12 : start + 16])  # point 1, frame 1, 4th value
    scale = abs(struct.unpack("<f", blob[12:16])[0])
    assert rec.residuals[0, 0] == pytest.approx((int(word) & 0xFF) * scale / 1000.0)
    assert 0.5e-3 < np.nanmedian(rec.residuals) < 3e-3  # optical residuals are around a millimetre


def test_vicon_labels_and_nan_fraction(external_dir: Path) -> None:
    rec = read_c3d(external_dir / "pyomeca-ezc3d" / "Vicon.c3d")
    assert sum(lab.startswith("boite:") for lab in rec.point_labels) == 8
    assert sum(lab.startswith("Daphnee:") for lab in rec.point_labels) == 43
    assert 0.002 < np.isnan(rec.data).mean() < 0.03  # SOURCE.md: about 1 %
    assert set(rec.analog_units) == {"V"}


def test_walk_model_outputs_in_si(external_dir: Path, walk: C3DRecording) -> None:
    counts = walk.summary()["point_type_counts"]
    assert counts == {"marker": 54, "modeled_marker": 4, "angle": 14, "force": 10, "moment": 8, "power": 6}
    ref = ezc3d.c3d(str(external_dir / "kineticstoolkit" / "walk.c3d"))
    i = list(ref["parameters"]["POINT"]["LABELS"]["value"]).index("LKneeAngles")
    knee_deg = ref["data"]["points"][:3, i, :].T
    np.testing.assert_allclose(walk.point("LKneeAngles"), np.deg2rad(knee_deg))
    assert walk.units[3 * i] == "rad"
    j = walk.point_labels.index("LKneeMoment")
    assert walk.units[3 * j] == "N·m"
    # knee flexion during walking is tens of degrees, i.e. well under π rad
    assert 0.2 < np.nanmax(np.abs(walk.point("LKneeAngles")[:, 0])) < math.pi


def test_walk_events_and_analog_units(walk: C3DRecording) -> None:
    assert [e.label for e in walk.events].count("Foot Strike") == 4
    assert {e.context for e in walk.events} == {"Left", "Right"}
    times = [e.time for e in walk.events]
    assert min(times) == pytest.approx(1.66, abs=0.01) and max(times) == pytest.approx(3.50, abs=0.01)
    # events fall inside the recorded frames (time axis starts at ACTUAL_START_FIELD 153 → 1.52 s)
    assert walk.time[0] == pytest.approx(1.52) and walk.time[0] < min(times) < max(times) < walk.time[-1]
    acc = {
        u
        for c, u in zip(walk.analog_channels, walk.analog_units, strict=True)
        if " Acc." not in c and ".ACCX" in c
    }
    assert acc == {"m/s^2"}  # the raw 0xB2 byte in 'mm/s²' was decoded and converted to SI


def test_walk_force_plate_peaks_match_source(walk: C3DRecording) -> None:
    peaks = [np.nanmax(np.abs(p.force[:, 2])) for p in walk.force_plates]
    for got, want in zip(peaks, [988.0, 863.0, 0.0, 819.0], strict=True):
        assert got == pytest.approx(want, abs=5.0)


def _sto(path: Path) -> np.ndarray:
    lines = path.read_text().splitlines()
    start = next(i for i, line in enumerate(lines) if line.strip() == "endheader") + 2
    return np.loadtxt(lines[start:])


def test_walking2_force_plates_match_opensim_reference(external_dir: Path, walking2: C3DRecording) -> None:
    """OpenSim's own C3D adapter output for the same file (an independent implementation)."""
    grf = _sto(external_dir / "opensim-core" / "std_walking2_grfs.sto")
    cop = _sto(external_dir / "opensim-core" / "std_cop_walking2_grfs.sto")
    idx = np.round(grf[:, 0] * walking2.analog_rate).astype(int)
    keep = idx < walking2.analog.shape[0]
    idx = idx[keep]
    for k, plate in enumerate(walking2.force_plates):
        base = 1 + 9 * k
        np.testing.assert_allclose(plate.force[idx], grf[keep, base : base + 3], atol=1e-4)
        np.testing.assert_allclose(
            plate.moment[idx] * 1000.0, grf[keep, base + 6 : base + 9], atol=1e-2
        )  # N·mm
        np.testing.assert_allclose(plate.cop[idx, :2] * 1000.0, cop[keep, base + 3 : base + 5], atol=1e-3)
        np.testing.assert_allclose(plate.free_torque[idx, 2] * 1000.0, cop[keep, base + 8], atol=1e-2)


def test_written_c3d_converts_units(tmp_path: Path) -> None:
    path = tmp_path / "small.c3d"
    pts, analogs = write_small_c3d(path)
    rec = read_c3d(path)
    np.testing.assert_allclose(rec.point("LASI"), pts[:, 0, :].T / 1000.0, rtol=1e-6)  # mm → m
    np.testing.assert_allclose(rec.point("LKneeAngles"), np.deg2rad(pts[:, 3, :].T), rtol=1e-6)  # deg → rad
    assert rec.point_types == ("marker", "marker", "marker", "angle")
    np.testing.assert_allclose(rec.analog_channel("Fz1"), analogs[0], rtol=1e-6)
    np.testing.assert_allclose(rec.analog_channel("EMG1"), analogs[1] * 1e-3, rtol=1e-6)  # mV → V
    assert rec.analog_units == ("N", "V") and rec.analog_rate == 200.0
    np.testing.assert_allclose(np.diff(rec.time), 0.01)


def test_negative_residual_is_nan(tmp_path: Path) -> None:
    path = tmp_path / "gap.c3d"
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [100]
    c["parameters"]["POINT"]["LABELS"]["value"] = ["A", "B"]
    pts = np.ones((4, 2, 10))
    pts[:3, 1, 3:6] = np.nan  # ezc3d writes NaN points as residual −1 (occluded)
    c["data"]["points"] = pts
    c.write(str(path))
    rec = read_c3d(path)
    assert np.isnan(rec.point("B")[3:6]).all() and not np.isnan(rec.point("B")[:3]).any()
    assert np.isnan(rec.residuals[3:6, 1]).all()
    assert not np.isnan(rec.point("A")).any()


def test_wrong_magic_names_byte(tmp_path: Path) -> None:
    path = tmp_path / "bad.c3d"
    write_small_c3d(path)
    blob = bytearray(path.read_bytes())
    blob[1] = 0x51
    path.write_bytes(bytes(blob))
    with pytest.raises(CorruptFileError, match=r"byte 1.*magic"):
        read_c3d(path)


def test_truncated_c3d_rejected_before_ezc3d(tmp_path: Path) -> None:
    path = tmp_path / "cut.c3d"
    write_small_c3d(path, n_frames=200)
    blob = path.read_bytes()
    path.write_bytes(blob[: len(blob) // 2])
    with pytest.raises(CorruptFileError, match="frames"):
        read_c3d(path)
    path.write_bytes(blob[:300])
    with pytest.raises(CorruptFileError, match="truncated"):
        read_c3d(path)


def test_truncated_c3d_reads_the_whole_frames_present(tmp_path: Path) -> None:
    """Issue #18 item 6: a header promising more frames than were written reads the frames present
    (as ezc3d and py-c3d do) and says so, when the data stop at a whole frame; a file cut inside a
    frame, or without one whole frame, is still refused."""
    path = tmp_path / "cut.c3d"
    pts, _ = write_small_c3d(path, n_frames=200)
    blob = path.read_bytes()
    d_off = (struct.unpack("<H", blob[16:18])[0] - 1) * 512
    per_frame = 4 * (4 * 4 + 2 * 2)  # float32: 4 points × (x, y, z, residual) + 2 analogs × 2 samples
    path.write_bytes(blob[: d_off + 57 * per_frame + 10])
    with pytest.raises(CorruptFileError, match="ends inside frame 58 of the 200 frames"):
        read_c3d(path)
    path.write_bytes(blob[: d_off + 57 * per_frame])
    rec = read_c3d(path)
    assert rec.n_frames == 57 and rec.analog.shape == (114, 2)
    assert (rec.meta["frames_expected"], rec.meta["frames_found"]) == (200, 57)
    assert any("200 frames" in r for r in rec.meta["repairs"])
    np.testing.assert_allclose(rec.point("LASI"), pts[:, 0, :57].T / 1000.0, rtol=1e-6)
    path.write_bytes(blob[: d_off + per_frame - 1])
    with pytest.raises(CorruptFileError, match="frames"):
        read_c3d(path)
    path.write_bytes(blob[:300])
    with pytest.raises(CorruptFileError, match="truncated"):
        read_c3d(path)


@pytest.mark.parametrize(("group", "name", "value"), [("POINT", "USED", 30000), ("ANALOG", "USED", 4000)])
def test_lying_parameter_section(tmp_path: Path, group: str, name: str, value: int) -> None:
    path = tmp_path / "lie.c3d"
    write_small_c3d(path)
    blob = bytearray(path.read_bytes())
    at = find_parameter(bytes(blob), group, name)
    blob[at : at + 2] = struct.pack("<H", value)
    path.write_bytes(bytes(blob))
    with pytest.raises(CorruptFileError, match="but the file has only"):
        read_c3d(path)


def test_parameter_block_count_past_end(tmp_path: Path) -> None:
    path = tmp_path / "blocks.c3d"
    write_small_c3d(path)
    blob = bytearray(path.read_bytes())
    blob[(blob[0] - 1) * 512 + 2] = 250
    path.write_bytes(bytes(blob))
    with pytest.raises(CorruptFileError, match="250 blocks"):
        read_c3d(path)


def test_absurd_rate(tmp_path: Path) -> None:
    path = tmp_path / "rate.c3d"
    write_small_c3d(path)
    blob = bytearray(path.read_bytes())
    at = find_parameter(bytes(blob), "POINT", "RATE")
    blob[at : at + 4] = struct.pack("<f", 1e12)
    path.write_bytes(bytes(blob))
    with pytest.raises(LimitExceededError, match="absurd sampling rate"):
        read_c3d(path)


def test_two_gigabyte_file_rejected_quickly(tmp_path: Path) -> None:
    path = tmp_path / "huge.c3d"
    write_small_c3d(path)
    with open(path, "r+b") as fh:
        fh.truncate(2 * 1024**3)  # sparse: no disk used
    with pytest.raises(LimitExceededError, match="over the"):
        load(path)


@pytest.mark.parametrize("engine", ["numpy", "ezc3d"])
def test_crashing_parameter_section_is_a_read_error(tmp_path: Path, engine: str) -> None:
    """A label count that disagrees with POINT:USED passes the size check; the parse must still be safe."""
    path = tmp_path / "labels.c3d"
    write_small_c3d(path)
    blob = bytearray(path.read_bytes())
    at = find_parameter(bytes(blob), "POINT", "LABELS")
    # the dimension bytes precede the values: [type][ndim][dim0 = string length][dim1 = count]
    blob[at - 1] = 0  # zero labels while POINT:USED says 4
    path.write_bytes(bytes(blob))
    try:
        rec = read_c3d(path, engine=engine)
    except ReadError:
        return
    assert len(rec.point_labels) == 4  # if the engine copes, every point still has a label


def test_ezc3d_segfault_is_contained(tmp_path: Path) -> None:
    """A LABELS description length running into the next record segfaults ezc3d 1.7.2 (found by fuzzing).

    The forked child dies, the reader answers with a CorruptFileError and this process lives on; the
    default numpy decoder ignores descriptions and reads the markers.
    """
    blob = bytearray((REPO / "docs" / "examples" / "markers.c3d").read_bytes())
    at = find_parameter(bytes(blob), "POINT", "LABELS")
    desc_len = at + 3 * 11  # three 11-character labels, then the description length byte
    assert blob[desc_len] == 0
    blob[desc_len] = 155
    path = tmp_path / "desc.c3d"
    path.write_bytes(bytes(blob))
    assert read_c3d(path).point_labels == ("LKNE", "LANK", "LKneeAngles")
    try:
        rec = read_c3d(path, engine="ezc3d")
    except CorruptFileError as exc:
        assert "crashed" in str(exc) or "ezc3d could not parse" in str(exc)
    else:  # a later ezc3d may cope: then it must agree with the decoder
        assert rec.point_labels == ("LKNE", "LANK", "LKneeAngles")


def test_not_c3d_gets_read_error(tmp_path: Path) -> None:
    path = tmp_path / "x.c3d"
    path.write_bytes(b"hello")
    with pytest.raises(CorruptFileError):
        read_c3d(path)


def test_int16_storage_decoded_like_ezc3d(tmp_path: Path) -> None:
    """Integer c3d files (POINT:SCALE > 0): x·scale for coordinates, same residual word, raw analogs."""
    src = tmp_path / "float.c3d"
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [100]
    c["parameters"]["POINT"]["LABELS"]["value"] = ["A", "B"]
    rng = np.random.default_rng(3)
    pts = np.ones((4, 2, 12))
    pts[:3] = np.round(rng.uniform(-3000, 3000, (3, 2, 12))) / 10.0  # multiples of the 0.1 mm scale
    pts[:3, 1, 4] = np.nan
    c["data"]["points"] = pts
    c["parameters"]["ANALOG"]["RATE"]["value"] = [200]
    c["parameters"]["ANALOG"]["LABELS"]["value"] = ["Fz"]
    c["data"]["analogs"] = np.round(rng.uniform(-2000, 2000, (1, 1, 24)))
    c.write(str(src))
    blob = bytearray(src.read_bytes())
    d_off = (struct.unpack("<H", blob[16:18])[0] - 1) * 512
    n_vals = 2 * 4 + 2 * 1
    floats = (
        np.frombuffer(bytes(blob[d_off : d_off + 12 * n_vals * 4]), dtype="<f4").reshape(12, n_vals).copy()
    )
    ints = floats.copy()
    for p in range(2):
        ints[:, 4 * p : 4 * p + 3] = np.round(floats[:, 4 * p : 4 * p + 3] / 0.1)
        gap = np.isnan(floats[:, 4 * p : 4 * p + 3]).any(axis=1)
        ints[gap, 4 * p + 3] = -1  # an integer writer marks the occluded sample with a negative residual
    ints = np.nan_to_num(ints, nan=0.0).astype("<i2")
    blob[12:16] = struct.pack("<f", 0.1)  # header scale
    at = find_parameter(bytes(blob), "POINT", "SCALE")
    blob[at : at + 4] = struct.pack("<f", 0.1)
    int_path = tmp_path / "int.c3d"
    body = bytes(blob[:d_off]) + ints.tobytes()
    int_path.write_bytes(body + b"\x00" * (-len(body) % 512))
    ours = read_c3d(int_path)
    ref = read_c3d(int_path, engine="ezc3d")
    assert ours.meta["storage"] == "int16"
    np.testing.assert_allclose(ours.data, ref.data, equal_nan=True, rtol=1e-6)
    np.testing.assert_allclose(ours.point("A"), pts[:3, 0].T / 1000.0, rtol=1e-6)  # mm → m
    assert np.isnan(ours.point("B")[4]).all()
    np.testing.assert_allclose(ours.analog, ref.analog)


def test_file_without_points_or_analogs_rejected(tmp_path: Path) -> None:
    path = tmp_path / "empty.c3d"
    write_small_c3d(path)
    blob = bytearray(path.read_bytes())
    for group in ("POINT", "ANALOG"):
        at = find_parameter(bytes(blob), group, "USED")
        blob[at : at + 2] = struct.pack("<H", 0)
    path.write_bytes(bytes(blob))
    with pytest.raises(ReadError, match="neither points nor analog"):
        read_c3d(path)


def _read_in_daemon(path: str, queue: object) -> None:
    rec = read_c3d(path)
    queue.put(len(rec.force_plates))  # type: ignore[attr-defined]


def test_force_plates_from_a_daemonic_worker(external_dir: Path) -> None:
    """multiprocessing.Pool workers are daemonic and may not fork children: plates must still come."""
    import multiprocessing as mp

    ctx = mp.get_context("fork")
    queue = ctx.Queue()
    proc = ctx.Process(
        target=_read_in_daemon, args=(str(external_dir / "opensim-core" / "walking2.c3d"), queue)
    )
    proc.daemon = True
    proc.start()
    proc.join(120)
    assert proc.exitcode == 0
    assert queue.get(timeout=5) == 2
