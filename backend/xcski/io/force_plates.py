"""Force platforms of a c3d file, computed with numpy from the analog channels (C3D user guide ch. 7).

The FORCE_PLATFORM group gives per plate: TYPE, CHANNEL (1-based analog channels), CORNERS (lab
coordinates of the four corners; corner 1 lies in the plate's +x +y quadrant, 2 in −x +y, 3 in −x −y,
4 in +x −y), ORIGIN and, for type 4, CAL_MATRIX. Supported types:

* 1 — Fx, Fy, Fz, COPx, COPy, Tz in the plate frame (COP from the plate centre);
* 2 — Fx, Fy, Fz, Mx, My, Mz about the transducer origin (AMTI); ORIGIN is the vector from the
  transducer origin to the centre of the plate surface, in the plate frame (z ≤ 0; a positive z means
  the vector was written reversed and is negated);
* 3 — Kistler, 8 channels fx12, fx34, fy14, fy23, fz1…fz4; ORIGIN is (a, b, az0): the sensors'
  half spacings and the depth of the sensor plane below the surface (Kistler manual, ch. "formulae");
* 4 — as type 2 after ``[F; M] = CAL_MATRIX · channels`` (CAL_MATRIX stored with the output row
  first: its diagonal holds the channel sensitivities).

Every plate gives, in the lab frame and SI: force, moment about the centre of the plate surface,
centre of pressure (COP, on the surface) and free torque about the vertical through the COP:

    M_c = M_o + F × r_o               (moment carried from the transducer origin to the surface centre)
    COP = (−M_c,y / F_z, M_c,x / F_z, 0)   (plate frame: the point where the moment is purely vertical)
    T_z = M_c,z − COP_x F_y + COP_y F_x

Channels come in their declared units: the outputs of a plate carry the units declared for its force
and moment channels (N, N·mm, …); a moment channel without a usable unit is taken in N × the point
length unit (N·mm for a file in mm), which is the c3d convention.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from xcski.io.recording import ForcePlate

_FORCE = {"n": 1.0, "newtons": 1.0, "nt": 1.0, "kn": 1e3}
_MOMENT = {
    "nmm": 1e-3,
    "n.mm": 1e-3,
    "n-mm": 1e-3,
    "ntmm": 1e-3,
    "nm": 1.0,
    "n.m": 1.0,
    "n-m": 1.0,
}
N_CHANNELS = {1: 6, 2: 6, 3: 8, 4: 6}


@dataclass(frozen=True)
class PlateInput:
    """What the plate computation needs from a c3d file, already decoded."""

    analog: np.ndarray  # (n_samples, n_channels) in the declared units (raw · scale, not SI)
    units: list[str]  # declared ANALOG:UNITS per channel
    params: dict[str, Any]  # FORCE_PLATFORM parameters (arrays in c3d dimension order)
    length: float  # metres per point unit (POINT:UNITS)


def _key(unit: str) -> str:
    return unit.strip().lower().replace(" ", "").replace("·", ".")


def _frame(corners: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotation (columns: plate x, y, z in the lab) and surface centre from the (4, 3) corners."""
    x = corners[0] - corners[1]
    y = corners[0] - corners[3]
    z = np.cross(x, y)
    nx, nz = np.linalg.norm(x), np.linalg.norm(z)
    if nx == 0 or nz == 0:
        raise ValueError("corners are degenerate (coincide or lie on a line)")
    x, z = x / nx, z / nz
    return np.column_stack([x, np.cross(z, x), z]), corners.mean(axis=0)


def _n_plates(params: dict[str, Any]) -> int:
    used = np.asarray(params.get("USED", [0])).ravel()
    return int(used[0]) if used.size else 0


def compute_plates(inp: PlateInput) -> tuple[tuple[ForcePlate, ...], list[str]]:
    """All plates that can be computed, and one message per plate that cannot (naming it and why)."""
    n = _n_plates(inp.params)
    plates: list[ForcePlate] = []
    errors: list[str] = []
    for k in range(n):
        try:
            plates.append(_plate(inp, k, n))
        except ValueError as exc:
            errors.append(f"force plate {k + 1}: {exc}")
    return tuple(plates), errors


def _column(value: Any, k: int, rows: int, n: int, what: str) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.size < rows * n:
        raise ValueError(f"FORCE_PLATFORM:{what} holds {arr.size} values, {rows * n} needed for {n} plates")
    return arr.reshape(-1, order="F")[: rows * n].reshape(rows, n, order="F")[:, k]


def _plate(inp: PlateInput, k: int, n: int) -> ForcePlate:
    types = np.asarray(inp.params.get("TYPE", []), dtype=np.int64).ravel()
    if k >= types.size:
        raise ValueError("no FORCE_PLATFORM:TYPE")
    ptype = int(types[k])
    if ptype not in N_CHANNELS:
        raise ValueError(f"type {ptype} is not supported (types 1-4 are)")
    if "CORNERS" not in inp.params or "CHANNEL" not in inp.params:
        raise ValueError("FORCE_PLATFORM:CORNERS or CHANNEL is missing")
    corners = _column(inp.params["CORNERS"], k, 12, n, "CORNERS").reshape(4, 3) * inp.length
    origin = np.zeros(3)
    if "ORIGIN" in inp.params:
        origin = _column(inp.params["ORIGIN"], k, 3, n, "ORIGIN") * inp.length
    chan_all = np.asarray(inp.params["CHANNEL"], dtype=np.int64)
    rows = chan_all.shape[0] if chan_all.ndim == 2 else N_CHANNELS[ptype]
    chans = _column(chan_all, k, rows, n, "CHANNEL").astype(np.int64)[: N_CHANNELS[ptype]]
    n_an = inp.analog.shape[1]
    if chans.size < N_CHANNELS[ptype] or (chans < 1).any() or (chans > n_an).any():
        raise ValueError(
            f"CHANNEL {chans.tolist()} does not name {N_CHANNELS[ptype]} of the {n_an} analog channels"
        )
    raw = inp.analog[:, chans - 1]
    units = [_key(inp.units[c - 1]) if c - 1 < len(inp.units) else "" for c in chans]
    rot, centre = _frame(corners)
    f_unit = _FORCE.get(units[0], 1.0)
    if ptype == 4:
        cal = np.asarray(inp.params.get("CAL_MATRIX", []), dtype=np.float64)
        if cal.size < 36 * (k + 1):
            raise ValueError("type 4 needs a 6 × 6 FORCE_PLATFORM:CAL_MATRIX")
        matrix = cal.reshape(-1, order="F")[36 * k : 36 * (k + 1)].reshape(6, 6, order="F")
        raw = raw @ matrix.T
    if ptype in (2, 4):
        if origin[2] > 0:
            # the transducer lies below the surface, so ORIGIN's z is ≤ 0 in the plate frame; AMTI-style
            # files that write the vector the other way round (sample02, Plug-in Gait, Qualisys) are
            # turned back, as BTK and ezc3d do
            origin = -origin
        m_unit = _MOMENT.get(units[3], inp.length)
        force = raw[:, :3] * f_unit
        # eq. in the module docstring: carry the moment from the transducer origin to the surface centre
        moment = raw[:, 3:6] * m_unit + np.cross(force, origin)
    elif ptype == 3:
        a, b, az0 = origin
        fx12, fx34, fy14, fy23, fz1, fz2, fz3, fz4 = (raw[:, i] * f_unit for i in range(8))
        force = np.column_stack([fx12 + fx34, fy14 + fy23, fz1 + fz2 + fz3 + fz4])
        # Kistler: moments about the plate centre in the sensor plane, then up by az0 to the surface
        mx = b * (fz1 + fz2 - fz3 - fz4) + force[:, 1] * az0
        my = a * (-fz1 + fz2 + fz3 - fz4) - force[:, 0] * az0
        mz = b * (-fx12 + fx34) + a * (fy14 - fy23)
        moment = np.column_stack([mx, my, mz])
    else:  # type 1: the COP and free torque are measured
        force = raw[:, :3] * f_unit
        p_unit = {"mm": 1e-3, "m": 1.0, "cm": 1e-2}.get(units[3], inp.length)
        cop_plate = np.column_stack([raw[:, 3] * p_unit, raw[:, 4] * p_unit, np.zeros(len(raw))])
        tz = raw[:, 5] * _MOMENT.get(units[5], inp.length)
        moment = np.cross(cop_plate, force) + np.column_stack([np.zeros((len(raw), 2)), tz])
    fz = force[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        cop = np.column_stack([-moment[:, 1] / fz, moment[:, 0] / fz, np.zeros(len(fz))])
    cop[fz == 0] = np.nan
    free = moment[:, 2] - cop[:, 0] * force[:, 1] + cop[:, 1] * force[:, 0]
    free_torque = np.column_stack([np.zeros((len(fz), 2)), free])
    return ForcePlate(
        index=k,
        plate_type=ptype,
        corners=corners,
        origin=origin,
        force=force @ rot.T,
        moment=moment @ rot.T,
        cop=cop @ rot.T + centre,
        free_torque=free_torque @ rot.T,
    )
