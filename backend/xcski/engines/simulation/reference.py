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
    tau = np.arange(0.0, duration, 1.0 / RATE, dtype=np.float64)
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
