"""Synthetic measurement sessions made with our own model (for tests, the demo and docs).

Above the pipeline: it runs :func:`simulate` and dresses the result as binding forces and markers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from xcski.engines.simulation.pipeline import simulate
from xcski.engines.simulation.reference import RATE, reference_stroke

FloatArray = NDArray[np.float64]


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
