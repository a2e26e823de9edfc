"""From measured arrays to model inputs (thesis §2.4 and §3.3) — arrays in, no files.

* Stroke segmentation from the left/right binding forces: a stroke starts when a ski touches down
  (vertical force rising through a threshold) and ends when the other ski touches down; the ski that
  touched down glides (it is the modelled leg), the other leg pushes and its force drives body 3
  (eq. 2.28).  Strokes therefore alternate legs as in Table 2.3.
* μ by eq. 2.24 as the mean ratio of the along-ski to the normal force of the gliding ski while it carries
  load (the thesis's binding axes name the along-ski axis y, Fig. 2.13; ours call it x).
* Leg-segment Euler angles (ZXY) from ankle, knee and hip marker trajectories: the segment's z axis
  runs distal → proximal, its y axis is the knee hinge, normal to the ankle–knee–hip plane.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from xcski.engines.simulation.engine import StrokeSignals
from xcski.engines.simulation.kinematics import euler_zxy_from_matrix

FloatArray = NDArray[np.float64]
SIDES = ("left", "right")


@dataclass(frozen=True)
class Measurements:
    """Synchronised recordings starting at t = 0.

    force_rate [Hz]; left_force / right_force (n×3): force of each ski on the foot in that ski's axes
    (x along the ski, y to the skier's left, z up) [N].  Optionally marker_rate [Hz] and markers
    ``{"left_ankle", "left_knee", "left_hip", "right_ankle", ...}`` (m×3, global, metres, X = travel).
    """

    force_rate: float
    left_force: FloatArray
    right_force: FloatArray
    marker_rate: float | None = None
    markers: dict[str, FloatArray] = field(default_factory=dict)
    body_weight: float | None = None


@dataclass(frozen=True)
class Stroke:
    start: int  # force sample index
    stop: int
    glide: str  # "left" | "right"


@dataclass(frozen=True)
class PreparedMeasurements:
    signals: list[StrokeSignals]
    durations: list[float]
    sides: list[int]
    mu: float | None
    t: FloatArray  # sample times of glide_force/points (from the first stroke start, seconds)
    glide_force: FloatArray  # gliding ski's force, global axes of the mirrored model (n×3)
    points: FloatArray | None  # n×3×3 measured ankle/knee/hip of the gliding leg (left convention)
    strokes: list[Stroke]


def _check_force(name: str, f: FloatArray) -> FloatArray:
    arr = np.asarray(f, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name} must have shape (n, 3) [Fx, Fy, Fz], got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(arr), axis=1))[0])
        raise ValueError(f"{name} has a non-finite value at sample {bad}")
    return arr


def segment_strokes(
    left_force: FloatArray,
    right_force: FloatArray,
    rate: float,
    threshold: float | None = None,
    min_stroke: float = 0.25,
) -> list[Stroke]:
    """Strokes between alternate touch-downs of the left and right ski (vertical force crossings)."""
    lf = _check_force("left_force", left_force)
    rf = _check_force("right_force", right_force)
    if lf.shape != rf.shape:
        raise ValueError(
            f"left_force and right_force must have the same length, got {lf.shape} and {rf.shape}"
        )
    if not rate > 0:
        raise ValueError(f"force rate must be positive, got {rate!r}")
    fz = np.stack([lf[:, 2], rf[:, 2]])
    thr = threshold if threshold is not None else 0.05 * float(np.percentile(fz, 95))
    events: list[tuple[int, int]] = []
    for s in range(2):
        on = fz[s] > thr
        rises = np.flatnonzero(on[1:] & ~on[:-1]) + 1
        events.extend((int(i), s) for i in rises)
    events.sort()
    # keep alternating touch-downs separated by at least min_stroke
    kept: list[tuple[int, int]] = []
    for i, s in events:
        if kept and (s == kept[-1][1] or i - kept[-1][0] < min_stroke * rate):
            continue
        kept.append((i, s))
    strokes = [Stroke(a, b, SIDES[s]) for (a, s), (b, _) in zip(kept[:-1], kept[1:], strict=False)]
    if not strokes:
        raise ValueError(
            "no complete stroke found: need alternating left/right touch-downs in the binding forces"
        )
    return strokes


def friction_coefficient(force: FloatArray, load_fraction: float = 0.3) -> float:
    """Eq. 2.24: mean |F_along| / F_normal while the ski carries more than ``load_fraction`` of its peak."""
    f = _check_force("force", force)
    loaded = f[:, 2] > load_fraction * np.max(f[:, 2])
    if not np.any(loaded):
        raise ValueError("friction_coefficient: the ski never carries load")
    return float(np.mean(np.abs(f[loaded, 0]) / f[loaded, 2]))


def leg_euler_angles(ankle: FloatArray, knee: FloatArray, hip: FloatArray) -> tuple[FloatArray, FloatArray]:
    """ZXY Euler angles (n×3: φ, θ, ψ) of the lower and the upper leg from marker trajectories."""
    a, k, h = (np.asarray(x, dtype=float) for x in (ankle, knee, hip))
    if not (a.shape == k.shape == h.shape and a.ndim == 2 and a.shape[1] == 3):
        raise ValueError(f"ankle, knee, hip must share shape (n, 3), got {a.shape}, {k.shape}, {h.shape}")
    shank = k - a
    thigh = h - k
    y = np.cross(thigh, shank)
    ny = np.linalg.norm(y, axis=1)
    ls, lt = np.linalg.norm(shank, axis=1), np.linalg.norm(thigh, axis=1)
    if np.any(ls < 1e-3) or np.any(lt < 1e-3):
        raise ValueError("leg_euler_angles: coincident markers (segment shorter than 1 mm)")
    sin_flex = ny / (ls * lt)
    if np.any(sin_flex < np.sin(np.radians(2.0))):
        i = int(np.flatnonzero(sin_flex < np.sin(np.radians(2.0)))[0])
        raise ValueError(
            f"leg_euler_angles: knee straight within 2° at frame {i}; the hinge axis is undefined"
        )
    y /= ny[:, None]

    def frame(zv: FloatArray) -> FloatArray:
        z = zv / np.linalg.norm(zv, axis=1)[:, None]
        x = np.cross(y, z)
        return np.stack([x, y, z], axis=2)  # columns = body axes

    return euler_zxy_from_matrix(frame(shank)), euler_zxy_from_matrix(frame(thigh))


def _mirror(v: FloatArray) -> FloatArray:
    out = np.array(v, dtype=float, copy=True)
    out[..., 1] *= -1.0
    return out


def prepare_measurements(
    meas: Measurements, model: int, strokes: int | None = None, skating_angle_deg: float | None = None
) -> PreparedMeasurements:
    """Segment, mirror right strokes into the left-leg convention and collect per-stroke signals."""
    lf = _check_force("left_force", meas.left_force)
    rf = _check_force("right_force", meas.right_force)
    rate = float(meas.force_rate)
    segs = segment_strokes(lf, rf, rate)
    if strokes is not None:
        segs = segs[:strokes]
    forces = {"left": lf, "right": rf}
    have_markers = all(f"{s}_{j}" in meas.markers for s in SIDES for j in ("ankle", "knee", "hip"))
    if model == 2 and not have_markers:
        raise ValueError(
            "model 2 needs ankle, knee and hip markers of both legs (markers['left_ankle'], ...)"
        )
    if have_markers and not (meas.marker_rate and meas.marker_rate > 0):
        raise ValueError("marker_rate must be positive when markers are given")
    signals: list[StrokeSignals] = []
    durations: list[float] = []
    sides: list[int] = []
    t_all: list[FloatArray] = []
    f_all: list[FloatArray] = []
    p_all: list[FloatArray] = []
    mus: list[float] = []
    t_first = segs[0].start / rate
    for sg in segs:
        side = 1 if sg.glide == "left" else -1
        other = "right" if sg.glide == "left" else "left"
        sl = slice(sg.start, sg.stop)
        tau = np.arange(sg.stop - sg.start) / rate
        push = forces[other][sl]
        glide = forces[sg.glide][sl]
        if side < 0:
            push, glide = _mirror(push), _mirror(glide)
        mus.append(friction_coefficient(glide))
        roll = pitch = thigh_pitch = None
        pts = None
        if have_markers:
            mr = float(meas.marker_rate)  # type: ignore[arg-type]
            i0, i1 = int(round(sg.start / rate * mr)), int(round(sg.stop / rate * mr))
            mk = {
                j: np.asarray(meas.markers[f"{sg.glide}_{j}"], dtype=float)[i0:i1]
                for j in ("ankle", "knee", "hip")
            }
            ok = np.all(np.isfinite(np.concatenate([v for v in mk.values()], axis=1)), axis=1)
            if ok.size < 5 or ok.mean() < 0.9:
                raise ValueError(
                    f"{sg.glide} leg markers cover only {100 * ok.mean() if ok.size else 0:.0f} % "
                    f"of the stroke starting at {sg.start / rate:.3f} s (need 90 %)"
                )
            mk = {j: v[ok] for j, v in mk.items()}
            if side < 0:
                mk = {j: _mirror(v) for j, v in mk.items()}
            lower, upper = leg_euler_angles(mk["ankle"], mk["knee"], mk["hip"])
            tm = np.flatnonzero(ok) / mr
            roll = np.interp(tau, tm, lower[:, 1])
            pitch = np.interp(tau, tm, lower[:, 2])
            thigh_pitch = np.interp(tau, tm, upper[:, 2])
            pts = np.stack(
                [
                    np.stack([np.interp(tau, tm, mk[j][:, i]) for i in range(3)], 1)
                    for j in ("ankle", "knee", "hip")
                ],
                1,
            )
        signals.append(
            StrokeSignals(
                tau=tau, push_force=push, shank_roll=roll, shank_pitch=pitch, thigh_pitch=thigh_pitch
            )
        )
        durations.append((sg.stop - sg.start) / rate)
        sides.append(side)
        t_all.append(sg.start / rate - t_first + tau)
        phi = np.radians(skating_angle_deg) * side if skating_angle_deg is not None else 0.0
        c, s = np.cos(phi), np.sin(phi)
        gl = forces[sg.glide][sl]
        f_all.append(np.stack([c * gl[:, 0] - s * gl[:, 1], s * gl[:, 0] + c * gl[:, 1], gl[:, 2]], 1))
        if pts is not None:
            p_all.append(pts if side > 0 else _mirror(pts))
    return PreparedMeasurements(
        signals=signals,
        durations=durations,
        sides=sides,
        mu=float(np.mean(mus)),
        t=np.concatenate(t_all),
        glide_force=np.concatenate(f_all),
        points=np.concatenate(p_all) if p_all else None,
        strokes=segs,
    )
