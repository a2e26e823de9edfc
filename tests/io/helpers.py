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


# --- a c3d writer of our own (struct + numpy), for files with the quirks real vendors produce ---------
# Layout from the C3D user guide (c3d.org): a 512-byte header of 16-bit words, a parameter section of
# group and parameter records (signed name length, signed group id, int16 offset to the next record,
# type, dimensions, values, description), then frames of points (x, y, z, residual word) and analogs.

ParamValue = list[str] | np.ndarray


def _record(name: str, gid: int, body: bytes) -> bytes:
    raw = name.encode("ascii")
    return struct.pack("<bb", len(raw), gid) + raw + struct.pack("<h", len(body) + 2) + body


def _param_body(value: ParamValue, pad: bytes, dims: tuple[int, ...] | None) -> bytes:
    if isinstance(value, list):  # CHAR array: (width, count), each item padded to the width
        width = dims[0] if dims else max([len(v) for v in value] + [1])
        data = b"".join(v.encode("latin-1").ljust(width, pad) for v in value)
        shape = dims if dims is not None else ((width, len(value)) if len(value) != 1 else (width,))
        return struct.pack("<bB", -1, len(shape)) + bytes(shape) + data + b"\x00"
    arr = np.asarray(value)
    if arr.dtype.kind == "f":
        ptype, data = 4, arr.astype("<f4").tobytes(order="F")
    else:
        ptype, data = 2, arr.astype("<i2").tobytes(order="F")
    shape = dims if dims is not None else (arr.shape if arr.ndim and arr.size != 1 else ())
    return struct.pack("<bB", ptype, len(shape)) + bytes(shape) + data + b"\x00"


def write_raw_c3d(
    path: Path,
    points_mm: np.ndarray,
    labels: list[str],
    *,
    rate: float = 100.0,
    analog_raw: np.ndarray | None = None,
    analog_per_frame: int = 1,
    analog_labels: list[str] | None = None,
    analog_units: list[str] | None = None,
    analog_format: str | None = None,
    analog_offset: list[int] | None = None,
    analog_scale: list[float] | None = None,
    integer: bool = False,
    point_scale: float = 0.1,
    point_units: str = "mm",
    pad: bytes = b" ",
    extra: dict[tuple[str, str], ParamValue] | None = None,
    dims: dict[tuple[str, str], tuple[int, ...]] | None = None,
    declared_blocks: int | None = None,
    spare_blocks: int = 0,
    header_frames: int | None = None,
) -> None:
    """Write ``points_mm`` (n_frames, n_points, 3) and ``analog_raw`` (n_frames·apf, n_analog; the stored
    words) as an Intel c3d. ``extra`` adds or replaces parameters; ``dims`` forces a parameter's
    dimensions (e.g. EVENT:TIMES stored 1-D); ``declared_blocks`` writes a wrong block count and
    ``spare_blocks`` leaves empty blocks before the data; ``header_frames`` lies about the frame count."""
    n_frames, n_pts, _ = points_mm.shape
    an = np.zeros((n_frames * analog_per_frame, 0)) if analog_raw is None else np.asarray(analog_raw)
    n_an = an.shape[1]
    scale = point_scale if integer else -abs(point_scale)
    params: dict[tuple[str, str], ParamValue] = {
        ("POINT", "USED"): np.array(n_pts),
        ("POINT", "SCALE"): np.array(scale, dtype=np.float32),
        ("POINT", "RATE"): np.array(rate, dtype=np.float32),
        ("POINT", "DATA_START"): np.array(0),  # patched below
        ("POINT", "FRAMES"): np.array(header_frames or n_frames),
        ("POINT", "LABELS"): labels,
        ("POINT", "UNITS"): [point_units],
        ("ANALOG", "USED"): np.array(n_an),
        ("ANALOG", "RATE"): np.array(rate * analog_per_frame, dtype=np.float32),
    }
    if n_an:
        params[("ANALOG", "LABELS")] = analog_labels or [f"A{i + 1}" for i in range(n_an)]
        params[("ANALOG", "UNITS")] = analog_units or ["V"] * n_an
        params[("ANALOG", "SCALE")] = np.array(analog_scale or [1.0] * n_an, dtype=np.float32)
        params[("ANALOG", "OFFSET")] = np.array(analog_offset or [0] * n_an).astype(np.int16)
        params[("ANALOG", "GEN_SCALE")] = np.array(1.0, dtype=np.float32)
        if analog_format is not None:
            params[("ANALOG", "FORMAT")] = [analog_format]
    params.update(extra or {})
    groups: dict[str, int] = {}
    for group, _ in params:
        groups.setdefault(group, len(groups) + 1)

    def section(data_start: int) -> bytes:
        params[("POINT", "DATA_START")] = np.array(data_start)
        out = b""
        for group, gid in groups.items():
            out += _record(group, -gid, b"\x00")
            for (g, name), value in params.items():
                if g == group:
                    out += _record(name, gid, _param_body(value, pad, (dims or {}).get((g, name))))
        return out + b"\x00\x00"  # a zero name length ends the records

    body = section(0)
    n_blocks = -(-(4 + len(body)) // 512)
    data_start = 2 + n_blocks + spare_blocks
    body = section(data_start)
    blocks = declared_blocks if declared_blocks is not None else n_blocks
    param_bytes = (bytes([1, 0x50, blocks, 84]) + body).ljust(512 * (n_blocks + spare_blocks), b"\x00")
    words = [0] * 256
    header = bytearray(512)
    header[0], header[1] = 2, 0x50
    for i, v in ((1, n_pts), (2, n_an * analog_per_frame), (3, 1), (4, header_frames or n_frames)):
        words[i] = v
    words[8], words[9] = data_start, analog_per_frame
    for i in range(1, 10):
        header[2 * i : 2 * i + 2] = struct.pack("<H", words[i])
    header[12:16] = struct.pack("<f", scale)
    header[20:24] = struct.pack("<f", rate)
    residual = np.zeros((n_frames, n_pts, 1))
    pts = np.concatenate([points_mm / (point_scale if integer else 1.0), residual], axis=2)
    frames = np.concatenate(
        [pts.reshape(n_frames, 4 * n_pts), an.reshape(n_frames, analog_per_frame * n_an)], axis=1
    )
    data = np.round(frames).astype("<i2").tobytes() if integer else frames.astype("<f4").tobytes()
    blob = bytes(header) + param_bytes + data
    path.write_bytes(blob + b"\x00" * (-len(blob) % 512))
