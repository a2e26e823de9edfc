"""c3d reader (motion capture: Vicon Nexus, Qualisys…) on top of ``ezc3d``.

ezc3d is a C++ parser that trusts the header and parameter section; a file whose parameter section
lies (more points or frames than the bytes present, a parameter block count past the end) could make it
allocate or read far more than the file holds. So before ezc3d sees a file, :func:`validate_c3d` walks
the 512-byte header and the parameter section itself (C3D.org *The C3D File Format User Guide*, ch. 2-3:
header words, group/parameter records with signed name length, signed id, int16 offset to the next
record, type, dimensions) and checks that the data section the file declares fits in the file.
Only then is ezc3d asked to parse it.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from xcski.io._text import check_rate, check_size
from xcski.io.errors import CorruptFileError, DataError, LimitExceededError, ReadError, UnitError
from xcski.io.force_plates import PlateInput, compute_plates
from xcski.io.recording import C3DRecording, Event, ForcePlate

C3D_MAGIC = 0x50  # byte 2 of every c3d header
_PROCESSORS = {84: "intel", 85: "dec", 86: "mips"}
DEFAULT_MAX_BYTES = 1 << 30

_LENGTH = {
    "mm": 1e-3,
    "cm": 1e-2,
    "m": 1.0,
    "dm": 0.1,
    "meter": 1.0,
    "meters": 1.0,
    "metre": 1.0,
    "metres": 1.0,
    "mete": 1.0,  # Peak Performance: 'meters' cut to the 4-byte field of POINT:UNITS
    "millimeters": 1e-3,
    "millimetres": 1e-3,
}
_ANGLE = {"deg": math.pi / 180.0, "degree": math.pi / 180.0, "degrees": math.pi / 180.0, "rad": 1.0}
_FORCE = {"n": 1.0, "n/kg": 1.0, "kn": 1e3}
_MOMENT = {"nmm": 1e-3, "n.mm": 1e-3, "nm": 1.0, "n.m": 1.0, "nmm/kg": 1e-3, "nm/kg": 1.0, "n.mm/kg": 1e-3}
_POWER = {"w": 1.0, "w/kg": 1.0, "mw": 1e-3}
# analog channel units → (factor, SI unit)
_ANALOG_SI: dict[str, tuple[float, str]] = {
    "v": (1.0, "V"),
    "mv": (1e-3, "V"),
    "uv": (1e-6, "V"),
    "µv": (1e-6, "V"),
    "n": (1.0, "N"),
    "nmm": (1e-3, "N·m"),
    "n.mm": (1e-3, "N·m"),
    "nm": (1.0, "N·m"),
    "n.m": (1.0, "N·m"),
    "mm": (1e-3, "m"),
    "m": (1.0, "m"),
    "mm/s²": (1e-3, "m/s^2"),
    "mm/s^2": (1e-3, "m/s^2"),
    "m/s²": (1.0, "m/s^2"),
    "m/s^2": (1.0, "m/s^2"),
    "g": (9.80665, "m/s^2"),
    "deg/s": (math.pi / 180.0, "rad/s"),
    "rad/s": (1.0, "rad/s"),
    "deg": (math.pi / 180.0, "rad"),
    "rad": (1.0, "rad"),
    "rad/s**2": (1.0, "rad/s^2"),  # BKIN
    "rad/s^2": (1.0, "rad/s^2"),
    # spelled-out and old AMTI-style names (c3d.org sample set: sample01/02/08, 04/09, 15)
    "volts": (1.0, "V"),
    "newtons": (1.0, "N"),
    "nt": (1.0, "N"),
    "ntmm": (1e-3, "N·m"),
    "n-m": (1.0, "N·m"),
    "n-mm": (1e-3, "N·m"),
}


def _fix_text(s: str) -> str:
    """ezc3d hands undecodable bytes through as surrogates; c3d text is usually Latin-1 in that case."""
    try:
        text = s.encode("utf-8", "surrogateescape").decode("utf-8")
    except UnicodeDecodeError:
        text = s.encode("utf-8", "surrogateescape").decode("latin-1")
    return text.split("\x00", 1)[0].strip()


def _dec_float(b: bytes) -> float:
    # DEC (VAX F-floating): 16-bit words in the other order and an exponent bias of 128 with a 0.1f
    # mantissa, i.e. IEEE little-endian of the word-swapped bytes divided by 4.
    return struct.unpack("<f", b[2:4] + b[0:2])[0] / 4.0


class _Decoder:
    def __init__(self, processor: str) -> None:
        self.processor = processor
        self.endian = ">" if processor == "mips" else "<"

    def i16(self, b: bytes) -> int:
        return struct.unpack(self.endian + "h", b)[0]

    def u16(self, b: bytes) -> int:
        return struct.unpack(self.endian + "H", b)[0]

    def f32(self, b: bytes) -> float:
        if self.processor == "dec":
            return _dec_float(b)
        return struct.unpack(self.endian + "f", b)[0]


def validate_c3d(path: Path, max_bytes: int | None = None) -> dict[str, Any]:
    """Check header + parameter section against the file size; return the decoded essentials.

    Bounded: at most one pass over the parameter section (each record moves forward by ≥ 1 byte).
    """
    size = check_size(path, DEFAULT_MAX_BYTES if max_bytes is None else max_bytes)
    if size < 512:
        raise CorruptFileError(path, f"truncated c3d: {size} bytes, the header alone is 512", f"byte {size}")
    with open(path, "rb") as fh:
        header = fh.read(512)
        if header[1] != C3D_MAGIC:
            raise CorruptFileError(
                path, f"wrong magic number 0x{header[1]:02x} (a c3d file has 0x50)", "byte 1"
            )
        param_block = header[0]
        if param_block < 2:
            raise CorruptFileError(path, f"parameter section pointer {param_block} (must be ≥ 2)", "byte 0")
        p_off = (param_block - 1) * 512
        if p_off + 4 > size:
            raise CorruptFileError(path, f"parameter section at byte {p_off} is past the end", "byte 0")
        fh.seek(p_off)
        p_head = fh.read(4)
        n_blocks, proc_code = p_head[2], p_head[3]
        if proc_code not in _PROCESSORS:
            raise CorruptFileError(
                path, f"unknown processor type {proc_code} (84, 85 or 86)", f"byte {p_off + 3}"
            )
        h_data_start = struct.unpack((">" if proc_code == 86 else "<") + "H", header[16:18])[0]
        declared_end = p_off + 512 * n_blocks
        if declared_end > size:
            raise CorruptFileError(
                path,
                f"parameter section claims {n_blocks} blocks, ending at byte {declared_end}, past the end of "
                f"the {size}-byte file",
                f"byte {p_off + 2}",
            )
        # The block count is a hint, not a bound (C3D user guide ch. 3 leaves its use to readers): Peak
        # Performance and PhoeniX files declare fewer blocks than their records fill, Kistler BioWare and
        # rewritten files more than lie before the data. The records may run up to the data section the
        # header points at; where they really end is found by walking them.
        limit = declared_end
        if h_data_start > param_block:
            limit = max(limit, min((h_data_start - 1) * 512, size))
        fh.seek(p_off)
        section = fh.read(limit - p_off)
    dec = _Decoder(_PROCESSORS[proc_code])
    params, records_end = _walk_parameters(path, section, p_off, dec, declared_end - p_off)
    records_end += p_off
    repairs: list[str] = []
    if n_blocks == 0:
        repairs.append("the parameter section declares 0 blocks; the header gives points, scale and rate")
    elif records_end > declared_end:
        repairs.append(
            f"parameter section declares {n_blocks} blocks (to byte {declared_end}) but its records run to "
            f"byte {records_end}; read up to the last record"
        )

    def scalar(group: str, name: str) -> float | None:
        item = params.get((group, name))
        if item is None:
            return None
        ptype, _, data = item
        if ptype == 2 and len(data) >= 2:
            return float(dec.u16(data[:2]) if group != "POINT" or name != "SCALE" else dec.i16(data[:2]))
        if ptype == 4 and len(data) >= 4:
            return dec.f32(data[:4])
        if ptype == 1 and data:
            return float(data[0])
        return None

    h_points = dec.u16(header[2:4])
    h_analog_total = dec.u16(header[4:6])
    first = dec.u16(header[6:8])
    last = dec.u16(header[8:10])
    h_scale = dec.f32(header[12:16])
    h_data_start = dec.u16(header[16:18])
    h_analog_per_frame = dec.u16(header[18:20])
    h_rate = dec.f32(header[20:24])

    used = scalar("POINT", "USED")
    n_points = int(used if used is not None else h_points)
    scale = scalar("POINT", "SCALE")
    scale = h_scale if scale is None or not math.isfinite(scale) else scale
    if math.isfinite(h_scale) and h_scale != 0 and not math.isclose(abs(h_scale), abs(scale), rel_tol=1e-4):
        # the parameter wins (C3D user guide: the header copies it), but a coach should know (sample06)
        repairs.append(f"header scale {h_scale:.6g} disagrees with POINT:SCALE {scale:.6g}; POINT:SCALE used")
    rate = scalar("POINT", "RATE")
    rate = h_rate if rate is None else rate
    data_start = scalar("POINT", "DATA_START")
    data_start = int(data_start) if data_start else h_data_start
    n_analog = scalar("ANALOG", "USED")
    n_analog = int(n_analog) if n_analog is not None else (h_analog_total // max(h_analog_per_frame, 1))
    analog_rate = scalar("ANALOG", "RATE")
    n_frames = last - first + 1
    end_field = params.get(("TRIAL", "ACTUAL_END_FIELD"))
    start_field = params.get(("TRIAL", "ACTUAL_START_FIELD"))
    if end_field and start_field and len(end_field[2]) >= 4 and len(start_field[2]) >= 4:
        # frame numbers beyond 65535 are stored as two uint16 words (low, high)
        def _u32(b: bytes) -> int:
            return dec.u16(b[0:2]) + 65536 * dec.u16(b[2:4])

        n_frames = max(n_frames, _u32(end_field[2]) - _u32(start_field[2]) + 1)
    if n_frames <= 0:
        raise CorruptFileError(path, f"header frame range {first}..{last} is empty", "byte 6")
    if n_points > 0 or n_analog > 0:
        check_rate(path, rate, "parameter POINT:RATE", lo=1e-3, hi=1e6)
    per_frame_analog = h_analog_per_frame
    if analog_rate and rate and n_analog:
        check_rate(path, analog_rate, "parameter ANALOG:RATE", lo=1e-3, hi=1e7)
        per_frame_analog = max(per_frame_analog, round(analog_rate / rate))
    word = 4 if scale < 0 else 2
    bytes_per_frame = word * (4 * n_points + n_analog * per_frame_analog)
    d_off = (data_start - 1) * 512
    if data_start < 2 or d_off < max(records_end, p_off + 4):
        raise CorruptFileError(
            path,
            f"data section block {data_start} (byte {d_off}) overlaps the header/parameters, whose records "
            f"run to byte {records_end}",
            "parameter POINT:DATA_START",
        )
    if n_blocks and declared_end > d_off:
        repairs.append(
            f"parameter section declares {n_blocks} blocks (to byte {declared_end}) but the data starts at "
            f"block {data_start} (byte {d_off}); read the parameters up to the data"
        )
    need = d_off + n_frames * bytes_per_frame
    frames_expected = n_frames
    if need > size:
        # NDI Optotrak and interrupted recordings: the header promises more frames than were written.
        # ezc3d and py-c3d read the frames present; so do we, and say so in meta. A file without one
        # whole frame is a lie about its content, not a short recording.
        found = (size - d_off) // bytes_per_frame if bytes_per_frame and size > d_off else 0
        if found == 0:
            raise CorruptFileError(
                path,
                f"parameter section says {n_frames} frames × ({n_points} points, {n_analog} analog channels"
                f" × {per_frame_analog}) = {need} bytes, but the file has only {size}",
                f"byte {d_off}",
            )
        with open(path, "rb") as fh:
            fh.seek(d_off + found * bytes_per_frame)
            rest = fh.read()
        if rest.strip(b"\x00"):
            # a short recording ends at a whole frame (then zero padding); bytes of a partial frame mean
            # the file was cut in transfer or while being written
            raise CorruptFileError(
                path,
                f"file ends inside frame {found + 1} of the {frames_expected} frames the header declares: "
                f"it was cut short ({need} bytes expected, {size} present)",
                f"byte {size}",
            )
        n_frames = found - _padding_frames(path, size, d_off, found, bytes_per_frame)
        repairs.append(
            f"header declares {frames_expected} frames but the data section holds {n_frames} whole frames; "
            f"read the {n_frames}"
        )
    return {
        "size": size,
        "processor": dec.processor,
        "n_points": n_points,
        "n_analog": n_analog,
        "n_frames": n_frames,
        "frames_expected": frames_expected,
        "rate": rate,
        "storage": "float" if scale < 0 else "int16",
        "parameter_blocks": n_blocks,
        "repairs": repairs,
        "n_plates": int(scalar("FORCE_PLATFORM", "USED") or 0),
        "n_rotations": int(scalar("ROTATION", "USED") or 0),
        "decoder": dec,
        "raw_parameters": params,
        "data_offset": d_off,
        "scale": scale,
        "analog_per_frame": h_analog_per_frame if h_analog_per_frame > 0 else per_frame_analog,
        "first_frame": first,
        "header_rate": h_rate,
    }


def _padding_frames(path: Path, size: int, d_off: int, found: int, bytes_per_frame: int) -> int:
    """How many of the ``found`` trailing frames are the zero bytes that fill the last 512-byte block.

    Only asked when the header promised more frames than the file holds: there the whole frames after
    the last written byte are block padding, not samples at the origin.
    """
    tail_start = max(d_off, size - 512)
    with open(path, "rb") as fh:
        fh.seek(tail_start)
        tail = fh.read(size - tail_start)
    last = tail_start + len(tail.rstrip(b"\x00"))  # one past the last non-zero byte
    first_padding = -(-(last - d_off) // bytes_per_frame)  # first frame wholly after it
    in_last_block = -(-(size - 512 - d_off) // bytes_per_frame)  # first frame starting in the last block
    return max(0, found - max(first_padding, in_last_block, 1))


def _walk_parameters(
    path: Path, section: bytes, p_off: int, dec: _Decoder, declared: int
) -> tuple[dict[tuple[str, str], tuple[int, tuple[int, ...], bytes]], int]:
    """Group and parameter records of ``section``, and the offset where the last record ends.

    Records are followed until a zero name length or group id, a zero offset to the next record, or
    the end of ``section``. A broken record inside the ``declared`` blocks is an error; one beyond them
    (where the bytes may be padding or data) ends the walk instead.
    """
    groups: dict[int, str] = {}
    pending: list[tuple[int, str, int, tuple[int, ...], bytes]] = []
    pos = 4
    end = len(section)
    records_end = pos
    while pos + 2 <= end:
        nchar = struct.unpack("b", section[pos : pos + 1])[0]
        gid = struct.unpack("b", section[pos + 1 : pos + 2])[0]
        if nchar == 0 or gid == 0:
            break
        try:
            rec_end, nxt, record = _record(path, section, p_off, dec, pos, nchar, gid)
        except CorruptFileError:
            if pos < declared:
                raise
            break
        records_end = max(records_end, rec_end)
        if isinstance(record, str):
            groups[-gid] = record
        else:
            pending.append(record)
        if nxt == 0:
            break
        new_pos = pos + 2 + abs(nchar) + nxt
        if new_pos <= pos:
            raise CorruptFileError(path, "parameter records point backwards (loop)", f"byte {p_off + pos}")
        pos = new_pos
    out: dict[tuple[str, str], tuple[int, tuple[int, ...], bytes]] = {}
    for gid, name, ptype, dims, data in pending:
        out.setdefault((groups.get(gid, f"#{gid}"), name), (ptype, dims, data))
    return out, records_end


def _record(
    path: Path, section: bytes, p_off: int, dec: _Decoder, pos: int, nchar: int, gid: int
) -> tuple[int, int, str | tuple[int, str, int, tuple[int, ...], bytes]]:
    """One record at ``pos``: (end of its values and description, offset to the next, group name or
    parameter tuple)."""
    end = len(section)
    q = pos + 2 + abs(nchar)
    if q + 2 > end:
        raise CorruptFileError(path, "parameter record runs past the section", f"byte {p_off + pos}")
    name = _text(section[pos + 2 : q]).upper()
    nxt = dec.i16(section[q : q + 2])
    if gid < 0:
        desc = q + 3 + section[q + 2] if q + 2 < end else q + 2
        return min(desc, end), nxt, name
    if q + 4 > end:
        raise CorruptFileError(path, f"parameter {name} truncated", f"byte {p_off + q}")
    ptype = struct.unpack("b", section[q + 2 : q + 3])[0]
    ndim = section[q + 3]
    if ptype not in (-1, 1, 2, 4):
        raise CorruptFileError(path, f"parameter {name} has unknown type {ptype}", f"byte {p_off + q + 2}")
    if ndim > 7:  # C3D user guide: at most 7 dimensions
        raise CorruptFileError(
            path, f"parameter {name} has {ndim} dimensions (at most 7)", f"byte {p_off + q + 3}"
        )
    if q + 4 + ndim > end:
        raise CorruptFileError(path, f"parameter {name} dimensions truncated", f"byte {p_off + q + 3}")
    dims = tuple(section[q + 4 : q + 4 + ndim])
    count = int(np.prod(dims)) if dims else 1
    nbytes = abs(ptype) * count
    d0 = q + 4 + ndim
    if d0 + nbytes > end:
        raise CorruptFileError(
            path,
            f"parameter {name} declares {nbytes} bytes of values, past the end of the parameter section",
            f"byte {p_off + q + 3}",
        )
    desc = d0 + nbytes + 1 + section[d0 + nbytes] if d0 + nbytes < end else d0 + nbytes
    return min(desc, end), nxt, (gid, name, ptype, dims, section[d0 : d0 + nbytes])


def _value(params: dict[str, Any], group: str, name: str, default: Any = None) -> Any:
    try:
        return params[group][name]["value"]
    except (KeyError, TypeError):
        return default


def _strings(params: dict[str, Any], group: str, name: str) -> list[str]:
    value = _value(params, group, name, [])
    if isinstance(value, str):
        return [_fix_text(value)]
    return [_fix_text(str(v)) for v in list(value)]


def _unit_factor(path: Path, table: dict[str, float], unit: str, what: str) -> float:
    key = unit.strip().lower().replace(" ", "").replace("·", ".")
    if key in table:
        return table[key]
    raise UnitError(
        path, f"unknown {what} unit {unit!r} (known: {', '.join(sorted(table))})", f"parameter {what}"
    )


def read_c3d(
    path: str | Path,
    *,
    force_plates: bool = True,
    engine: str = "numpy",
    isolate: bool = True,
    max_bytes: int | None = None,
    progress: Callable[[float, str], None] | None = None,
) -> C3DRecording:
    """Read a c3d trial: markers (m), model outputs (rad, N, N·m, W), analogs, force plates, events.

    ``engine="numpy"`` (default) decodes parameters and the data section here with one
    ``numpy.frombuffer`` (no C++ on untrusted bytes, ~5× faster than ezc3d on a thesis-size trial);
    ``engine="ezc3d"`` takes points and analogs from ezc3d. Force plates are computed here with numpy
    from the analog channels (:mod:`xcski.io.force_plates`, types 1-4) with either engine; a plate that
    cannot be computed is named in ``meta["force_platform_error"]``. ``isolate=False`` runs ezc3d in
    this process (saves a fork); use it only for files already read once with isolation.
    """
    path = Path(path)
    info = validate_c3d(path, max_bytes)
    if 4 * info["n_points"] + info["n_analog"] * info["analog_per_frame"] == 0:
        # nothing stored per frame: the frame count alone (up to 2^32 via TRIAL fields) would set the
        # size of the time axis, so an empty file could ask for gigabytes
        if info["n_rotations"] > 0:
            raise DataError(
                path,
                f"c3d holds only rotations (ROTATION:USED = {info['n_rotations']}); rotations are not "
                "supported",
                "parameter ROTATION:USED",
            )
        raise DataError(path, "c3d has neither points nor analog samples", "parameter POINT:USED")
    if progress:
        progress(0.1, "c3d header checked")
    if engine == "numpy":
        c3d = _decode(path, info)
    elif engine == "ezc3d":
        c3d = _ezc3d(path, False, isolate)
    else:
        raise ReadError(path, f"engine must be 'numpy' or 'ezc3d', not {engine!r}", "option engine")
    if progress:
        progress(0.6, "c3d parsed")
    params = c3d["parameters"]
    header = c3d["header"]
    rate = float(header["points"]["frame_rate"])
    pts = np.asarray(c3d["data"]["points"], dtype=np.float64)  # (4, n_points, n_frames)
    labels = _strings(params, "POINT", "LABELS")
    n_points = pts.shape[1]
    n_frames = pts.shape[2]
    labels2 = _strings(params, "POINT", "LABELS2")
    labels = (labels + labels2)[:n_points]
    labels += [f"point{i + 1}" for i in range(len(labels), n_points)]
    labels = [lab or f"point{i + 1}" for i, lab in enumerate(labels)]  # MotionMonitor: an all-NUL label
    if n_frames == 0 and n_points > 0:
        raise CorruptFileError(path, "c3d has points but no frames", "frame 0")

    length_unit = (_strings(params, "POINT", "UNITS") or ["mm"])[0] or "mm"
    length = _unit_factor(path, _LENGTH, length_unit, "POINT:UNITS")
    kinds: dict[str, tuple[str, float, str]] = {}
    for group_name, kind, table, default, si in (
        ("ANGLES", "angle", _ANGLE, "deg", "rad"),
        ("FORCES", "force", _FORCE, "N", "N"),
        ("MOMENTS", "moment", _MOMENT, "Nmm", "N·m"),
        ("POWERS", "power", _POWER, "W", "W"),
    ):
        names = _strings(params, "POINT", group_name)
        if not names:
            continue
        unit_name = (_strings(params, "POINT", f"{group_name[:-1]}_UNITS") or [default])[0] or default
        factor = _unit_factor(path, table, unit_name, f"POINT:{group_name[:-1]}_UNITS")
        suffix = "/kg" if unit_name.strip().lower().endswith("/kg") else ""
        for n in names:
            kinds.setdefault(n, (kind, factor, si + suffix))
    for n in _strings(params, "POINT", "MODELED_MARKERS"):
        kinds.setdefault(n, ("modeled_marker", length, "m"))

    factors = np.empty(n_points)
    point_types: list[str] = []
    point_units: list[str] = []
    for i, lab in enumerate(labels):
        kind, factor, unit = kinds.get(lab, ("marker", length, "m"))
        factors[i] = factor
        point_types.append(kind)
        point_units.append(unit)
    residual = np.asarray(c3d["data"]["meta_points"]["residuals"], dtype=np.float64)[0].T  # (n_frames, n_pts)
    xyz = np.transpose(pts[:3], (2, 1, 0)) * factors[None, :, None]  # (n_frames, n_points, 3)
    # c3d convention: a negative residual marks an invalid sample; ezc3d also hands those out as NaN
    occluded = (residual < 0) | np.isnan(xyz).any(axis=2)
    xyz[occluded] = np.nan
    residual = np.where(occluded, np.nan, residual * length)
    first_frame = int(header["points"]["first_frame"])  # 0-based in ezc3d (c3d frame 1 ↔ t = 0)
    time = (first_frame + np.arange(n_frames)) / rate if rate > 0 else np.zeros(n_frames)

    analogs = np.asarray(c3d["data"]["analogs"], dtype=np.float64)
    analog = analogs[0].T if analogs.ndim == 3 and analogs.shape[1] else np.zeros((analogs.shape[-1], 0))
    analog_rate = float(header["analogs"]["frame_rate"]) if analog.shape[1] else 0.0
    a_labels = _strings(params, "ANALOG", "LABELS")
    a_labels = (a_labels + _strings(params, "ANALOG", "LABELS2"))[: analog.shape[1]]
    a_labels += [f"analog{i + 1}" for i in range(len(a_labels), analog.shape[1])]
    a_labels = [lab or f"analog{i + 1}" for i, lab in enumerate(a_labels)]
    a_units_raw = _strings(params, "ANALOG", "UNITS")[: analog.shape[1]]
    a_units_raw += [""] * (analog.shape[1] - len(a_units_raw))
    a_units: list[str] = []
    unconverted: dict[str, int] = {}
    a_factor = np.ones(analog.shape[1])
    for j, u in enumerate(a_units_raw):
        key = u.lower().replace(" ", "")
        if key in _ANALOG_SI:
            a_factor[j], si = _ANALOG_SI[key]
            a_units.append(si)
        else:
            a_units.append(u)
            unconverted[u] = unconverted.get(u, 0) + 1
    analog_declared = analog  # in the declared units: what FORCE_PLATFORM channels and CAL_MATRIX expect
    analog = analog * a_factor[None, :]
    a_first = int(header["analogs"]["first_frame"]) if analog.shape[1] else 0
    analog_time = (a_first + np.arange(analog.shape[0])) / analog_rate if analog_rate > 0 else np.zeros(0)

    events = _events(params)
    plates: tuple[ForcePlate, ...] = ()
    meta: dict[str, Any] = {
        "processor": info["processor"],
        "engine": engine,
        "storage": info["storage"],
        "first_frame": first_frame + 1,
        "point_units_declared": length_unit,
        "manufacturer": " ".join(
            _strings(params, "MANUFACTURER", "SOFTWARE") + _strings(params, "MANUFACTURER", "COMPANY")
        ),
        "subjects": _strings(params, "SUBJECTS", "NAMES"),
    }
    if info["repairs"]:
        meta["repairs"] = list(info["repairs"])  # what the reader corrected in a quirky file, in words
    if info["frames_expected"] != info["n_frames"]:
        meta["frames_expected"] = info["frames_expected"]
        meta["frames_found"] = info["n_frames"]
    if unconverted:
        meta["analog_units_not_si"] = unconverted  # declared unit → channel count, kept as declared
    if force_plates and info["n_plates"] > 0:
        plate_params = {k: v["value"] for k, v in params.get("FORCE_PLATFORM", {}).items()}
        plates, plate_errors = compute_plates(PlateInput(analog_declared, a_units_raw, plate_params, length))
        if plate_errors:  # never silently empty: each plate that could not be computed, and why
            meta["force_platform_error"] = "; ".join(plate_errors)
    if progress:
        progress(1.0, "c3d converted")
    return C3DRecording(
        kind="c3d",
        rate=rate,
        time=time,
        channels=tuple(f"{lab}.{a}" for lab in labels for a in "xyz"),
        units=tuple(u for u in point_units for _ in range(3)),
        data=xyz.reshape(n_frames, 3 * n_points),
        meta=meta,
        events=events,
        source=str(path),
        point_labels=tuple(labels),
        point_types=tuple(point_types),
        residuals=residual,
        analog_rate=analog_rate,
        analog_time=analog_time,
        analog_channels=tuple(a_labels),
        analog_units=tuple(a_units),
        analog=analog,
        force_plates=plates,
    )


def _events(params: dict[str, Any]) -> tuple[Event, ...]:
    times = _value(params, "EVENT", "TIMES")
    if times is None:
        return ()
    arr = np.asarray(times, dtype=np.float64)
    if arr.ndim == 1 and arr.size % 2 == 0:
        # Vicon Nexus may store the 2 × n array flat (one dimension of 2·n values); the memory order is
        # the same (minutes, seconds) pairs, so it reshapes in the c3d (Fortran) order
        arr = arr.reshape((2, arr.size // 2), order="F")
    if arr.ndim != 2 or arr.shape[0] != 2:
        return ()
    used = np.asarray(_value(params, "EVENT", "USED", [arr.shape[1]])).ravel()
    n = min(int(used[0]) if used.size else arr.shape[1], arr.shape[1])
    labels = _strings(params, "EVENT", "LABELS")
    contexts = _strings(params, "EVENT", "CONTEXTS")
    out = []
    for i in range(n):
        t = 60.0 * arr[0, i] + arr[1, i]  # EVENT:TIMES rows are (minutes, seconds)
        out.append(
            Event(
                time=round(float(t), 6),  # EVENT:TIMES are float32: keep the µs they resolve
                label=labels[i] if i < len(labels) else f"event{i + 1}",
                context=contexts[i] if i < len(contexts) else "",
            )
        )
    return tuple(sorted(out, key=lambda e: e.time))


def _param_value(dec: _Decoder, ptype: int, dims: tuple[int, ...], data: bytes) -> Any:
    """One parameter's value: strings for CHAR, arrays in the c3d (Fortran) dimension order otherwise."""
    if ptype == -1:
        width = dims[0] if len(dims) > 1 else len(data)
        items = [data[i : i + width] for i in range(0, len(data), width)] if width else []
        return [_text(b) for b in items] if len(dims) > 1 else [_text(data)]
    if ptype == 1:
        arr = np.frombuffer(data, dtype=np.int8).astype(np.int64)
    elif ptype == 2:
        arr = np.frombuffer(data, dtype=dec.endian + "i2").astype(np.int64)
    elif dec.processor == "dec":
        arr = _dec_floats(data).astype(np.float64)
    else:
        arr = np.frombuffer(data, dtype=dec.endian + "f4").astype(np.float64)
    if len(dims) > 1:
        return arr.reshape(dims, order="F")
    return arr


def _text(raw: bytes) -> str:
    """c3d strings are ASCII in practice; UTF-8 when valid, else Latin-1 (Vicon's raw 0xB2 in 'mm/s²').

    The user guide pads with spaces, but Motion Analysis (EVaRT, Cortex), OptiTrack Motive and
    MotionMonitor pad with NUL bytes as C strings do: a NUL ends the text.
    """
    raw = raw.split(b"\x00", 1)[0]
    try:
        return raw.decode("utf-8").strip()
    except UnicodeDecodeError:
        return raw.decode("latin-1").strip()


def _dec_floats(data: bytes) -> np.ndarray:
    # vectorised form of _dec_float: swap the two 16-bit words of each value, read IEEE LE, divide by 4
    words = np.frombuffer(data[: len(data) // 4 * 4], dtype="<u2").reshape(-1, 2)[:, ::-1].copy()
    return words.view("<f4").ravel() / np.float32(4.0)


def _decode(path: Path, info: dict[str, Any]) -> dict[str, Any]:
    """Decode parameters and the data section with numpy (one ``frombuffer`` over the whole section).

    Layout per frame (C3D user guide ch. 4): ``n_points × (x, y, z, residual word)`` then
    ``analog_per_frame × n_analog`` samples, as float32 when POINT:SCALE < 0, else int16 × scale.
    The residual word holds the camera mask (high byte) and the residual in units of |scale| (low
    byte); a negative word marks an invalid (occluded) sample. Analog values are
    ``(raw − ANALOG:OFFSET) · ANALOG:SCALE · ANALOG:GEN_SCALE``.
    """
    dec: _Decoder = info["decoder"]
    params: dict[str, dict[str, dict[str, Any]]] = {}
    for (group, name), (ptype, dims, data) in info["raw_parameters"].items():
        params.setdefault(group, {})[name] = {"value": _param_value(dec, ptype, dims, data)}
    n_pts, n_an, n_fr = info["n_points"], info["n_analog"], info["n_frames"]
    apf = info["analog_per_frame"] if n_an else 0
    is_float = info["scale"] < 0
    n_vals = 4 * n_pts + apf * n_an
    word = 4 if is_float else 2
    with open(path, "rb") as fh:
        fh.seek(info["data_offset"])
        buf = fh.read(n_fr * n_vals * word)
    if not is_float:
        block = np.frombuffer(buf, dtype=dec.endian + "i2")
    elif dec.processor == "dec":
        block = _dec_floats(buf)
    else:
        block = np.frombuffer(buf, dtype=dec.endian + "f4")
    block = block.reshape(n_fr, n_vals)
    pts = block[:, : 4 * n_pts].reshape(n_fr, n_pts, 4)
    scale = abs(info["scale"])
    w = pts[:, :, 3].astype(np.float64)
    # a float residual word holds an integer; anything non-finite or out of int16 range is invalid
    word4 = np.where(np.isfinite(w), np.clip(w, -1.0, 65535.0), -1.0).astype(np.int32)
    invalid = word4 < 0
    xyz = pts[:, :, :3].astype(np.float64) * (1.0 if is_float else scale)
    xyz[invalid] = np.nan
    residual = np.where(invalid, -1.0, (word4 & 0xFF) * scale)
    points = np.empty((4, n_pts, n_fr))
    points[:3] = np.transpose(xyz, (2, 1, 0))
    points[3] = 1.0
    analog_raw = block[:, 4 * n_pts :].reshape(n_fr * apf, n_an).astype(np.float64)
    if n_an:
        fmt = (_strings(params, "ANALOG", "FORMAT") or ["SIGNED"])[0].upper()
        if not is_float and fmt.startswith("UNSIGNED"):
            analog_raw = np.where(analog_raw < 0, analog_raw + 65536.0, analog_raw)
        offset_value = _value(params, "ANALOG", "OFFSET")
        offset = _per_channel(offset_value, n_an, 0.0)
        if fmt.startswith("UNSIGNED") and np.asarray(offset_value).dtype.kind == "i":
            # C3D user guide: with ANALOG:FORMAT UNSIGNED the offset words are unsigned too (32768 is
            # stored as the int16 word −32768); ezc3d's abs() is wrong for offsets such as 0x8010
            offset = np.where(offset < 0, offset + 65536.0, offset)
        a_scale = _per_channel(_value(params, "ANALOG", "SCALE"), n_an, 1.0)
        gen = np.asarray(_value(params, "ANALOG", "GEN_SCALE", [1.0]), dtype=np.float64).ravel()
        analog_raw = (analog_raw - offset) * a_scale * (float(gen[0]) if gen.size else 1.0)
    rate = float(info["rate"])
    first0 = int(info["first_frame"]) - 1
    return {
        "parameters": params,
        "header": {
            "points": {"frame_rate": rate, "first_frame": first0},
            "analogs": {"frame_rate": apf * rate, "first_frame": first0 * apf},
        },
        "data": {
            "points": points,
            "meta_points": {"residuals": np.transpose(residual, (1, 0))[None, :, :]},
            "analogs": analog_raw.T[None, :, :],
        },
    }


def _per_channel(value: Any, n: int, default: float) -> np.ndarray:
    arr = np.asarray(value if value is not None else [], dtype=np.float64).ravel()[:n]
    return np.concatenate([arr, np.full(n - arr.size, default)])


def _plain(path: str, extract_forceplat_data: bool) -> dict[str, Any]:
    """Run ezc3d and copy out what the reader uses as plain (picklable) numpy/list data."""
    import ezc3d  # imported here: the text readers must not pay for the C++ extension

    c3d = ezc3d.c3d(path, extract_forceplat_data=extract_forceplat_data)
    params = {
        g: {k: {"value": v["value"]} for k, v in grp.items() if k != "__METADATA__"}
        for g, grp in c3d["parameters"].items()
    }
    data: dict[str, Any] = {
        "points": np.asarray(c3d["data"]["points"]),
        "meta_points": {"residuals": np.asarray(c3d["data"]["meta_points"]["residuals"])},
        "analogs": np.asarray(c3d["data"]["analogs"]),
    }
    if extract_forceplat_data:
        data["platform"] = [dict(p) for p in c3d["data"]["platform"]]
    header = {k: dict(v) for k, v in c3d["header"].items() if k in ("points", "analogs")}
    return {"parameters": params, "header": header, "data": data}


def _child(conn: Any, path: str, extract_forceplat_data: bool, mem_limit: int) -> None:
    """Isolated ezc3d call: a crash or a runaway allocation ends this process, not the server."""
    import faulthandler

    faulthandler.disable()  # an expected crash here must not print the parent's stack dump
    try:
        import resource

        # the budget comes on top of what the forked process already maps (pyarrow and numpy
        # reserve large virtual ranges), otherwise a small limit fails every allocation
        with open("/proc/self/statm") as fh:
            current = int(fh.read().split()[0]) * resource.getpagesize()
        resource.setrlimit(resource.RLIMIT_AS, (current + mem_limit, current + mem_limit))
    except (ImportError, ValueError, OSError):
        pass
    try:
        conn.send(("ok", _plain(path, extract_forceplat_data)))
    except MemoryError:
        conn.send(("memory", "out of memory"))
    except BaseException as exc:  # noqa: BLE001 - reported to the parent as a parse failure
        conn.send(("error", f"{type(exc).__name__}: {exc}"))
    finally:
        conn.close()


def _ezc3d(path: Path, extract_forceplat_data: bool, isolate: bool = True) -> dict[str, Any]:
    """ezc3d's parse of ``path``. With ``isolate`` it runs in a forked child process.

    ezc3d is C++ and segfaults on some malformed parameter sections that pass the structural checks of
    :func:`validate_c3d` (found by the fuzz tests), so untrusted uploads are parsed in a child whose
    crash, time-out or memory blow-up becomes a :class:`CorruptFileError`.
    """
    if not isolate:
        try:
            return _plain(str(path), extract_forceplat_data)
        except MemoryError:
            raise LimitExceededError(path, "c3d content too large to load") from None
        except Exception as exc:  # noqa: BLE001 - foreign C++ parser: anything it throws is a bad file
            raise CorruptFileError(
                path, f"ezc3d could not parse the file: {exc}", "parameter section"
            ) from None
    import multiprocessing as mp

    import ezc3d  # noqa: F401 - loaded before forking so the child never imports under a lock

    size = path.stat().st_size
    ctx = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else mp.get_context("spawn")
    parent, child = ctx.Pipe(duplex=False)
    mem_limit = int(min(max(64 * size, 1 << 30), 8 << 30))  # ezc3d's objects take ~30× the file size
    proc = ctx.Process(target=_child, args=(child, str(path), extract_forceplat_data, mem_limit), daemon=True)
    try:
        proc.start()
    except (AssertionError, OSError):
        # daemonic workers (multiprocessing.Pool, some Dask set-ups) may not have children: parse in
        # this process instead; the structural checks of validate_c3d have already passed
        parent.close()
        child.close()
        return _ezc3d(path, extract_forceplat_data, isolate=False)
    child.close()
    timeout = 30.0 + size / 2e6  # generous: ezc3d parses ~20 MB/s on the 2-core CI machine
    try:
        if not parent.poll(timeout):
            raise LimitExceededError(path, f"c3d parse did not finish within {timeout:.0f} s")
        status, payload = parent.recv()
    except EOFError:
        proc.join(5)
        raise CorruptFileError(
            path,
            f"the c3d parser crashed on this file (exit code {proc.exitcode}): malformed parameter section",
            "parameter section",
        ) from None
    finally:
        parent.close()
        if proc.is_alive():
            proc.kill()
        proc.join(5)
    if status == "ok":
        return payload
    if status == "memory":
        raise LimitExceededError(path, "c3d content too large to load")
    raise CorruptFileError(path, f"ezc3d could not parse the file: {payload}", "parameter section")


def is_c3d(head: bytes) -> bool:
    """c3d magic: byte 2 is 0x50 and byte 1 points at the parameter block (≥ 2)."""
    return len(head) >= 2 and head[1] == C3D_MAGIC and head[0] >= 2


__all__ = ["ReadError", "read_c3d", "validate_c3d", "is_c3d"]
