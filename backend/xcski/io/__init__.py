"""Importers for real recordings: c3d, binding-force text, MVNX, IMU CSV, contact-button logs,
pole-force handle logs.

``load(path)`` detects the kind from content and returns a :class:`Recording` (SI units, time in s);
every failure is a :class:`ReadError` naming the file and where it broke. Writers for our own text
formats (and MVNX) make realistic test and demo files. Formats: ``docs/formats.md``.
"""

from xcski.io.binding import parse_calibration_text, read_binding_force, read_calibration, write_binding_force
from xcski.io.button import debounce, read_button_log, write_button_log
from xcski.io.c3d import read_c3d
from xcski.io.detect import ACCEPTED, OPTIONS, detect_kind, load
from xcski.io.errors import (
    CorruptFileError,
    DataError,
    LimitExceededError,
    OptionsNeededError,
    ReadError,
    TimestampError,
    UnitError,
    UnknownFormatError,
)
from xcski.io.export import export_csv
from xcski.io.imu import read_imu_csv, write_imu_csv
from xcski.io.mvnx import read_mvnx, write_mvnx
from xcski.io.pole_force import read_pole_force, write_pole_force
from xcski.io.recording import (
    KINDS,
    BindingForceRecording,
    ButtonLogRecording,
    C3DRecording,
    Event,
    ForcePlate,
    IMURecording,
    MVNXRecording,
    PoleForceRecording,
    Recording,
)

__all__ = [
    "ACCEPTED",
    "KINDS",
    "OPTIONS",
    "BindingForceRecording",
    "ButtonLogRecording",
    "C3DRecording",
    "CorruptFileError",
    "DataError",
    "OptionsNeededError",
    "Event",
    "ForcePlate",
    "IMURecording",
    "LimitExceededError",
    "MVNXRecording",
    "PoleForceRecording",
    "ReadError",
    "Recording",
    "TimestampError",
    "UnitError",
    "UnknownFormatError",
    "debounce",
    "detect_kind",
    "export_csv",
    "load",
    "parse_calibration_text",
    "read_binding_force",
    "read_button_log",
    "read_c3d",
    "read_calibration",
    "read_imu_csv",
    "read_mvnx",
    "read_pole_force",
    "write_binding_force",
    "write_button_log",
    "write_imu_csv",
    "write_mvnx",
    "write_pole_force",
]
