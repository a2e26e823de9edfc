"""Force plates computed by our numpy code (xcski.io.force_plates) against ezc3d, closed-form loads and
the physics of a person standing (issue #18 item 3)."""

from __future__ import annotations

from pathlib import Path

import ezc3d
import numpy as np
import pytest
from xcski.io import read_c3d

from ..conftest import EXTERNAL, SHARED
from .helpers import write_raw_c3d

SAMPLES = SHARED / "data" / "c3d-samples"
# every file with plates that ezc3d reads (types 2, 3 and 4; ezc3d has no MIPS and misreads BTS type 1)
WITH_EZC3D = [
    SAMPLES / n
    for n in (
        "sample01-Eb015pi.c3d",
        "sample01-Eb015vr.c3d",
        "sample02-pc_int.c3d",
        "sample02-DEC_INT.C3D",
        "sample04-sub_labels.c3d",
        "sample08-TESTBPI.c3d",
        "sample09-PlugInC3D.c3d",
        "sample10-TYPE-2.C3D",
        "sample10-TYPE-4.C3D",
        "sample10-type-2a.c3d",
        "sample10-type-4a.c3d",
        "sample15-FP1.C3D",
        "sample21-sample21.c3d",
        "sample24-MotionMonitorC3D.c3d",
    )
] + [EXTERNAL / "kineticstoolkit" / "walk.c3d", EXTERNAL / "opensim-core" / "walking2.c3d"]
_MOMENT = {"nmm": 1e-3, "nm": 1.0, "nmete": 1.0}
_LENGTH = {"mm": 1e-3, "m": 1.0, "mete": 1.0}


@pytest.mark.parametrize("path", WITH_EZC3D, ids=lambda p: p.name)
def test_plates_match_ezc3d(path: Path) -> None:
    rec = read_c3d(path)
    ref = ezc3d.c3d(str(path), extract_forceplat_data=True)["data"]["platform"]
    assert len(rec.force_plates) == len(ref) > 0 and "force_platform_error" not in rec.meta
    for ours, theirs in zip(rec.force_plates, ref, strict=True):
        mom = _MOMENT[theirs["unit_moment"].lower().replace(" ", "").replace(".", "")]
        pos = _LENGTH[theirs["unit_position"].lower()]
        np.testing.assert_allclose(ours.force, theirs["force"].T, atol=1e-9)
        np.testing.assert_allclose(ours.moment, theirs["moment"].T * mom, atol=1e-9)
        np.testing.assert_allclose(ours.corners, theirs["corners"].T * pos, atol=1e-12)
        loaded = np.abs(ours.force[:, 2]) > 20.0  # COP is defined where the plate carries a load
        np.testing.assert_allclose(ours.cop[loaded], theirs["center_of_pressure"].T[loaded] * pos, atol=1e-9)
        np.testing.assert_allclose(ours.free_torque[loaded], theirs["Tz"].T[loaded] * mom, atol=1e-9)


@pytest.mark.parametrize("mips", ["sample01-Eb015si.c3d", "sample01-Eb015sr.c3d", "sample02-sgi_int.c3d"])
def test_mips_files_keep_their_plates(mips: str) -> None:
    """Item 7: the SGI/MIPS encodings of a trial give the plates of its Intel encoding."""
    intel = {"sample01-Eb015si.c3d": "sample01-Eb015pi.c3d", "sample01-Eb015sr.c3d": "sample01-Eb015pr.c3d"}
    ours = read_c3d(SAMPLES / mips).force_plates
    ref = read_c3d(SAMPLES / intel.get(mips, "sample02-pc_int.c3d")).force_plates
    assert len(ours) == len(ref) == 2
    for a, b in zip(ours, ref, strict=True):
        np.testing.assert_allclose(a.force, b.force, atol=1e-6)
        np.testing.assert_allclose(a.moment, b.moment, atol=1e-6)


@pytest.mark.parametrize("name", ["sample28-standing.C3D", "sample28-type1.C3D"])
def test_bts_type1_plate_holds_a_person(name: str) -> None:
    """Item 3: BTS type-1 plates (ezc3d: 0 samples) — weight on the plate, COP inside its corners."""
    rec = read_c3d(SAMPLES / name)
    (plate,) = rec.force_plates
    assert plate.plate_type == 1 and plate.force.shape == (rec.analog.shape[0], 3)
    load = np.linalg.norm(plate.force, axis=1)  # this BTS lab has y up: use the magnitude
    loaded = load > 100.0
    assert loaded.mean() > 0.1 and 300.0 < np.median(load[loaded]) < 1500.0  # a step or a stance; N
    lo, hi = plate.corners.min(axis=0), plate.corners.max(axis=0)
    cop = plate.cop[loaded]
    assert ((cop >= lo - 0.01) & (cop <= hi + 0.01)).all()  # on the plate, within 1 cm of its surface
    assert np.all(np.abs(plate.corners) < 5.0)  # metres from the lab origin, not hundreds of metres


def _plate_file(
    path: Path,
    ptype: int,
    channels: np.ndarray,
    origin: tuple[float, float, float],
    cal: np.ndarray | None = None,
) -> None:
    """A 600 × 400 mm plate centred at (1000, 500, 0) mm with ``channels`` raw. Its frame has x along
    the lab's x, y against the lab's y and z down into the plate, as force-plate makers define it."""
    n = channels.shape[0]
    corners = np.array([[1300, 300, 0], [700, 300, 0], [700, 700, 0], [1300, 700, 0]], dtype=np.float32).T
    extra: dict[tuple[str, str], list[str] | np.ndarray] = {
        ("FORCE_PLATFORM", "USED"): np.array(1),
        ("FORCE_PLATFORM", "TYPE"): np.array([ptype]),
        ("FORCE_PLATFORM", "CORNERS"): corners[:, :, None],
        ("FORCE_PLATFORM", "ORIGIN"): np.array(origin, dtype=np.float32)[:, None],
        ("FORCE_PLATFORM", "CHANNEL"): np.arange(1, channels.shape[1] + 1)[:, None],
    }
    if cal is not None:
        extra[("FORCE_PLATFORM", "CAL_MATRIX")] = cal.astype(np.float32)[:, :, None]
    units = (["N"] * 3 + ["Nmm"] * 3) if ptype in (2, 4) else (["N"] * 3 + ["mm", "mm", "Nmm"])
    write_raw_c3d(
        path,
        np.zeros((n, 1, 3)),
        ["M"],
        analog_raw=channels,
        analog_units=units if ptype != 3 else ["N"] * 8,
        extra=extra,
    )


def _lab(p_mm: np.ndarray) -> np.ndarray:
    """Plate-frame point (mm) → lab (m): x kept, y and z reversed, centre at (1.0, 0.5, 0)."""
    return p_mm * np.array([1e-3, -1e-3, -1e-3]) + np.array([1.0, 0.5, 0.0])


def _load(n: int) -> tuple[np.ndarray, np.ndarray]:
    """A vertical load of 700 N (plus some shear) pressing at known surface points (plate frame, mm)."""
    rng = np.random.default_rng(3)
    force = np.column_stack([rng.uniform(-50, 50, n), rng.uniform(-50, 50, n), np.full(n, 700.0)])
    point = np.column_stack([rng.uniform(-250, 250, n), rng.uniform(-150, 150, n), np.zeros(n)])
    return force, point


def test_type2_closed_form(tmp_path: Path) -> None:
    """Moments about a transducer 40 mm below the surface centre: M_o = (p − t) × F."""
    force, point = _load(20)
    o = np.array([0.0, 0.0, -40.0])  # ORIGIN: from the transducer up to the surface centre (z down)
    transducer = -o  # where the transducer sits, seen from the surface centre
    m_o = np.cross(point - transducer, force)  # N·mm
    path = tmp_path / "t2.c3d"
    _plate_file(path, 2, np.column_stack([force, m_o]), tuple(o))
    (plate,) = read_c3d(path).force_plates
    np.testing.assert_allclose(plate.cop, _lab(point), atol=1e-6)
    np.testing.assert_allclose(plate.force, force * [1, -1, -1], rtol=1e-6)
    np.testing.assert_allclose(plate.free_torque, 0.0, atol=1e-5)  # a pure push has no free torque


def test_type4_applies_the_calibration_matrix(tmp_path: Path) -> None:
    force, point = _load(20)
    transducer = np.array([0.0, 0.0, 40.0])
    loads = np.column_stack([force, np.cross(point - transducer, force)])
    cal = np.diag([2.0, 2.0, 5.0, 700.0, 700.0, 400.0]) + 0.01  # N/V, N·mm/V with small cross-talk
    volts = np.linalg.solve(cal, loads.T).T
    path = tmp_path / "t4.c3d"
    _plate_file(path, 4, volts, (0.0, 0.0, -40.0), cal)
    (plate,) = read_c3d(path).force_plates
    np.testing.assert_allclose(plate.force, force * [1, -1, -1], rtol=1e-4)
    np.testing.assert_allclose(plate.cop, _lab(point), atol=1e-5)


def test_type3_kistler_closed_form(tmp_path: Path) -> None:
    """Four sensors at (±a, ±b), 50 mm below the surface (Kistler: az0 = −50 mm, z down).

    The load F at surface point p has, about the sensor-plane centre s = (0, 0, 50), the moment
    (p − s) × F, so the vertical sensor shares centre on p + 50 mm · (Fx, Fy) / Fz; the reader must
    undo that shift (the Kistler COP formula) and find p.
    """
    force, point = _load(20)
    a, b, az0 = 210.0, 120.0, -50.0
    sensors = np.array([[a, b], [-a, b], [-a, -b], [a, -b]])  # Kistler numbering 1-4
    centre = point[:, :2] - az0 * force[:, :2] / force[:, 2:3]
    u = (centre[:, 0] + a) / (2 * a)  # bilinear shares put the vertical resultant at ``centre``
    v = (centre[:, 1] + b) / (2 * b)
    fz = np.column_stack([u * v, (1 - u) * v, (1 - u) * (1 - v), u * (1 - v)]) * force[:, 2:3]
    np.testing.assert_allclose(fz @ sensors, centre * force[:, 2:3])  # the shares are right
    channels = np.column_stack([force[:, 0] / 2, force[:, 0] / 2, force[:, 1] / 2, force[:, 1] / 2, fz])
    path = tmp_path / "t3.c3d"
    _plate_file(path, 3, channels, (a, b, az0))
    (plate,) = read_c3d(path).force_plates
    np.testing.assert_allclose(plate.cop, _lab(point), atol=1e-6)
    np.testing.assert_allclose(plate.force, force * [1, -1, -1], rtol=1e-6)


def test_type1_reads_cop_and_free_torque(tmp_path: Path) -> None:
    force, point = _load(20)
    tz = np.linspace(-2000.0, 2000.0, 20)  # N·mm
    path = tmp_path / "t1.c3d"
    _plate_file(path, 1, np.column_stack([force, point[:, 0], point[:, 1], tz]), (0.0, 0.0, 0.0))
    (plate,) = read_c3d(path).force_plates
    np.testing.assert_allclose(plate.cop, _lab(point), atol=1e-6)
    np.testing.assert_allclose(plate.free_torque[:, 2], -tz * 1e-3, rtol=1e-5)  # plate z is down


def test_a_plate_that_cannot_be_computed_is_named(tmp_path: Path) -> None:
    force, point = _load(10)
    path = tmp_path / "bad.c3d"
    _plate_file(path, 2, np.column_stack([force, np.cross(point, force)]), (0.0, 0.0, -40.0))
    blob = bytearray(path.read_bytes())
    at = blob.index(b"CHANNEL") + len(b"CHANNEL") + 2 + 2 + 2  # next, type, ndim, two dimensions
    blob[at : at + 2] = (9).to_bytes(2, "little")  # channel 9 of 6
    path.write_bytes(bytes(blob))
    rec = read_c3d(path)
    assert rec.force_plates == ()
    assert (
        "force plate 1" in rec.meta["force_platform_error"]
        and "analog channels" in rec.meta["force_platform_error"]
    )
    assert (
        "force plate 1" in rec.summary()["meta"]["force_platform_error"]
    )  # stored, and in the upload answer
