"""Segment masses, centres of mass and inertia tensors from height and mass.

Source: de Leva P. (1996) "Adjustments to Zatsiorsky–Seluyanov's segment inertia parameters",
J Biomech 29(9):1223–1230, Table 4 (male and female).  Mass as a fraction of body mass, CoM as a fraction
of segment length from the proximal end, radii of gyration (sagittal, transverse, longitudinal) as
fractions of segment length; lengths scale with stature relative to the reference subjects
(male 1741 mm, female 1735 mm).

Model lumping (thesis §2.4): body 2 = shank + foot (the foot belongs to the lower leg — decision in
docs/simulation.md, yeadon's J2 is shank + foot too); body 3 = thigh plus the rest of the body as a point
mass at the hip.  The foot is taken as a point mass at the ankle joint: its CoM lies 0.44 foot lengths
from the heel, i.e. a few centimetres from the ankle, and, as the notes (§0 point 2) show, only masses
and CoM positions matter for the outputs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

# (mass fraction, CoM from proximal / length, r_sagittal, r_transverse, r_longitudinal, length ref [m])
DE_LEVA: dict[str, dict[str, tuple[float, float, float, float, float, float]]] = {
    "male": {
        "thigh": (0.1416, 0.4095, 0.329, 0.329, 0.149, 0.4222),
        "shank": (0.0433, 0.4459, 0.255, 0.249, 0.103, 0.4340),
        "foot": (0.0137, 0.4415, 0.257, 0.245, 0.124, 0.2581),
    },
    "female": {
        "thigh": (0.1478, 0.3612, 0.369, 0.364, 0.162, 0.3685),
        "shank": (0.0481, 0.4416, 0.271, 0.267, 0.093, 0.4323),
        "foot": (0.0129, 0.4014, 0.299, 0.279, 0.139, 0.2283),
    },
}
DE_LEVA_STATURE = {"male": 1.741, "female": 1.735}
G = 9.81


@dataclass(frozen=True)
class SegmentSet:
    """Masses (3), body-frame inertia tensors about each CoM (3×3×3) and the joint geometry.

    Body frames: ski x along the ski, z up; leg segments z along the segment (distal → proximal),
    y along the knee axis.  Distances are along each segment's z axis.
    """

    masses: FloatArray
    inertias: FloatArray
    shank_length: float
    thigh_length: float
    shank_com_from_ankle: float
    thigh_com_from_knee: float
    ski_length: float

    def scaled_inertia(self, factor: float) -> SegmentSet:
        return SegmentSet(
            self.masses,
            self.inertias * factor,
            self.shank_length,
            self.thigh_length,
            self.shank_com_from_ankle,
            self.thigh_com_from_knee,
            self.ski_length,
        )


def ski_inertia(ski_mass: float, ski_length: float) -> FloatArray:
    """Ski: slender rod along its x axis (a 1 cm × 4.5 cm section sets the small axial term)."""
    return np.diag(
        [ski_mass * (0.045**2 + 0.01**2) / 12, ski_mass * ski_length**2 / 12, ski_mass * ski_length**2 / 12]
    )


def segment_set(
    height: float,
    mass: float,
    sex: str = "male",
    ski_mass: float = 12.0 / G,
    ski_length: float = 1.86,
    shank_length: float | None = None,
    thigh_length: float | None = None,
) -> SegmentSet:
    """Three-body inertia set for a skier of ``height`` [m] and ``mass`` [kg] (the skier's own mass).

    ``ski_mass`` defaults to half of the thesis's 24 N for skis plus force bindings (one ski is modelled);
    the ski is a slender rod of ``ski_length``.  Measured segment lengths (thesis Table 2.2) replace the
    de Leva estimates when given; the CoM and gyration fractions then apply to the measured lengths.
    """
    if sex not in DE_LEVA:
        raise ValueError(f"sex must be 'male' or 'female', got {sex!r}")
    for name, val in (("height", height), ("mass", mass), ("ski_mass", ski_mass), ("ski_length", ski_length)):
        if not (np.isfinite(val) and val > 0):
            raise ValueError(f"{name} must be positive, got {val!r}")
    if not 1.0 <= height <= 2.5:
        raise ValueError(f"height {height} m is outside 1.0–2.5 m (is it in metres?)")
    tab = DE_LEVA[sex]
    k = height / DE_LEVA_STATURE[sex]
    mt, ct, rts, rtt, rtl, lt = tab["thigh"]
    ms, cs, rss, rst, rsl, ls = tab["shank"]
    mf = tab["foot"][0]
    L3 = thigh_length if thigh_length is not None else lt * k
    L2 = shank_length if shank_length is not None else ls * k
    for name, val in (("shank_length", L2), ("thigh_length", L3)):
        if not (np.isfinite(val) and 0.1 < val < 1.0):
            raise ValueError(f"{name} must lie in 0.1–1.0 m, got {val!r}")
    m_thigh, m_shank, m_foot = mt * mass, ms * mass, mf * mass
    m_rest = mass - 2 * (m_thigh + m_shank + m_foot)
    m_other_leg = m_thigh + m_shank + m_foot  # the pushing leg belongs to "the rest of the body" (§2.4)
    m_rest += m_other_leg
    # body 2: shank CoM at (1 − cs)·L2 above the ankle, foot as a point at the ankle
    m2 = m_shank + m_foot
    a2 = m_shank * (1.0 - cs) * L2 / m2
    I2 = np.diag(
        [
            m_shank * ((rss * L2) ** 2 + ((1 - cs) * L2 - a2) ** 2) + m_foot * a2**2,
            m_shank * ((rst * L2) ** 2 + ((1 - cs) * L2 - a2) ** 2) + m_foot * a2**2,
            m_shank * (rsl * L2) ** 2,
        ]
    )
    # body 3: thigh CoM at (1 − ct)·L3 above the knee, rest of the body at the hip (L3 above the knee)
    m3 = m_thigh + m_rest
    b3 = (m_thigh * (1.0 - ct) * L3 + m_rest * L3) / m3
    par = m_thigh * ((1.0 - ct) * L3 - b3) ** 2 + m_rest * (L3 - b3) ** 2  # parallel-axis terms
    I3 = np.diag(
        [m_thigh * (rts * L3) ** 2 + par, m_thigh * (rtt * L3) ** 2 + par, m_thigh * (rtl * L3) ** 2]
    )
    I1 = ski_inertia(ski_mass, ski_length)
    return SegmentSet(
        masses=np.array([ski_mass, m2, m3]),
        inertias=np.stack([I1, I2, I3]),
        shank_length=float(L2),
        thigh_length=float(L3),
        shank_com_from_ankle=float(a2),
        thigh_com_from_knee=float(b3),
        ski_length=float(ski_length),
    )


def frontal_area(height: float) -> float:
    """Frontal area [m²]: the thesis's "rectangular dimensions of the upper body" (§2.4).

    Shoulder width 0.259 H times trunk height (shoulder 0.818 H − greater trochanter 0.530 H) from the
    Drillis & Contini (1966) segment proportions (Winter, Biomechanics and Motor Control of Human
    Movement, Fig. 4.1): A = 0.259 · 0.288 · H² ≈ 0.25 m² at 1.83 m.
    """
    if not (np.isfinite(height) and height > 0):
        raise ValueError(f"height must be positive, got {height!r}")
    return 0.259 * (0.818 - 0.530) * height**2
