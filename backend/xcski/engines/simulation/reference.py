"""Bundled *synthetic* reference stroke, so that both models run without measurements.

Nothing here is measured.  The curves are smooth analytic shapes chosen to look like the thesis's
figures: the pushing (other) leg finishes its push-off during the first third of the stroke (binding
force decaying to lift-off, Fig. 2.15 shape), and the gliding leg of model 2 goes through the touch-down,
dwell (knee flexion peak near 0.3 s) and extension/push phases of Figs. 3.7 and 3.11–3.15.  They are
sampled at 1 kHz like the thesis's force bindings and then go through exactly the same Fourier-fitting
path as measured data.  Forces are in the pushing ski's axes (x along the ski, y to the left, z up) as
the force of the ski on the foot; angles follow the ZXY convention of :mod:`kinematics`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
RATE = 1000.0  # Hz


@dataclass(frozen=True)
class ReferenceStroke:
    """One left-leg stroke: time from stroke start, pushing-leg force (n×3) and model-2 leg angles."""

    tau: FloatArray
    push_force: FloatArray
    shank_roll: FloatArray
    shank_pitch: FloatArray
    knee_flexion: FloatArray
    duration: float


def _window(tau: FloatArray, t_off: float) -> FloatArray:
    """Raised-cosine decay from 1 at τ = 0 to 0 at lift-off (C¹-continuous)."""
    w = 0.5 * (1.0 + np.cos(np.pi * np.clip(tau / t_off, 0.0, 1.0)))
    return np.where(tau < t_off, w, 0.0)


def reference_stroke(duration: float, body_weight: float, lateral_scale: float = 1.0) -> ReferenceStroke:
    """Synthetic stroke of ``duration`` s for a skier of ``body_weight`` N.

    The pushing leg starts at 0.6 body weight vertically and lifts off at 30 % of the stroke; its lateral
    (push) force is 0.45 of the vertical times ``lateral_scale`` and its along-ski force is a small
    friction-like −0.03 of the vertical.
    """
    if not duration > 0 or not body_weight > 0:
        raise ValueError(f"duration and body_weight must be positive, got {duration!r}, {body_weight!r}")
    tau = np.arange(0.0, duration, 1.0 / RATE)
    w = _window(tau, 0.3 * duration)
    fz = 0.6 * body_weight * w
    fy = 0.45 * lateral_scale * fz
    fx = -0.03 * fz
    x = tau / duration
    roll = np.radians(4.0 + 12.0 * (0.5 - 0.5 * np.cos(np.pi * x)))
    pitch = np.radians(14.0 + 6.0 * np.sin(np.pi * x))
    # knee: flexes from touch-down (decelerating, so the load rises above body weight), dwells near
    # 0.45 T and extends with an accelerating push to the end of the stroke (Figs. 3.7, 3.11)
    flex = np.where(
        x <= 0.45,
        18.0 + 22.0 * np.sin(np.pi * x / 0.9),
        40.0 - 12.5 * (1.0 - np.cos(np.pi * (x - 0.45) / 0.55)),
    )
    flex = np.radians(flex)
    return ReferenceStroke(
        tau=tau,
        push_force=np.stack([fx, fy, fz], axis=1),
        shank_roll=roll,
        shank_pitch=pitch,
        knee_flexion=flex,
        duration=float(duration),
    )


@dataclass(frozen=True)
class SyntheticSession:
    """Synthetic measurement arrays (no files) plus the truth they were made from."""

    force_rate: float
    left_force: FloatArray  # n×3, left ski axes, force of ski on foot [N]
    right_force: FloatArray
    marker_rate: float
    # "{left,right}_{ankle,knee,hip}" (m×3); NaN while that leg is not the modelled one
    markers: dict[str, FloatArray]
    stroke_starts: FloatArray  # true touch-down times [s]
    glide_sides: list[str]
    friction_ratio: float  # |F_along| / F_normal built into the gliding ski's force
    skating_angle_deg: float


def synthetic_session(
    strokes: int = 6,
    model: int = 2,
    preset: str = "field",
    noise_n: float = 5.0,
    marker_noise_m: float = 0.0,
    friction_ratio: float = 0.03,
    seed: int = 0,
    overrides: dict | None = None,
) -> SyntheticSession:
    """Realistic synthetic binding forces (1 kHz, both skis, 3 axes, Gaussian noise) and leg markers.

    Made with our own model: the gliding ski's force is the simulated ankle reaction expressed in that
    ski's axes, with an along-ski component of −``friction_ratio``·F_normal (eq. 2.24's quantity); the
    pushing ski's force is the reference push-off.  Markers of the gliding leg are the simulated ankle,
    knee and hip points (1 kHz); the other leg's markers are NaN (the model says nothing about it, like
    a marker gap).  A 50 ms lead-in and tail on the neighbouring ski let the segmentation see the first
    and last touch-down.
    """
    from xcski.engines.simulation.api import simulate

    if strokes < 1:
        raise ValueError(f"strokes must be ≥ 1, got {strokes!r}")
    ov = {"output_rate": RATE}
    ov.update(overrides or {})
    res = simulate(model=model, preset=preset, strokes=strokes, overrides=ov)
    rng = np.random.default_rng(seed)
    phi = np.radians(res.params["skating_angle_deg"])
    T = float(res.params["stroke_time"])
    bw = float(res.params["mass"]) * float(res.params["g"])
    setup = res.extra["_setup"]
    scale = float(setup.info.get("reference_lateral_scale", 1.0))
    ref = reference_stroke(T, bw, lateral_scale=scale)
    lead = int(0.05 * RATE)
    n_tot = lead + res.t.size + lead
    forces = {"left": np.zeros((n_tot, 3)), "right": np.zeros((n_tot, 3))}
    names = [f"{s}_{j}" for s in ("left", "right") for j in ("ankle", "knee", "hip")]
    markers = {name: np.full((n_tot, 3), np.nan) for name in names}
    sides: list[str] = []
    for k in range(strokes):
        m = np.flatnonzero(res.stroke_index == k)
        side = int(res.side[m[0]])
        glide, other = ("left", "right") if side > 0 else ("right", "left")
        sides.append(glide)
        heading = side * phi
        c, s = np.cos(heading), np.sin(heading)
        F = res.ankle_force[m]
        local = np.stack([c * F[:, 0] + s * F[:, 1], -s * F[:, 0] + c * F[:, 1], F[:, 2]], axis=1)
        local[:, 0] = -friction_ratio * local[:, 2]
        idx = lead + m
        forces[glide][idx] = local
        n = min(m.size, ref.tau.size)
        push = ref.push_force[:n].copy()
        push[:, 1] *= side
        forces[other][idx[:n]] = push
        for j, name in enumerate(("ankle", "knee", "hip")):
            markers[f"{glide}_{name}"][idx] = res.joint_points[m, j]
    # lead-in: the first pushing ski carries the skier; tail: the next ski touches down
    first_other = "right" if sides[0] == "left" else "left"
    p0 = ref.push_force[0].copy()
    p0[1] *= 1 if sides[0] == "left" else -1
    forces[first_other][:lead] = p0
    last_glide = sides[-1]
    nxt = "right" if last_glide == "left" else "left"
    forces[nxt][lead + res.t.size :] = [0.0, 0.0, float(np.max(res.ankle_force[:, 2]))]
    for key in forces:
        forces[key] = forces[key] + rng.normal(0.0, noise_n, forces[key].shape)
    if marker_noise_m > 0:
        for key in markers:
            markers[key] = markers[key] + rng.normal(0.0, marker_noise_m, markers[key].shape)
    return SyntheticSession(
        force_rate=RATE,
        left_force=forces["left"],
        right_force=forces["right"],
        marker_rate=RATE,
        markers=markers,
        stroke_starts=lead / RATE + res.stroke_start,
        glide_sides=sides,
        friction_ratio=friction_ratio,
        skating_angle_deg=float(res.params["skating_angle_deg"]),
    )
