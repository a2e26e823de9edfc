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
from xcski.io.imu import looks_like_imu, read_imu_csv
from xcski.io.mvnx import is_mvnx, read_mvnx
from xcski.io.recording import KINDS, Recording

ACCEPTED = (
    "accepted formats: c3d (motion capture, binary), mvnx (Xsens MVN XML), imu_csv (CSV with acc/gyr "
    "columns), binding_force (text with left_f*/right_f* columns), button_log (time,state text)"
)

READERS: dict[str, Callable[..., Recording]] = {
    "c3d": read_c3d,
    "binding_force": read_binding_force,
    "mvnx": read_mvnx,
    "imu_csv": read_imu_csv,
    "button_log": read_button_log,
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
    names = ", ".join((layout.column_names or [])[:8]) or f"{layout.n_fields} unnamed columns"
    raise UnknownFormatError(
        path, f"text columns ({names}) match no known layout; {ACCEPTED}", f"line {layout.first_data_line}"
    )


def load(path: str | Path, kind: str | None = None, **options: Any) -> Recording:
    """Read any supported file: ``kind`` detected from content when None; options go to the reader."""
    path = Path(path)
    if kind is None:
        kind = detect_kind(path)
    if kind not in READERS:
        raise UnknownFormatError(path, f"unknown kind {kind!r}; kinds are {', '.join(KINDS)}", "option kind")
    try:
        return READERS[kind](path, **options)
    except TypeError as exc:
        # an option the reader does not take (from an API form field): a client error, not a crash
        if "unexpected keyword argument" in str(exc):
            raise ReadError(path, f"{kind} reader: {exc}", "options") from None
        raise
