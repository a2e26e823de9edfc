"""Typed results of the readers: frozen dataclasses of numpy arrays in SI units.

Every reader returns a :class:`Recording` (or a subclass with the kind's extra arrays). The common part
is what engines and the upload API rely on: ``kind``, ``rate`` (Hz), ``time`` (s), ``channels`` (names),
``units`` (one SI unit string per channel), ``data`` (``n_frames × n_channels``), ``meta`` (source
metadata) and ``events``. ``summary()`` is the JSON-serialisable view the API stores with a trial.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

KINDS: tuple[str, ...] = ("c3d", "binding_force", "mvnx", "imu_csv", "button_log", "pole_force")


def _readonly(arr: np.ndarray | None) -> None:
    if arr is not None:
        arr.flags.writeable = False


def _jsonable(value: Any) -> Any:
    """Convert numpy scalars/arrays and non-finite floats into plain JSON values."""
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, np.generic):
        return _jsonable(value.item())
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, str | int | bool) or value is None:
        return value
    return str(value)


@dataclass(frozen=True, kw_only=True)
class Event:
    """A labelled instant: c3d gait events, pole plant / lift from the contact button."""

    time: float  # s, on the recording's time axis
    label: str
    context: str = ""  # e.g. "Left" / "Right" for c3d events


@dataclass(frozen=True, kw_only=True)
class Recording:
    """One recording in SI units; ``data[:, j]`` is channel ``channels[j]`` in ``units[j]``."""

    kind: str
    rate: float
    time: np.ndarray
    channels: tuple[str, ...]
    units: tuple[str, ...]
    data: np.ndarray
    meta: dict[str, Any] = field(default_factory=dict)
    events: tuple[Event, ...] = ()
    source: str = ""

    def __post_init__(self) -> None:
        if self.data.ndim != 2 or self.data.shape[0] != self.time.shape[0]:
            raise ValueError(f"data shape {self.data.shape} does not match time length {self.time.shape}")
        if len(self.channels) != self.data.shape[1] or len(self.units) != self.data.shape[1]:
            raise ValueError("channels, units and data columns differ in number")
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, np.ndarray):
                _readonly(value)

    @property
    def n_frames(self) -> int:
        return int(self.time.shape[0])

    @property
    def duration(self) -> float:
        """Covered span in s: ``n_frames / rate`` (each sample stands for one sampling interval)."""
        return self.n_frames / self.rate if self.rate > 0 else 0.0

    def channel(self, name: str) -> np.ndarray:
        """One channel's samples by name (``KeyError`` naming the available ones otherwise)."""
        try:
            return self.data[:, self.channels.index(name)]
        except ValueError:
            raise KeyError(f"no channel {name!r}; channels are {', '.join(self.channels[:20])}") from None

    def _extras(self) -> dict[str, Any]:
        return {}

    def summary(self) -> dict[str, Any]:
        """JSON-serialisable metadata for the upload API and the coach's trial page."""
        out: dict[str, Any] = {
            "kind": self.kind,
            "source": Path(self.source).name if self.source else "",
            "rate_hz": float(self.rate),
            "n_frames": self.n_frames,
            "duration_s": float(self.duration),
            "start_s": float(self.time[0]) if self.n_frames else 0.0,
            "channels": [{"name": n, "unit": u} for n, u in zip(self.channels, self.units, strict=True)],
            "events": [{"time_s": e.time, "label": e.label, "context": e.context} for e in self.events],
        }
        out.update(self._extras())
        out["meta"] = self.meta
        return _jsonable(out)


@dataclass(frozen=True, kw_only=True)
class ForcePlate:
    """One force platform from a c3d FORCE_PLATFORM group, in the lab frame (SI units)."""

    index: int  # 0-based plate number
    plate_type: int
    corners: np.ndarray  # (4, 3) m
    origin: np.ndarray  # (3,) m, plate-frame vector from the plate centre to the sensor origin
    force: np.ndarray  # (n_analog, 3) N
    moment: np.ndarray  # (n_analog, 3) N·m about the plate centre
    cop: np.ndarray  # (n_analog, 3) m, centre of pressure
    free_torque: np.ndarray  # (n_analog, 3) N·m, torque about the vertical at the COP

    def __post_init__(self) -> None:
        for arr in (self.corners, self.origin, self.force, self.moment, self.cop, self.free_torque):
            _readonly(arr)


@dataclass(frozen=True, kw_only=True)
class C3DRecording(Recording):
    """c3d trial. ``data`` holds every POINT label as ``label.x/.y/.z`` at the point rate.

    Marker positions are in m, angle outputs (``LKneeAngles``…) in rad, forces N, moments N·m, powers W,
    as declared by POINT:UNITS / ANGLE_UNITS / FORCE_UNITS / MOMENT_UNITS / POWER_UNITS. Occluded samples
    (negative residual) are NaN. Analog channels keep their own rate and time axis.
    """

    point_labels: tuple[str, ...] = ()
    point_types: tuple[str, ...] = ()  # marker | angle | force | moment | power | modeled_marker
    residuals: np.ndarray | None = None  # (n_frames, n_points), NaN where occluded
    analog_rate: float = 0.0
    analog_time: np.ndarray = field(default_factory=lambda: np.zeros(0))
    analog_channels: tuple[str, ...] = ()
    analog_units: tuple[str, ...] = ()
    analog: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    force_plates: tuple[ForcePlate, ...] = ()

    @property
    def points(self) -> np.ndarray:
        """(n_frames, n_points, 3) view of ``data``."""
        return self.data.reshape(self.n_frames, len(self.point_labels), 3)

    def point(self, label: str) -> np.ndarray:
        """(n_frames, 3) trajectory of one POINT label."""
        try:
            return self.points[:, self.point_labels.index(label), :]
        except ValueError:
            raise KeyError(f"no point {label!r} in {Path(self.source).name}") from None

    def analog_channel(self, name: str) -> np.ndarray:
        try:
            return self.analog[:, self.analog_channels.index(name)]
        except ValueError:
            raise KeyError(f"no analog channel {name!r} in {Path(self.source).name}") from None

    def _extras(self) -> dict[str, Any]:
        counts = {t: self.point_types.count(t) for t in sorted(set(self.point_types))}
        return {
            "marker_count": counts.get("marker", 0),
            "point_count": len(self.point_labels),
            "point_type_counts": counts,
            "point_labels": list(self.point_labels),
            "nan_fraction": float(np.isnan(self.data).mean()) if self.data.size else 0.0,
            "analog_rate_hz": float(self.analog_rate),
            "analog_count": len(self.analog_channels),
            "analog_frames": int(self.analog.shape[0]),
            "analog_channels": [
                {"name": n, "unit": u} for n, u in zip(self.analog_channels, self.analog_units, strict=True)
            ],
            "force_plate_count": len(self.force_plates),
            "force_plates": [
                {
                    "index": p.index,
                    "type": p.plate_type,
                    "corners_m": p.corners,
                    "peak_vertical_force_n": float(np.nanmax(np.abs(p.force[:, 2]))) if p.force.size else 0.0,
                }
                for p in self.force_plates
            ],
        }


@dataclass(frozen=True, kw_only=True)
class MVNXRecording(Recording):
    """Xsens MVN trial. ``data`` holds the joint angles (rad) as ``joint.x/.y/.z``.

    MVN's ``jointAngle`` is an Euler decomposition in the ZXY sequence; the three stored values are the
    rotations about x, y and z (e.g. ``jRightKnee.z`` is knee flexion/extension).
    """

    segments: tuple[str, ...] = ()
    joints: tuple[str, ...] = ()
    sensors: tuple[str, ...] = ()
    orientation: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 4)))  # (n, seg, 4) w,x,y,z
    position: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 3)))  # (n, seg, 3) m
    free_acceleration: np.ndarray | None = None  # (n, sensors, 3) m/s², gravity removed
    calibration: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        super().__post_init__()
        for pose in self.calibration.values():
            for arr in pose.values():
                _readonly(arr)

    @property
    def joint_angles(self) -> np.ndarray:
        """(n_frames, n_joints, 3) rad."""
        return self.data.reshape(self.n_frames, len(self.joints), 3)

    def _extras(self) -> dict[str, Any]:
        return {
            "segment_count": len(self.segments),
            "segments": list(self.segments),
            "joint_count": len(self.joints),
            "joints": list(self.joints),
            "sensor_count": len(self.sensors),
            "has_free_acceleration": self.free_acceleration is not None,
            "calibration_frames": sorted(self.calibration),
        }


@dataclass(frozen=True, kw_only=True)
class IMURecording(Recording):
    """IMU CSV. Channels are ``[sensor/]acc_x…``, ``gyr_x…``, ``mag_x…`` in m/s², rad/s and T."""

    sensors: tuple[str, ...] = ("",)

    def _block(self, prefix: str, sensor: str | None) -> np.ndarray | None:
        if sensor is None:
            sensor = self.sensors[0]
        head = f"{sensor}/" if sensor else ""
        names = [f"{head}{prefix}_{a}" for a in "xyz"]
        if not all(n in self.channels for n in names):
            return None
        return np.stack([self.channel(n) for n in names], axis=1)

    def acc(self, sensor: str | None = None) -> np.ndarray:
        """(n, 3) specific force in m/s² for ``sensor`` (the first sensor by default)."""
        block = self._block("acc", sensor)
        if block is None:
            raise KeyError(self._lacks("accelerometer", "acc", sensor))
        return block

    def _lacks(self, what: str, prefix: str, sensor: str | None) -> str:
        name = Path(self.source).name or "this recording"
        head = f"{sensor}/" if sensor else ""
        signals = ", ".join(self.meta.get("signals", [])) or "none"
        return (
            f"no {what} in {name} (sensor {sensor!r}): it needs {head}{prefix}_x/y/z columns; the file "
            f"holds {signals}"
        )

    def gyro(self, sensor: str | None = None) -> np.ndarray:
        """(n, 3) angular rate in rad/s."""
        block = self._block("gyr", sensor)
        if block is None:
            raise KeyError(self._lacks("gyroscope (angular rate)", "gyr", sensor))
        return block

    def mag(self, sensor: str | None = None) -> np.ndarray | None:
        """(n, 3) magnetic field in T, or None when the file has no magnetometer."""
        return self._block("mag", sensor)

    def _extras(self) -> dict[str, Any]:
        return {"sensors": [s for s in self.sensors if s], "sensor_count": len(self.sensors)}


@dataclass(frozen=True, kw_only=True)
class BindingForceRecording(Recording):
    """Ski-binding force plates (thesis §2.5): per ski a 3-axis force in the binding frame, N."""

    def left(self) -> np.ndarray:
        return np.stack([self.channel(f"left_f{a}") for a in "xyz"], axis=1)

    def right(self) -> np.ndarray:
        return np.stack([self.channel(f"right_f{a}") for a in "xyz"], axis=1)

    def _extras(self) -> dict[str, Any]:
        return {"calibrated": bool(self.meta.get("calibration"))}


@dataclass(frozen=True, kw_only=True)
class ButtonLogRecording(Recording):
    """Pole contact button: ``data[:, 0]`` is the debounced 0/1 state; ``raw_state`` the logged one.

    Events are ``plant`` (0→1) and ``lift`` (1→0), time-stamped at the first sample of the stable run.
    """

    raw_state: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def plant_times(self) -> np.ndarray:
        return np.array([e.time for e in self.events if e.label == "plant"])

    @property
    def lift_times(self) -> np.ndarray:
        return np.array([e.time for e in self.events if e.label == "lift"])

    def _extras(self) -> dict[str, Any]:
        return {
            "plant_count": int(self.plant_times.size),
            "lift_count": int(self.lift_times.size),
            "bounces_removed": int(self.meta.get("bounces_removed", 0)),
        }


@dataclass(frozen=True, kw_only=True)
class PoleForceRecording(Recording):
    """Pole-force handle: axial force along the pole (N, compression positive), channels ``left``/``right``
    (both poles) or ``force`` (one pole, its side from the recording's label or name)."""

    def side(self, side: str | None) -> np.ndarray:
        """The force of pole ``side`` ("left"/"right"); a single ``force`` column answers for any side."""
        if side in self.channels:
            return self.channel(side)
        if "force" in self.channels:
            return self.channel("force")
        raise KeyError(f"no {side} pole force in this recording (channels: {', '.join(self.channels)})")
