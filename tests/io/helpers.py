"""Builders for small files of every kind, written with independent tools (ezc3d for c3d)."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np


def write_small_c3d(
    path: Path,
    *,
    n_frames: int = 20,
    rate: float = 100.0,
    labels: tuple[str, ...] = ("LASI", "RASI", "LKNE", "LKneeAngles"),
    angles: tuple[str, ...] = ("LKneeAngles",),
    analog_ratio: int = 2,
    seed: int = 0,
) -> tuple[np.ndarray, np.ndarray]:
    """ezc3d-written c3d: markers in mm, one Plug-in-Gait-style angle point in degrees, 2 analogs.

    Returns (points in file units (3, n_points, n_frames), analogs (2, n_frames·ratio)).
    """
    import ezc3d

    rng = np.random.default_rng(seed)
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [rate]
    c["parameters"]["POINT"]["LABELS"]["value"] = list(labels)
    c["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    pts = np.zeros((4, len(labels), n_frames))
    pts[:3] = rng.uniform(-1500.0, 1500.0, (3, len(labels), n_frames))
    pts[3] = 1.0
    c["data"]["points"] = pts
    c.add_parameter("POINT", "ANGLES", list(angles))
    c.add_parameter("POINT", "ANGLE_UNITS", ["deg"])
    c["parameters"]["ANALOG"]["RATE"]["value"] = [rate * analog_ratio]
    c["parameters"]["ANALOG"]["LABELS"]["value"] = ["Fz1", "EMG1"]
    c["parameters"]["ANALOG"]["UNITS"]["value"] = ["N", "mV"]
    analogs = rng.normal(0.0, 1.0, (1, 2, n_frames * analog_ratio))
    c["data"]["analogs"] = analogs
    c.write(str(path))
    return pts[:3], analogs[0]


def find_parameter(blob: bytes, group: str, name: str) -> int:
    """Byte offset of the first value of ``group:name`` in a c3d (Intel) parameter section.

    Walks the records per the C3D user guide (signed name length, signed id, int16 next offset).
    """
    p_off = (blob[0] - 1) * 512
    pos = p_off + 4
    groups: dict[int, str] = {}
    records = []
    while True:
        nchar, gid = struct.unpack("bb", blob[pos : pos + 2])
        if nchar == 0:
            break
        n = abs(nchar)
        rec_name = blob[pos + 2 : pos + 2 + n].decode("latin-1")
        q = pos + 2 + n
        (nxt,) = struct.unpack("<h", blob[q : q + 2])
        if gid < 0:
            groups[-gid] = rec_name
        else:
            ndim = blob[q + 3]
            records.append((gid, rec_name, q + 4 + ndim))
        if nxt == 0:
            break
        pos = q + nxt
    for gid, rec_name, value_at in records:
        if groups.get(gid) == group and rec_name == name:
            return value_at
    raise KeyError(f"{group}:{name}")
