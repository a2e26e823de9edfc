"""Three-body segment set from Yeadon's (1990) geometric model through the `yeadon` package.

Yeadon M.R. (1990) "The simulation of aerial movement — II. A mathematical inertia model of the human
body", J Biomech 23(1):67–74: 40 stadium solids and a semi-ellipsoid built from 95 anthropometric
measurements and Dempster's densities.  The `yeadon` package (Dembia, Moore & Hubbard 2014, JOSS) builds
the model; here it is used in its default configuration (all joint angles zero: standing, legs
vertical), so every segment frame is parallel to yeadon's global frame (x to the subject's left, z up).

Lumping (same decisions as the de Leva set, docs/simulation.md decision 5 and 13):
* body 2 (lower leg) = yeadon's J2 "left shank-foot" as it is: its mass, its CoM and its inertia about
  that CoM.  The ankle is the level "ankle joint centre" (Ls4 in yeadon's measurement names).
* body 3 (upper leg) = J1 "left thigh" plus the rest of the body (every other segment, including the
  other leg) as a point mass at the hip joint centre (J1's origin), thesis §2.4; parallel-axis theorem
  about the combined CoM.
* body 1 (ski) = the same slender rod as with de Leva.
Our leg-segment frames (x forward, y to the skier's left, z distal → proximal) are, in yeadon's frame,
x_ours = −y_Y, y_ours = x_Y, z_ours = z_Y.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from xcski.engines.simulation.anthropometry import SegmentSet, ski_inertia

FloatArray = NDArray[np.float64]

# columns = our body axes expressed in yeadon's frame
_OURS_IN_YEADON = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])


@functools.lru_cache(maxsize=8)
def _human(key: str | tuple[tuple[str, float], ...]) -> Any:  # noqa: ANN401 (yeadon.Human, untyped)
    try:
        import yeadon
    except ImportError as exc:  # pragma: no cover - yeadon is a pinned dependency
        raise ValueError("yeadon_measurements given but the `yeadon` package is not installed") from exc
    meas: str | dict[str, float] = key if isinstance(key, str) else dict(key)
    try:
        return yeadon.Human(meas)
    except Exception as exc:  # yeadon raises bare Exceptions for bad files and values
        raise ValueError(f"yeadon could not build the model from the measurements: {exc}") from exc


def yeadon_human(measurements: str | Mapping[str, float]) -> Any:  # noqa: ANN401
    """The (cached) ``yeadon.Human`` for a measurement file path or a dict of the 95 measurements [m]."""
    if isinstance(measurements, str):
        return _human(measurements)
    if isinstance(measurements, Mapping):
        try:
            items = tuple(sorted((str(k), float(v)) for k, v in measurements.items()))
        except (TypeError, ValueError) as exc:
            raise ValueError(f"yeadon_measurements values must be numbers in metres: {exc}") from exc
        return _human(items)
    kind = type(measurements).__name__
    raise ValueError(f"yeadon_measurements must be a file path or a dict of measurements, got {kind}")


def yeadon_mass(measurements: str | Mapping[str, float]) -> float:
    """Total body mass [kg] of Yeadon's model for these measurements."""
    return float(yeadon_human(measurements).mass)


def _col(v: Any) -> FloatArray:  # noqa: ANN401
    return np.asarray(v, dtype=float).reshape(3)


def _point_inertia(m: float, d: FloatArray) -> FloatArray:
    """Parallel-axis term m(|d|²E − d dᵀ) of a mass m at offset d from the reference point."""
    return m * (float(d @ d) * np.eye(3) - np.outer(d, d))


def yeadon_segment_set(
    measurements: str | Mapping[str, float],
    mass: float | None = None,
    ski_mass: float = 12.0 / 9.81,
    ski_length: float = 1.86,
) -> SegmentSet:
    """Three-body inertia set from Yeadon's model (left leg; the right leg is its mirror image).

    ``mass`` [kg], when given, rescales every density uniformly (as yeadon's own measured-mass option
    does): masses and inertias scale by mass / yeadon's mass, CoM positions do not change.
    """
    h = yeadon_human(measurements)
    k = 1.0 if mass is None else float(mass) / float(h.mass)
    if not (np.isfinite(k) and k > 0):
        raise ValueError(f"mass must be positive, got {mass!r}")
    for name, val in (("ski_mass", ski_mass), ("ski_length", ski_length)):
        if not (np.isfinite(val) and val > 0):
            raise ValueError(f"{name} must be positive, got {val!r}")
    thigh, shank = h.J1, h.J2
    hip, knee = _col(thigh.pos), _col(shank.pos)
    ankle_solid = next((s for s in shank.solids if "ankle" in s.label), None)
    if ankle_solid is None:  # pragma: no cover - part of yeadon's fixed solid list
        raise ValueError("yeadon model has no ankle solid in segment J2")
    # the ankle level is the end of the ankle solid nearer the knee
    ends = [_col(ankle_solid.pos), _col(ankle_solid.end_pos)]
    ankle = min(ends, key=lambda p: float(np.linalg.norm(p - knee)))
    L2 = float(np.linalg.norm(knee - ankle))
    L3 = float(np.linalg.norm(hip - knee))
    C = _OURS_IN_YEADON

    # body 2: J2 as yeadon reports it; its CoM lies on the shank axis (default configuration)
    m2 = float(shank.mass)
    c2 = _col(shank.center_of_mass)
    I2 = C.T @ np.asarray(shank.inertia, dtype=float) @ C
    a2 = float(np.dot(c2 - ankle, (knee - ankle) / L2))

    # body 3: thigh + rest of the body as a point at the hip (§2.4), about the combined CoM
    m_thigh = float(thigh.mass)
    m_rest = float(h.mass) - m_thigh - m2
    m3 = m_thigh + m_rest
    c_thigh = _col(thigh.center_of_mass)
    c3 = (m_thigh * c_thigh + m_rest * hip) / m3
    I3_y = (
        np.asarray(thigh.inertia, dtype=float)
        + _point_inertia(m_thigh, c_thigh - c3)
        + _point_inertia(m_rest, hip - c3)
    )
    I3 = C.T @ I3_y @ C
    b3 = float(np.dot(c3 - knee, (hip - knee) / L3))

    return SegmentSet(
        masses=np.array([ski_mass, k * m2, k * m3]),
        inertias=np.stack([ski_inertia(ski_mass, ski_length), k * I2, k * I3]),
        shank_length=L2,
        thigh_length=L3,
        shank_com_from_ankle=a2,
        thigh_com_from_knee=b3,
        ski_length=float(ski_length),
    )
