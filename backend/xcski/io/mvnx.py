"""Xsens MVN ``.mvnx`` reader (XML), streaming and hardened.

The file is read with ``defusedxml``'s ``iterparse`` with DTDs, entities and external references
forbidden, so a billion-laughs or XXE file is refused before any expansion happens. Each ``<frame>`` is
converted to numbers and then cleared from the tree, so memory holds only the output arrays (grown in
fixed-size blocks, concatenated once at the end: peak ≈ 2× the returned arrays) plus one frame.

Layout (MVN user manual, MVNX section): ``<mvnx><subject frameRate=…><segments><segment label=…>…
<sensors><sensor label=…>…<joints><joint label=…>…<frames><frame time=ms type=normal|identity|tpose|npose>
<orientation>`` (4 per segment, quaternion w x y z), ``<position>`` (3 per segment, m), ``<jointAngle>``
(3 per joint, degrees, Euler sequence ZXY, stored as the rotations about x, y, z),
``<sensorFreeAcceleration>`` (3 per sensor, m/s², gravity removed).
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

import numpy as np
from defusedxml import DefusedXmlException
from defusedxml.ElementTree import iterparse

from xcski.io._text import check_rate, check_size
from xcski.io.errors import CorruptFileError, DataError, LimitExceededError, ReadError
from xcski.io.recording import MVNXRecording

DEFAULT_MAX_BYTES = 2_000_000_000 - 1  # MVNX is verbose: 1 h of a full suit at 60 Hz is ~1.5 GB
_BLOCK = 2048
_DEG = math.pi / 180.0


class _Grow:
    """Append rows of a fixed width into preallocated blocks; one concatenation at the end."""

    def __init__(self, width: int) -> None:
        self.width = width
        self.blocks: list[np.ndarray] = []
        self.fill = _BLOCK

    def append(self, row: np.ndarray) -> None:
        if self.fill == _BLOCK:
            self.blocks.append(np.empty((_BLOCK, self.width)))
            self.fill = 0
        self.blocks[-1][self.fill] = row
        self.fill += 1

    def result(self) -> np.ndarray:
        if not self.blocks:
            return np.empty((0, self.width))
        self.blocks[-1] = self.blocks[-1][: self.fill]
        out = np.concatenate(self.blocks) if len(self.blocks) > 1 else self.blocks[0].copy()
        self.blocks = []
        return out


class _CountingReader:
    """File wrapper that exposes how many bytes the parser has pulled (for progress reports)."""

    def __init__(self, fh: IO[bytes]) -> None:
        self.fh = fh
        self.count = 0

    def read(self, n: int = -1) -> bytes:
        chunk = self.fh.read(n if n and n > 0 else 1 << 16)
        self.count += len(chunk)
        return chunk


def _local(tag: str) -> str:
    return tag.rsplit("}", 1)[-1]


def _numbers(path: Path, text: str | None, expected: int, what: str, frame: int) -> np.ndarray:
    try:
        values = np.array((text or "").split(), dtype=np.float64)
    except ValueError:
        bad = next((t for t in (text or "").split() if not _is_float(t)), "?")
        raise DataError(path, f"non-numeric value {bad[:40]!r} in <{what}>", f"frame {frame}") from None
    if values.size != expected:
        raise DataError(path, f"<{what}> has {values.size} values, expected {expected}", f"frame {frame}")
    return values


def _is_float(t: str) -> bool:
    try:
        float(t)
    except ValueError:
        return False
    return True


def read_mvnx(
    path: str | Path,
    *,
    max_bytes: int | None = None,
    progress: Callable[[float, str], None] | None = None,
) -> MVNXRecording:
    """Read an MVNX file: joint angles (rad), segment orientation/position, free acceleration, calibration."""
    path = Path(path)
    size = check_size(path, DEFAULT_MAX_BYTES if max_bytes is None else max_bytes)
    segments: list[str] = []
    joints: list[str] = []
    sensors: list[str] = []
    section = ""
    rate: float | None = None
    calibration: dict[str, dict[str, np.ndarray]] = {}
    grow: dict[str, _Grow] = {}
    times: list[float] = []
    n_frames = 0
    has_free_acc: bool | None = None
    frames_parent: ET.Element | None = None
    root_seen = False
    try:
        with open(path, "rb") as raw:
            reader = _CountingReader(raw)
            for event, elem in iterparse(reader, events=("start", "end"), forbid_dtd=True):
                tag = _local(elem.tag)
                if event == "start":
                    if not root_seen:
                        root_seen = True
                        if tag != "mvnx":
                            raise CorruptFileError(path, f"XML root is <{tag}>, not <mvnx>", "line 1")
                    if tag in ("segments", "joints", "sensors"):
                        section = tag
                    elif tag == "subject" and elem.get("frameRate"):
                        rate = _attr_float(path, elem, "frameRate")
                    elif tag == "frames":
                        frames_parent = elem
                        section = "frames"
                    continue
                # end events
                if tag == "segment" and section == "segments":
                    segments.append(elem.get("label", f"segment{len(segments) + 1}"))
                    elem.clear()
                elif tag == "joint" and section == "joints":
                    joints.append(elem.get("label", f"joint{len(joints) + 1}"))
                    elem.clear()
                elif tag == "sensor" and section == "sensors":
                    sensors.append(elem.get("label", f"sensor{len(sensors) + 1}"))
                    elem.clear()
                elif tag in ("segments", "joints", "sensors"):
                    section = ""
                elif tag == "frame":
                    kind = elem.get("type", "normal")
                    children = {_local(c.tag): c.text for c in elem}
                    nseg = len(segments)
                    if kind != "normal":
                        pose: dict[str, np.ndarray] = {}
                        if "orientation" in children:
                            q = _numbers(path, children["orientation"], 4 * nseg, "orientation", n_frames)
                            pose["orientation"] = q.reshape(nseg, 4)
                        if "position" in children:
                            p = _numbers(path, children["position"], 3 * nseg, "position", n_frames)
                            pose["position"] = p.reshape(nseg, 3)
                        calibration[kind] = pose
                    else:
                        if not grow:
                            if nseg == 0:
                                raise CorruptFileError(
                                    path, "frames before any <segment> definition", "frame 0"
                                )
                            grow = {
                                "orientation": _Grow(4 * nseg),
                                "position": _Grow(3 * nseg),
                                "jointAngle": _Grow(3 * len(joints)),
                            }
                            has_free_acc = "sensorFreeAcceleration" in children
                            if has_free_acc:
                                grow["sensorFreeAcceleration"] = _Grow(3 * len(sensors))
                        for name, g in grow.items():
                            if name not in children:
                                raise DataError(path, f"frame has no <{name}>", f"frame {n_frames}")
                            g.append(_numbers(path, children[name], g.width, name, n_frames))
                        t = elem.get("time")
                        times.append(_attr_float(path, elem, "time") / 1000.0 if t is not None else math.nan)
                        n_frames += 1
                        if progress and n_frames % 4096 == 0:
                            progress(min(reader.count / size, 0.99), "mvnx frames")
                    elem.clear()
                    if frames_parent is not None:
                        frames_parent.clear()  # drop the finished frame from the tree
                elif tag in ("comment", "securityCode", "points"):
                    elem.clear()
    except ReadError:
        raise
    except DefusedXmlException as exc:
        raise CorruptFileError(
            path, f"refused: the XML declares a DTD, entities or external references ({type(exc).__name__})"
        ) from None
    except ET.ParseError as exc:
        line, col = getattr(exc, "position", (0, 0))
        raise CorruptFileError(path, f"malformed XML: {exc}", f"line {line}, column {col}") from None
    except LookupError as exc:  # expat looks up the declared encoding ("ATF-8")
        raise CorruptFileError(path, f"unknown XML encoding: {exc}", "line 1") from None
    except UnicodeError as exc:
        raise CorruptFileError(path, f"text does not match its declared encoding: {exc}") from None
    except MemoryError:
        raise LimitExceededError(path, "MVNX content too large to load") from None
    except OSError as exc:
        raise ReadError(path, f"cannot read file: {exc}") from None
    except RecursionError:
        raise CorruptFileError(path, "XML nesting too deep") from None
    if not root_seen:
        raise CorruptFileError(path, "no XML root element", "byte 0")
    if n_frames == 0:
        raise DataError(path, "no normal (non-calibration) frames", "frame 0")
    time = np.asarray(times)
    if rate is None:
        if np.isnan(time).any() or n_frames < 2:
            raise DataError(path, "no frameRate attribute and no frame times", "frame 0")
        rate = 1.0 / float(np.median(np.diff(time)))
    rate = check_rate(path, rate, "attribute subject/@frameRate", hi=1e5)
    if np.isnan(time).any():
        time = np.arange(n_frames) / rate
    if n_frames > 1 and not (np.diff(time) > 0).all():
        k = int(np.flatnonzero(np.diff(time) <= 0)[0]) + 1
        raise DataError(path, "frame times do not increase", f"frame {k}")
    angles = grow["jointAngle"].result() * _DEG  # MVN stores degrees
    orientation = grow["orientation"].result().reshape(n_frames, len(segments), 4)
    position = grow["position"].result().reshape(n_frames, len(segments), 3)
    free = (
        grow["sensorFreeAcceleration"].result().reshape(n_frames, len(sensors), 3) if has_free_acc else None
    )
    if progress:
        progress(1.0, "mvnx done")
    meta: dict[str, Any] = {"frame_rate_declared": rate, "bytes": size}
    return MVNXRecording(
        kind="mvnx",
        rate=rate,
        time=time,
        channels=tuple(f"{j}.{a}" for j in joints for a in "xyz"),
        units=tuple("rad" for _ in range(3 * len(joints))),
        data=angles,
        meta=meta,
        source=str(path),
        segments=tuple(segments),
        joints=tuple(joints),
        sensors=tuple(sensors),
        orientation=orientation,
        position=position,
        free_acceleration=free,
        calibration=calibration,
    )


def _attr_float(path: Path, elem: ET.Element, name: str) -> float:
    value = elem.get(name, "")
    try:
        return float(value)
    except ValueError:
        raise DataError(
            path, f"attribute {name}={value[:40]!r} is not a number", f"<{_local(elem.tag)}>"
        ) from None


def write_mvnx(
    path: str | Path,
    *,
    rate: float,
    segments: list[str],
    joints: list[str],
    joint_angles: np.ndarray,
    orientation: np.ndarray,
    position: np.ndarray,
    sensors: list[str] | None = None,
    free_acceleration: np.ndarray | None = None,
    calibration: dict[str, dict[str, np.ndarray]] | None = None,
) -> None:
    """Write an MVNX file in MVN's layout. ``joint_angles`` (n, joints, 3) are in rad (written as degrees)."""
    n = joint_angles.shape[0]
    sensors = sensors or []
    ns = "http://www.xsens.com/mvn/mvnx"

    def fmt(values: np.ndarray) -> str:
        return " ".join(f"{v:.6g}" for v in np.asarray(values, dtype=np.float64).ravel())

    with open(path, "w", encoding="utf-8") as fh:
        fh.write('<?xml version="1.0" encoding="UTF-8" standalone="no" ?>\n')
        fh.write(f'<mvnx version="4" xmlns="{ns}">\n<comment>written by xcski</comment>\n')
        fh.write(f'<subject label="xcski" frameRate="{rate:g}" segmentCount="{len(segments)}">\n<segments>\n')
        for i, s in enumerate(segments):
            fh.write(f'<segment label="{s}" id="{i + 1}"><points></points></segment>\n')
        fh.write("</segments>\n<sensors>\n")
        for s in sensors:
            fh.write(f'<sensor label="{s}"/>\n')
        fh.write("</sensors>\n<joints>\n")
        for j in joints:
            fh.write(f'<joint label="{j}"><connector1>a</connector1><connector2>b</connector2></joint>\n')
        fh.write(f'</joints>\n<frames segmentCount="{len(segments)}" jointCount="{len(joints)}">\n')
        for kind, pose in (calibration or {}).items():
            fh.write(f'<frame time="0" type="{kind}"><orientation>{fmt(pose["orientation"])}</orientation>')
            fh.write(f"<position>{fmt(pose['position'])}</position></frame>\n")
        deg = np.asarray(joint_angles) / _DEG
        for k in range(n):
            ms = int(round(1000.0 * k / rate))
            fh.write(f'<frame time="{ms}" index="{k}" type="normal">')
            fh.write(
                f"<orientation>{fmt(orientation[k])}</orientation><position>{fmt(position[k])}</position>"
            )
            if free_acceleration is not None:
                fh.write(f"<sensorFreeAcceleration>{fmt(free_acceleration[k])}</sensorFreeAcceleration>")
            fh.write(f"<jointAngle>{fmt(deg[k])}</jointAngle></frame>\n")
        fh.write("</frames>\n</subject>\n</mvnx>\n")


def is_mvnx(head: bytes) -> bool:
    """True when the first element (after the declaration, comments and any DOCTYPE) is <mvnx>."""
    text = head[:4096].decode("utf-8", errors="replace").lstrip("\ufeff \t\r\n")
    text = re.sub(r"<\?.*?\?>|<!--.*?-->|<!DOCTYPE[^\[>]*(\[.*?\])?\s*>", "", text, flags=re.S)
    m = re.match(r"\s*<([A-Za-z_][\w.\-]*:)?([A-Za-z_][\w.\-]*)", text)
    return m is not None and m.group(2) == "mvnx"
