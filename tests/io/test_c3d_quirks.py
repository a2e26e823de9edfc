"""Vendor quirks of issue #18, each in a file written by our own c3d writer (tests/io/helpers.py).

Expected values come from the numbers written and the C3D user guide's rules; py-c3d (an independent
reader) is asked where it implements the rule in question.
"""

from __future__ import annotations

import contextlib
import io
import math
import warnings
from pathlib import Path

import c3d as pyc3d
import ezc3d
import numpy as np
import pytest
from xcski.io import CorruptFileError, DataError, read_c3d

from .helpers import write_raw_c3d

RNG = np.random.default_rng(18)
POINTS = RNG.uniform(-1500.0, 1500.0, (30, 3, 3))  # (frames, points, xyz) mm
LABELS = ["LASI", "RASI", "LKNE"]


def _pyc3d_analog(path: Path) -> np.ndarray:
    with open(path, "rb") as fh, warnings.catch_warnings(), contextlib.redirect_stderr(io.StringIO()):
        warnings.simplefilter("ignore")
        frames = [a.T for _, _, a in pyc3d.Reader(fh).read_frames()]
    return np.concatenate(frames)


def test_unsigned_analog_offsets_are_unsigned_words(tmp_path: Path) -> None:
    """Item 1: ANALOG:FORMAT UNSIGNED → raw words and OFFSET words are both uint16 (0..65535)."""
    unsigned = RNG.integers(30000, 36000, (60, 2))  # a 16-bit ADC around mid-scale
    offsets = [32768, 0x8010]  # stored as the int16 words −32768 and −32752
    scales = [0.01, 0.002]
    path = tmp_path / "unsigned.c3d"
    write_raw_c3d(
        path,
        POINTS,
        LABELS,
        analog_raw=np.where(unsigned > 32767, unsigned - 65536, unsigned),
        analog_per_frame=2,
        analog_format="UNSIGNED",
        analog_offset=[o - 65536 for o in offsets],
        analog_scale=scales,
        integer=True,
    )
    rec = read_c3d(path)
    want = (unsigned - np.array(offsets)) * np.array(scales, dtype=np.float32)
    np.testing.assert_allclose(rec.analog, want, rtol=1e-6)
    assert np.abs(rec.analog).max() < 60.0  # volts near zero, not 65536 × scale away
    np.testing.assert_allclose(rec.analog, _pyc3d_analog(path), rtol=1e-6)


def test_signed_offsets_stay_signed(tmp_path: Path) -> None:
    raw = RNG.integers(-2000, 2000, (60, 2))
    path = tmp_path / "signed.c3d"
    write_raw_c3d(
        path, POINTS, LABELS, analog_raw=raw, analog_per_frame=2, analog_offset=[-20, 7], integer=True
    )
    np.testing.assert_allclose(read_c3d(path).analog, raw - np.array([-20, 7]))


def _events(times_min_s: list[tuple[float, float]]) -> dict[tuple[str, str], list[str] | np.ndarray]:
    return {
        ("EVENT", "USED"): np.array(len(times_min_s)),
        ("EVENT", "TIMES"): np.array(times_min_s, dtype=np.float32).T,  # (2, n): minutes, seconds
        ("EVENT", "LABELS"): ["Foot Strike", "Foot Off"] * (len(times_min_s) // 2),
        ("EVENT", "CONTEXTS"): ["Left"] * len(times_min_s),
    }


@pytest.mark.parametrize("flat", [False, True])
def test_event_times_stored_flat_are_read(tmp_path: Path, flat: bool) -> None:
    """Item 2: Nexus stores EVENT:TIMES as 2·n values in one dimension; the events must not vanish."""
    pairs = [(0.0, 0.05 + 0.02 * i) for i in range(12)]
    path = tmp_path / "events.c3d"
    write_raw_c3d(
        path, POINTS, LABELS, extra=_events(pairs), dims={("EVENT", "TIMES"): (24,)} if flat else None
    )
    if flat:  # the file really holds a 1-D parameter (ezc3d's view of it)
        assert np.asarray(ezc3d.c3d(str(path))["parameters"]["EVENT"]["TIMES"]["value"]).ndim == 1
    rec = read_c3d(path)
    assert len(rec.events) == 12
    np.testing.assert_allclose([e.time for e in rec.events], [np.float32(s) for _, s in pairs], atol=1e-6)
    assert [e.label for e in rec.events][:2] == ["Foot Strike", "Foot Off"]


def test_nul_padded_text(tmp_path: Path) -> None:
    """Item 4: Motion Analysis, Motive and MotionMonitor pad CHAR parameters with NUL bytes."""
    path = tmp_path / "nul.c3d"
    write_raw_c3d(
        path,
        POINTS,
        ["M1", "M22", "LKNE"],
        analog_raw=RNG.normal(size=(30, 1)),
        analog_units=["Rad"],
        pad=b"\x00",
        dims={("POINT", "UNITS"): (4,)},
    )
    assert b"mm\x00\x00" in path.read_bytes()
    rec = read_c3d(path)
    assert rec.point_labels == ("M1", "M22", "LKNE")
    assert rec.channels[:3] == ("M1.x", "M1.y", "M1.z")
    assert rec.meta["point_units_declared"] == "mm"
    np.testing.assert_allclose(rec.points, POINTS / 1000.0, rtol=1e-6)
    assert rec.analog_units == ("rad",)  # item 7: 'Rad' is radians


def test_block_count_too_small(tmp_path: Path) -> None:
    """Item 5 (Peak Performance, PhoeniX): records run past the declared blocks, up to DATA_START."""
    good, bad = tmp_path / "good.c3d", tmp_path / "small.c3d"
    labels = [f"marker_with_a_long_name_{i:02d}" for i in range(30)]  # a two-block parameter section
    pts = RNG.uniform(-1e3, 1e3, (10, 30, 3))
    write_raw_c3d(good, pts, labels)
    write_raw_c3d(bad, pts, labels, declared_blocks=1)
    ref, rec = read_c3d(good), read_c3d(bad)
    assert "repairs" not in ref.meta
    np.testing.assert_array_equal(rec.data, ref.data)
    assert rec.point_labels == tuple(labels)
    assert any("declares 1 blocks" in r and "records run to byte" in r for r in rec.meta["repairs"])


def test_block_count_too_large(tmp_path: Path) -> None:
    """Item 5 (Kistler BioWare, rewritten files): the declared blocks overlap the data section."""
    good, bad = tmp_path / "good.c3d", tmp_path / "large.c3d"
    pts = RNG.uniform(-1e3, 1e3, (300, 3, 3))
    write_raw_c3d(good, pts, LABELS)
    write_raw_c3d(bad, pts, LABELS, declared_blocks=5)
    rec = read_c3d(bad)
    np.testing.assert_array_equal(rec.data, read_c3d(good).data)
    assert any("declares 5 blocks" in r and "data starts at block 3" in r for r in rec.meta["repairs"])


def test_records_running_into_the_data_are_refused(tmp_path: Path) -> None:
    """sample18's defect: parameter records that overlap the data section cannot both be right."""
    path = tmp_path / "overlap.c3d"
    labels = [f"marker_with_a_long_name_{i:02d}" for i in range(30)]
    write_raw_c3d(path, RNG.uniform(-1e3, 1e3, (10, 30, 3)), labels)
    blob = bytearray(path.read_bytes())
    blob[16:18] = (3).to_bytes(2, "little")  # header: data at block 3, inside the 2-block parameters
    at = blob.index(b"DATA_START") + len(b"DATA_START") + 4  # next, type, ndim → value
    blob[at : at + 2] = (3).to_bytes(2, "little")
    path.write_bytes(bytes(blob))
    with pytest.raises(CorruptFileError, match=r"block 3 .*overlaps.*records run to byte"):
        read_c3d(path)


def test_header_frame_count_past_the_data(tmp_path: Path) -> None:
    """Item 6 (NDI Optotrak): the header says 1149 frames, 29 are present.

    ezc3d and py-c3d also read the zero bytes that fill the last block as 3 frames at the origin; we
    drop whole zero frames inside that padding (only when the header promised more than is there).
    """
    path = tmp_path / "short.c3d"
    write_raw_c3d(path, POINTS[:29], LABELS, header_frames=1149)
    rec = read_c3d(path)
    assert rec.n_frames == 29
    assert (rec.meta["frames_expected"], rec.meta["frames_found"]) == (1149, 29)
    np.testing.assert_allclose(rec.points, POINTS[:29] / 1000.0, rtol=1e-6)
    assert rec.summary()["meta"]["frames_found"] == 29  # stored with the trial and in the upload answer
    ref = np.transpose(ezc3d.c3d(str(path))["data"]["points"][:3], (2, 1, 0))
    assert ref.shape[0] == 32 and not ref[29:].any()  # 1392 data bytes padded to 1536: 3 frames of zeros
    np.testing.assert_allclose(rec.points * 1000.0, ref[:29], rtol=1e-6)


def test_rotation_only_file_names_rotations(tmp_path: Path) -> None:
    """Item 7: a file of ROTATION data only is refused for that reason, not as 'empty'."""
    path = tmp_path / "rot.c3d"
    write_raw_c3d(path, np.zeros((5, 0, 3)), [], extra={("ROTATION", "USED"): np.array(4)})
    with pytest.raises(DataError, match="rotations are not supported"):
        read_c3d(path)


def test_writer_agrees_with_ezc3d(tmp_path: Path) -> None:
    """The test writer itself, checked by an independent reader (float and integer storage)."""
    for integer in (False, True):
        path = tmp_path / f"w{integer}.c3d"
        write_raw_c3d(path, POINTS, LABELS, integer=integer)
        ref = ezc3d.c3d(str(path))
        got = np.transpose(ref["data"]["points"][:3], (2, 1, 0))
        np.testing.assert_allclose(got, POINTS, atol=0.05 + 1e-3 if integer else 1e-3)
        assert list(ref["parameters"]["POINT"]["LABELS"]["value"]) == LABELS
        assert math.isclose(ref["header"]["points"]["frame_rate"], 100.0)
