"""Every file of the c3d.org sample set (../shared/data/c3d-samples, see its SOURCE.md) against two
independent readers: ezc3d (C++) and py-c3d (the ``c3d`` package).

A file we read must agree with each reference that reads it (markers to 1e-6 m, analogs scaled the same
to 1e-6, labels and events equal); where a reference reads a file wrongly, the reason is listed in
``REFERENCE_DEFECTS`` and the test checks that the reference really differs, so the list cannot go stale.
A file we refuse must be one neither reference reads, and the refusal names the place.
"""

from __future__ import annotations

import contextlib
import io
import struct
import warnings
from pathlib import Path
from typing import Any

import c3d as pyc3d
import ezc3d
import numpy as np
import pytest
from xcski.io import C3DRecording, ReadError, read_c3d

from ..conftest import SHARED

SAMPLES = SHARED / "data" / "c3d-samples"
FILES = sorted(p.name for p in SAMPLES.glob("*") if p.suffix.lower() == ".c3d")

# declared unit → factor to SI, written out here (not imported) so the reader's table is checked
LENGTH = {"mm": 1e-3, "m": 1.0, "mete": 1.0}
ANALOG = {
    "v": 1.0, "volts": 1.0, "mv": 1e-3, "n": 1.0, "newtons": 1.0, "nt": 1.0, "ntmm": 1e-3, "nmm": 1e-3,
    "n.mm": 1e-3, "nm": 1.0, "n.m": 1.0, "n-m": 1.0, "rad": 1.0, "rad/s": 1.0, "deg/s": np.pi / 180,
    "rad/s**2": 1.0, "g": 9.80665, "mm": 1e-3, "m/s^2": 1.0, "mm/s^2": 1e-3,
}  # fmt: skip

# (file prefix, reference) → why that reference is not the one to agree with, and how it differs
REFERENCE_DEFECTS = {
    ("sample28", "ezc3d"): "BTS files: ezc3d finds no analog channels (ANALOG:USED is missing)",
    ("sample20", "ezc3d"): "PhaseSpace: no parameter section, ezc3d reads 0 frames",
}
# PhoeniX (sample13): py-c3d stops at the 3 declared parameter blocks and so misses ANALOG:GEN_SCALE = -1
# stored after them; its analogs are compared once multiplied by that GEN_SCALE, read from the raw bytes
GEN_SCALE_MISSED_BY_PYC3D = ("sample13",)


# ezc3d 1.7.2 spends ~55 s on each of these before refusing it ("The format is not standard ...
# iostream error"; measured on the 2-core CI machine), so the test takes that answer as known
EZC3D_REFUSES = ("sample18", "sample22")


def _ezc3d(path: Path) -> dict[str, Any] | None:
    if path.name.startswith(EZC3D_REFUSES):
        return None
    try:
        c = ezc3d.c3d(str(path))
    except Exception:  # noqa: BLE001 - a reference that cannot read the file is simply absent
        return None
    params = c["parameters"]
    labels = list(params["POINT"]["LABELS"]["value"]) + list(
        params["POINT"].get("LABELS2", {}).get("value", [])
    )
    units = params["ANALOG"].get("UNITS", {}).get("value", [])
    events = params.get("EVENT", {}).get("TIMES", {}).get("value")
    return {
        "points": np.transpose(c["data"]["points"][:3], (2, 1, 0)),  # (frames, points, xyz)
        "valid": ~np.isnan(np.transpose(c["data"]["points"][:3], (2, 1, 0))).any(axis=2),
        "analog": c["data"]["analogs"][0].T,
        "labels": labels,
        "analog_units": list(units),
        "point_units": params["POINT"].get("UNITS", {}).get("value", ["mm"]),
        "event_times": None if events is None else np.asarray(events, dtype=np.float64),
    }


def _pyc3d(path: Path) -> dict[str, Any] | None:
    with open(path, "rb") as fh, warnings.catch_warnings(), contextlib.redirect_stderr(io.StringIO()):
        warnings.simplefilter("ignore")
        try:
            reader = pyc3d.Reader(fh)
            frames = list(reader.read_frames())
        except Exception:  # noqa: BLE001 - as above
            return None
        pts = np.array([p for _, p, _ in frames])
        analog = [a.T for _, _, a in frames]
        units = reader.get("ANALOG:UNITS")
        point_units = reader.get("POINT:UNITS")
        return {
            "points": pts[:, :, :3].astype(np.float64),
            "valid": pts[:, :, 3] >= 0,
            "analog": np.concatenate(analog) if analog and analog[0].size else np.zeros((len(frames), 0)),
            "labels": [str(s) for s in reader.point_labels] if reader.get("POINT:LABELS") else [],
            "analog_units": [] if units is None else [str(s) for s in units.string_array],
            "point_units": ["mm"] if point_units is None else [point_units.string_value],
            "event_times": None,
        }


def _clean(text: str) -> str:
    return text.split("\x00", 1)[0].strip()


def _gen_scale_past_declared_blocks(path: Path) -> float:
    """ANALOG:GEN_SCALE walked from the raw records (Intel), past the block count py-c3d stops at."""
    blob = path.read_bytes()
    at = blob.index(b"GEN_SCALE") + len(b"GEN_SCALE") + 2 + 2  # offset to next, type, ndim = 0
    return float(struct.unpack("<f", blob[at : at + 4])[0])


def _compare(rec: C3DRecording, ref: dict[str, Any], path: Path, name: str) -> None:
    n = len(rec.point_labels)
    assert ref["points"].shape[:2] == (rec.n_frames, n)
    ref_labels = [_clean(s) for s in ref["labels"]][:n]
    ref_labels += [""] * (n - len(ref_labels))
    assert list(rec.point_labels) == [lab or f"point{i + 1}" for i, lab in enumerate(ref_labels)]
    length = LENGTH[_clean((list(ref["point_units"]) or ["mm"])[0]).lower() or "mm"]
    markers = [i for i, t in enumerate(rec.point_types) if t in ("marker", "modeled_marker")]
    valid = ref["valid"][:, markers]
    ours = rec.points[:, markers]
    np.testing.assert_array_equal(np.isnan(ours).any(axis=2), ~valid)
    np.testing.assert_allclose(ours[valid], ref["points"][:, markers][valid] * length, atol=1e-6, rtol=0)
    assert ref["analog"].shape[1] == rec.analog.shape[1]
    if rec.analog.size:
        assert ref["analog"].shape == rec.analog.shape
        units = [_clean(u).lower().replace(" ", "") for u in ref["analog_units"]][: rec.analog.shape[1]]
        units += [""] * (rec.analog.shape[1] - len(units))
        factor = np.array([ANALOG.get(u, 1.0) for u in units])
        want = ref["analog"] * factor
        if name.startswith(GEN_SCALE_MISSED_BY_PYC3D) and ref["who"] == "pyc3d":
            want = want * _gen_scale_past_declared_blocks(path)
        np.testing.assert_allclose(rec.analog, want, rtol=1e-6, atol=1e-9 * max(1.0, np.abs(want).max()))
    if ref["event_times"] is not None and ref["event_times"].size:
        times = ref["event_times"].reshape(2, -1, order="F")
        want_t = sorted(np.round(60.0 * times[0] + times[1], 6))
        assert [e.time for e in rec.events] == pytest.approx(want_t, abs=1e-6)


@pytest.mark.parametrize("name", FILES)
def test_sample_file_reads_like_the_references(name: str) -> None:
    path = SAMPLES / name
    refs = {"ezc3d": _ezc3d(path), "pyc3d": _pyc3d(path)}
    try:
        rec = read_c3d(path, force_plates=False)
    except ReadError as exc:
        assert all(r is None for r in refs.values()), f"{name}: refused ({exc}) but a reference reads it"
        assert exc.where and str(path) in str(exc)
        return
    compared = 0
    for who, ref in refs.items():
        if ref is None:
            continue
        ref["who"] = who
        defect = next(
            (why for (pre, w), why in REFERENCE_DEFECTS.items() if w == who and name.startswith(pre)), None
        )
        if defect is None:
            _compare(rec, ref, path, name)
            compared += 1
        else:  # the listed defect is real: the reference disagrees with the file's own content
            with pytest.raises(AssertionError):
                _compare(rec, ref, path, name)
    if name.startswith("sample06"):
        # neither reference reads this MIPS file (ezc3d: no MIPS; py-c3d: header scale ≠ POINT:SCALE)
        assert compared == 0 and any("POINT:SCALE" in r for r in rec.meta["repairs"])
    else:
        assert compared >= 1, f"{name}: no reference agreed"


def test_sample18_is_refused_with_the_place() -> None:
    with pytest.raises(ReadError, match=r"POINT:DATA_START.*overlaps the header/parameters"):
        read_c3d(SAMPLES / "sample18-bad_parameter_section.c3d")


@pytest.mark.parametrize(
    ("name", "repair"),
    [
        ("sample13-Dance.c3d", "declares 3 blocks"),
        ("sample15-FP1.C3D", "records run to byte 2591"),
        ("sample20-phasespace_sample.c3d", "0 blocks"),
        ("sample06-MACsample.c3d", "data starts at block 8"),
    ],
)
def test_repairs_are_reported(name: str, repair: str) -> None:
    rec = read_c3d(SAMPLES / name, force_plates=False)
    assert any(repair in r for r in rec.meta["repairs"])
    assert rec.summary()["meta"]["repairs"] == rec.meta["repairs"]


def test_nul_padded_vendors_read() -> None:
    """sample21 (Motion Analysis) and type-4a: 'mm\\x00\\x00'; sample24 (MotionMonitor): 'M1\\x00\\x00'."""
    for name in ("sample21-sample21.c3d", "sample10-type-4a.c3d"):
        assert read_c3d(SAMPLES / name, force_plates=False).meta["point_units_declared"] == "mm"
    rec = read_c3d(SAMPLES / "sample24-MotionMonitorC3D.c3d", force_plates=False)
    assert rec.point_labels[1:4] == ("M1", "M2", "M3") and not any("\x00" in c for c in rec.channels)
