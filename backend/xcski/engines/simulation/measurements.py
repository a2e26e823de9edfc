"""From measured arrays to model inputs (thesis §2.4 and §3.3) — arrays in, no files.

* Stroke segmentation from the left/right binding forces (or from ski/ankle markers, by the skis'
  vertical lift, :func:`segment_strokes_from_markers`): a stroke starts when a ski touches down
  (vertical force rising through a threshold) and ends when the other ski touches down; the ski that
  touched down glides (it is the modelled leg), the other leg pushes and its force drives body 3
  (eq. 2.28).  Strokes therefore alternate legs as in Table 2.3.
* μ by eq. 2.24 as the mean ratio of the along-ski to the normal force of the gliding ski while it carries
  load (the thesis's binding axes name the along-ski axis y, Fig. 2.13; ours call it x).
* Leg-segment Euler angles (ZXY) from ankle, knee and hip marker trajectories: the segment's z axis
  runs distal → proximal, its y axis is the knee hinge, normal to the ankle–knee–hip plane.
"""

from __future__ import annotations

from collections.abc import Sequence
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
    # "force": touch-downs in the binding forces; "markers": touch-downs of the ski markers
    # ("left_ski"/"right_ski" if given, else the ankles) — see segment_strokes_from_markers
    segmentation: str = "force"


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
    # keep alternating touch-downs separated by at least min_stroke
    return _alternating_strokes(events, min_stroke * rate, "binding forces")


def _alternating_strokes(
    events: Sequence[tuple[float, int]], min_samples: float, what: str, scale: float = 1.0
) -> list[Stroke]:
    """Strokes between alternate touch-downs ``(sample, side)``, at least ``min_samples`` apart.

    Samples may be fractional (interpolated touch-downs); the stroke indices are the samples times
    ``scale`` (another sampling rate), rounded.
    """
    events = sorted(events)
    kept: list[tuple[float, int]] = []
    for i, s in events:
        if kept and (s == kept[-1][1] or i - kept[-1][0] < min_samples):
            continue
        kept.append((i, s))
    strokes = [
        Stroke(int(round(a * scale)), int(round(b * scale)), SIDES[s])
        for (a, s), (b, _) in zip(kept[:-1], kept[1:], strict=False)
    ]
    if not strokes:
        raise ValueError(f"no complete stroke found: need alternating left/right touch-downs in the {what}")
    return strokes


def _check_markers(name: str, x: FloatArray) -> FloatArray:
    arr = np.asarray(x, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name} must have shape (n, 3) [X, Y, Z], got {arr.shape}")
    return arr


def segment_strokes_from_markers(
    left_marker: FloatArray,
    right_marker: FloatArray,
    rate: float,
    force_rate: float | None = None,
    lift: float = 0.02,
    contact: float = 0.005,
    min_stroke: float = 0.25,
) -> list[Stroke]:
    """Strokes between alternate touch-downs of the skis seen in ski (or ankle) marker trajectories.

    The height of each marker above the lower of the two at that instant is the ski's lift (the lower
    ski is on the snow; comparing the two makes the rule independent of slope and track height,
    eq. 2.13).  A ski comes down when its lift falls below ``lift`` [m]; its touch-down is where the
    straight line through that final descent (the samples between ``lift`` and ``contact``) reaches
    zero lift — a ski is set down with a finite vertical speed, so a plain threshold would fire early by
    lift / speed.  A stroke starts at a touch-down and ends at the other ski's touch-down (§3.3); the ski
    that touched down glides, the other leg pushes.  A missing (NaN) marker counts as "not on the snow";
    a touch-down counts only if the ski was higher than 2·``lift`` (or unseen) within the preceding
    ``min_stroke`` seconds (or the recording is younger), so noise around ``lift`` as a ski leaves the
    snow is ignored.  Indices are marker samples, or force samples when ``force_rate`` is given.
    """
    lm = _check_markers("left_marker", left_marker)
    rm = _check_markers("right_marker", right_marker)
    if lm.shape != rm.shape:
        raise ValueError(f"left and right markers must have the same length, got {lm.shape} and {rm.shape}")
    if not rate > 0:
        raise ValueError(f"marker rate must be positive, got {rate!r}")
    if force_rate is not None and not force_rate > 0:
        raise ValueError(f"force rate must be positive, got {force_rate!r}")
    if not 0 < contact < lift:
        raise ValueError(f"need 0 < contact < lift, got contact={contact!r}, lift={lift!r}")
    z = np.stack([lm[:, 2], rm[:, 2]])
    seen = np.all(np.isfinite(np.stack([lm, rm])), axis=2)
    zz = np.where(seen, z, np.inf)
    ground = np.min(zz, axis=0)
    with np.errstate(invalid="ignore"):  # inf − inf where neither ski is seen
        h = np.where(seen, zz - ground, np.inf)  # lift of each ski above the lower one
    on = h <= lift
    window = max(int(min_stroke * rate), 1)
    events: list[tuple[float, int]] = []
    for s in range(2):
        for i0 in np.flatnonzero(on[s, 1:] & ~on[s, :-1]) + 1:
            # hysteresis: a touch-down needs the ski clearly in the air (> 2·lift, or unseen) within
            # the preceding min_stroke; marker noise around `lift` at lift-off is not a touch-down
            # (near the recording's start the history is unknown and the touch-down is kept)
            if i0 >= window and not np.max(h[s, i0 - window : i0]) > 2 * lift:
                continue
            seg = h[s, i0 : i0 + window]
            down = np.flatnonzero(seg <= contact)
            j = int(down[0]) if down.size else seg.size - 1
            td = float(i0 + j)
            if j >= 2 and np.all(np.isfinite(seg[: j + 1])):
                # least-squares line through the last descent, extrapolated to zero lift
                slope, icpt = np.polyfit(np.arange(j + 1, dtype=float), seg[: j + 1], 1)
                if slope < 0:
                    td = float(i0) + float(np.clip(-icpt / slope, 0.0, seg.size - 1))
            events.append((td, s))
    k = 1.0 if force_rate is None else float(force_rate) / float(rate)
    return _alternating_strokes(events, min_stroke * rate, "ski markers", scale=k)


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
    if meas.segmentation == "force":
        segs = segment_strokes(lf, rf, rate)
    elif meas.segmentation == "markers":
        names = [f"{side}_ski" if f"{side}_ski" in meas.markers else f"{side}_ankle" for side in SIDES]
        missing = [n for n in names if n not in meas.markers]
        if missing:
            raise ValueError(f"segmentation='markers' needs markers {missing} (or '<side>_ski')")
        if not (meas.marker_rate and meas.marker_rate > 0):
            raise ValueError("marker_rate must be positive when segmentation='markers'")
        segs = segment_strokes_from_markers(
            meas.markers[names[0]], meas.markers[names[1]], float(meas.marker_rate), force_rate=rate
        )
        n_force = lf.shape[0]
        segs = [sg for sg in segs if sg.stop <= n_force]
        if not segs:
            raise ValueError("the marker strokes lie outside the binding-force recording")
    else:
        raise ValueError(f"segmentation must be 'force' or 'markers', got {meas.segmentation!r}")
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
            mr = float(meas.marker_rate)  # type: ignore[arg-type]  # have_markers implies a marker rate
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
