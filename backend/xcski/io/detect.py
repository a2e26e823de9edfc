"""Kind detection from content (never from the file name) and the single entry point :func:`load`."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from xcski.io._text import HEAD_BYTES, check_size, read_head, sniff
from xcski.io.binding import looks_like_binding_force, read_binding_force
from xcski.io.button import looks_like_button_log, read_button_log
from xcski.io.c3d import is_c3d, read_c3d
from xcski.io.errors import ReadError, UnknownFormatError
from xcski.io.imu import looks_like_imu, names_line, read_imu_csv
from xcski.io.mvnx import is_mvnx, read_mvnx
from xcski.io.pole_force import looks_like_pole_force, read_pole_force
from xcski.io.recording import KINDS, Recording

ACCEPTED = (
    "accepted formats: c3d (motion capture, binary), mvnx (Xsens MVN XML), imu_csv (CSV with acc/gyr "
    "columns), binding_force (text with left_f*/right_f* columns), button_log (time,state text), "
    "pole_force (time and left/right or force [N] columns)"
)

READERS: dict[str, Callable[..., Recording]] = {
    "c3d": read_c3d,
    "binding_force": read_binding_force,
    "mvnx": read_mvnx,
    "imu_csv": read_imu_csv,
    "button_log": read_button_log,
    "pole_force": read_pole_force,
}
# generous outer bound for sniffing; each reader then applies its own limit
_DETECT_MAX_BYTES = 2_000_000_000 - 1


def detect_kind(path: str | Path) -> str:
    """One of :data:`KINDS`, from the file's first bytes; UnknownFormatError otherwise."""
    path = Path(path)
    check_size(path, _DETECT_MAX_BYTES)
    head = read_head(path, HEAD_BYTES)
    if is_c3d(head):
        return "c3d"
    stripped = head.lstrip(b"\xef\xbb\xbf \t\r\n")
    if stripped.startswith(b"<"):
        if is_mvnx(head):
            return "mvnx"
        raise UnknownFormatError(path, f"XML that is not MVNX; {ACCEPTED}", "byte 0")
    if b"\x00" in head:
        raise UnknownFormatError(path, f"binary content that is not c3d; {ACCEPTED}", f"byte {head.index(0)}")
    try:
        layout = sniff(path, head)
    except ReadError as exc:
        raise UnknownFormatError(
            path, f"not a recognised text layout ({exc.reason}); {ACCEPTED}", exc.where
        ) from None
    if looks_like_imu(layout):
        return "imu_csv"
    if looks_like_binding_force(layout):
        return "binding_force"
    if looks_like_button_log(layout):
        return "button_log"
    if looks_like_pole_force(layout):
        return "pole_force"
    names = ", ".join((layout.column_names or [])[:8]) or f"{layout.n_fields} unnamed columns"
    where = f"line {names_line(layout)}" if layout.name_rows else f"line {layout.first_data_line}"
    raise UnknownFormatError(path, f"text columns ({names}) match no known layout; {ACCEPTED}", where)


_NUMBER = "number"
_TEXT = "text"
_FLAG = "flag"
# option → kind of value, per reader (what an upload form or a CLI -o can send)
OPTIONS: dict[str, dict[str, str]] = {
    "c3d": {"force_plates": _FLAG, "engine": _TEXT, "isolate": _FLAG},
    "mvnx": {},
    "imu_csv": {
        "acc_unit": _TEXT,
        "gyro_unit": _TEXT,
        "mag_unit": _TEXT,
        "time_unit": _TEXT,
        "rate": _NUMBER,
        "columns": "columns",
        "repair_timestamps": _FLAG,
    },
    "binding_force": {
        "rate": _NUMBER,
        "unit": _TEXT,
        "time_unit": _TEXT,
        "calibration": "calibration",
        "columns": "columns",
    },
    "button_log": {"min_stable": _NUMBER, "time_unit": _TEXT, "repair_timestamps": _FLAG},
    "pole_force": {"rate": _NUMBER, "unit": _TEXT, "time_unit": _TEXT, "columns": "columns"},
}
_COMMON = {"max_bytes": "int", "progress": "callable"}


def _coerce(path: Path, kind: str, options: dict[str, Any]) -> dict[str, Any]:
    """Check option names and types; accept form-style strings ("204.8", "true") for numbers and flags."""
    allowed = {**OPTIONS[kind], **_COMMON}
    out: dict[str, Any] = {}
    for name, value in options.items():
        if name not in allowed:
            raise ReadError(
                path,
                f"{kind} reader takes no option {name!r}; options are {', '.join(sorted(allowed))}",
                "options",
            )
        want = allowed[name]
        if value is None:
            out[name] = None
            continue
        where = f"option {name}"
        if want == _NUMBER:
            try:
                out[name] = float(value)
            except (TypeError, ValueError):
                raise ReadError(path, f"{name}={value!r} is not a number", where) from None
        elif want == _FLAG:
            if isinstance(value, bool):
                out[name] = value
            elif isinstance(value, str) and value.lower() in ("true", "false", "1", "0", "yes", "no"):
                out[name] = value.lower() in ("true", "1", "yes")
            else:
                raise ReadError(path, f"{name}={value!r} is not true/false", where)
        elif want == _TEXT:
            if not isinstance(value, str):
                raise ReadError(path, f"{name}={value!r} must be text", where)
            out[name] = value
        elif want == "calibration":
            if not isinstance(value, dict):  # never a path: options come from the network
                raise ReadError(path, "calibration must be an object {channel: {gain, offset}}", where)
            out[name] = value
        elif want == "columns":
            if not isinstance(value, dict) or not all(isinstance(v, int) for v in value.values()):
                raise ReadError(path, "columns must map channel names to 0-based column numbers", where)
            out[name] = value
        elif want == "int":
            if not isinstance(value, int) or isinstance(value, bool):
                raise ReadError(path, f"{name} must be an integer", where)
            out[name] = value
        else:
            if not callable(value):
                raise ReadError(path, f"{name} must be callable", where)
            out[name] = value
    return out


def load(path: str | Path, kind: str | None = None, **options: Any) -> Recording:
    """Read any supported file: ``kind`` detected from content when None; options go to the reader.

    Options are checked against :data:`OPTIONS` first (unknown names and wrong types are a
    ReadError naming the option), so form fields from the upload API can be passed straight through.
    """
    path = Path(path)
    if kind is None:
        kind = detect_kind(path)
    if kind not in READERS:
        raise UnknownFormatError(path, f"unknown kind {kind!r}; kinds are {', '.join(KINDS)}", "option kind")
    return READERS[kind](path, **_coerce(path, kind, options))
