"""Unit tables (to SI) and header-cell parsing shared by the text readers."""

from __future__ import annotations

import math
import re
from pathlib import Path

from xcski.io.errors import UnitError

G0 = 9.80665  # standard gravity, m/s² (CGPM 1901): the "g" of accelerometer datasheets

ACC_UNITS = {"m/s^2": 1.0, "m/s2": 1.0, "m/s²": 1.0, "ms^-2": 1.0, "g": G0, "mg": 1e-3 * G0}
GYRO_UNITS = {
    "rad/s": 1.0,
    "deg/s": math.pi / 180.0,
    "dps": math.pi / 180.0,
    "°/s": math.pi / 180.0,
    "degree/s": math.pi / 180.0,
}
MAG_UNITS = {
    "t": 1.0,
    "mt": 1e-3,
    "ut": 1e-6,
    "µt": 1e-6,
    "μt": 1e-6,
    "nt": 1e-9,
    "gauss": 1e-4,
    "g": 1e-4,
    "mg": 1e-7,
}
TIME_UNITS = {"s": 1.0, "sec": 1.0, "ms": 1e-3, "us": 1e-6, "µs": 1e-6, "μs": 1e-6, "ns": 1e-9}
FORCE_UNITS = {"n": 1.0, "kn": 1e3, "kgf": G0, "kg": G0}
RAW_UNITS = {"v", "mv", "raw", "counts", "adc"}
# units of columns an IMU export carries besides the motion signals (a units row is recognised by them)
OTHER_UNITS = {
    "nounits",
    "%",
    "kpa",
    "pa",
    "degreescelsius",
    "degc",
    "°c",
    "v",
    "mv",
    "1",
    "-",
    "deg",
    "rad",
    "local",
}

SI_NAME = {"acc": "m/s^2", "gyr": "rad/s", "mag": "T", "time": "s", "force": "N"}

_UNIT_CELL = re.compile(r"^(.*?)\s*[\[(]\s*([^\])]*?)\s*[\])]\s*$")


def split_name_unit(cell: str) -> tuple[str, str | None]:
    """``"acc_x [m/s^2]"`` → ``("acc_x", "m/s^2")``; ``"Fz"`` → ``("Fz", None)``."""
    m = _UNIT_CELL.match(cell.strip())
    if m:
        return m.group(1).strip(), m.group(2).strip()
    return cell.strip(), None


def norm_unit(unit: str) -> str:
    key = unit.strip().lower().replace(" ", "").replace("**", "^").replace("sec", "s").replace("deg.", "deg")
    return key.replace("(", "").replace(")", "")  # Shimmer writes m/(s^2)


def factor(path: Path, table: dict[str, float], unit: str, what: str, where: str) -> float:
    """SI factor for ``unit`` or a UnitError that lists the accepted spellings."""
    key = norm_unit(unit)
    if key in table:
        return table[key]
    raise UnitError(path, f"unknown {what} unit {unit!r}; accepted: {', '.join(sorted(table))}", where)


def tokens(name: str) -> list[str]:
    return [t for t in re.split(r"[\s_\-./:]+", name.strip().lower()) if t]
