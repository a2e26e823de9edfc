"""The result of a simulation run: frozen arrays plus JSON-friendly summary."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


MAX_PUSH_BW = 4.0  # a leg push above 4 body weights is far outside skating (peak ski forces 1.0–1.5 BW)


def plausibility_warnings(
    mean_speed: float, vertical_force: FloatArray, push_force: FloatArray, body_weight: float
) -> list[str]:
    """Sentences for a coach when a run leaves physical skiing: negative mean speed, a push above
    MAX_PUSH_BW body weights, a negative vertical binding force (the ski would have to pull the leg down)."""
    out = []
    if not np.isfinite(mean_speed):
        out.append("the mean speed is not a number: the run diverged")
    elif mean_speed < 0:
        out.append(
            f"the mean speed is negative ({mean_speed:.2f} m/s): the push does not move the skier forward "
            "against friction and drag"
        )
    peak = float(np.max(np.linalg.norm(push_force, axis=1))) if push_force.size else 0.0
    if peak > MAX_PUSH_BW * body_weight:
        out.append(
            f"the pushing leg's force peaks at {peak / body_weight:.1f} body weights, above the "
            f"{MAX_PUSH_BW:g} that any skating push stays under"
        )
    low = float(np.min(vertical_force)) if vertical_force.size else 0.0
    if low < 0:
        out.append(
            f"the vertical binding force becomes negative ({low:.0f} N): the ski would have to pull the leg "
            "down, which snow cannot do"
        )
    return out


@dataclass(frozen=True)
class SimulationResult:
    """Time series of a run (n samples).

    q, qd, qdd: n×18 (bodies ski, lower leg, upper leg; per body Rx, Ry, Rz, φ, θ, ψ).  lam: n×17 Lagrange
    multipliers (rows as in ``joints``).  applied_forces: n×3×3 external force on each body, gravity
    excluded (ski: friction; upper leg: drag + pushing-leg force).  ankle_force: force of the ski on the
    leg (global): +λ of the ankle rows, plus in model 1 the leg-extension constraint's reaction on body 3.
    binding_force: the gliding leg's binding force components (propulsive along travel X, lateral Y,
    vertical Z) = ankle_force.  com/com_speed: whole-model centre
    of mass.  joint_points: n×3×3 ankle, knee, hip.  stroke_index / side per sample (+1 left, −1 right).
    """

    t: FloatArray
    q: FloatArray
    qd: FloatArray
    qdd: FloatArray
    lam: FloatArray
    masses: FloatArray
    applied_forces: FloatArray
    gravity: FloatArray
    ankle_force: FloatArray
    com: FloatArray
    com_speed: FloatArray
    constraint_violation: FloatArray
    velocity_violation: FloatArray
    joint_points: FloatArray
    stroke_index: IntArray
    side: IntArray
    stroke_start: FloatArray
    mean_speed: float
    params: dict[str, Any]
    joints: dict[str, tuple[int, int]]
    measured_force: FloatArray | None = None
    measured_points: FloatArray | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def binding_force(self) -> FloatArray:
        return self.ankle_force

    def stroke(self, k: int) -> NDArray[np.bool_]:
        """Boolean mask of the samples of stroke k."""
        if not 0 <= k < self.stroke_start.size:
            raise ValueError(f"stroke {k} out of range 0..{self.stroke_start.size - 1}")
        return self.stroke_index == k

    def to_arrays(self) -> dict[str, np.ndarray]:
        out: dict[str, np.ndarray] = {
            "t": self.t,
            "q": self.q,
            "qd": self.qd,
            "qdd": self.qdd,
            "lam": self.lam,
            "masses": self.masses,
            "applied_forces": self.applied_forces,
            "gravity": self.gravity,
            "ankle_force": self.ankle_force,
            "com": self.com,
            "com_speed": self.com_speed,
            "constraint_violation": self.constraint_violation,
            "velocity_violation": self.velocity_violation,
            "joint_points": self.joint_points,
            "stroke_index": self.stroke_index,
            "side": self.side,
            "stroke_start": self.stroke_start,
            "mean_speed": np.asarray(self.mean_speed),
        }
        if self.measured_force is not None:
            out["measured_force"] = self.measured_force
        if self.measured_points is not None:
            out["measured_points"] = self.measured_points
        return out

    def summary(self) -> dict[str, Any]:
        """JSON-serialisable: mean speed, per-stroke peaks, agreement statistics, params."""
        from xcski.engines.fitting import bland_altman, pearson_r

        peaks = []
        for k in range(self.stroke_start.size):
            m = self.stroke(k)
            f = self.ankle_force[m]
            peaks.append(
                {
                    "stroke": k,
                    "side": "left" if int(self.side[m][0]) > 0 else "right",
                    "start": float(self.stroke_start[k]),
                    "peak_propulsive": float(np.max(f[:, 0])),
                    "peak_lateral": float(np.max(np.abs(f[:, 1]))),
                    "peak_vertical": float(np.max(f[:, 2])),
                    "peak_total": float(np.max(np.linalg.norm(f, axis=1))),
                    "mean_speed": float(np.mean(self.com_speed[m])),
                }
            )
        out: dict[str, Any] = {
            "mean_speed": float(self.mean_speed),
            "mean_com_speed": float(np.mean(self.com_speed)),
            "duration": float(self.t[-1] - self.t[0]),
            "max_constraint_violation": float(np.max(self.constraint_violation)),
            "max_velocity_violation": float(np.max(self.velocity_violation)),
            "strokes": peaks,
            "params": self.params,
        }
        if self.measured_force is not None:
            sim_tot = np.linalg.norm(self.ankle_force, axis=1)
            mea_tot = np.linalg.norm(self.measured_force, axis=1)
            ba = bland_altman(sim_tot, mea_tot)
            out["force_agreement"] = {
                "pearson_r_total": pearson_r(sim_tot, mea_tot),
                "pearson_r": {
                    ax: pearson_r(self.ankle_force[:, i], self.measured_force[:, i])
                    for i, ax in enumerate(("propulsive", "lateral", "vertical"))
                },
                "bland_altman_total": ba.as_dict(),
            }
        if self.measured_points is not None:
            table: dict[str, dict[str, float | None]] = {}
            for j, name in enumerate(("ankle", "knee", "hip")):
                sim = self.joint_points[:, j]
                mea = self.measured_points[:, j]
                # Table 3.2: agreement of the path in the X–Y and X–Z planes, as the Pearson r of the
                # coordinate across the travel direction; None when the measured point does not move in
                # it by 1 mm (e.g. the ankle's height on flat snow), where r would only correlate noise
                table[name] = {
                    plane: (pearson_r(sim[:, i], mea[:, i]) if np.ptp(mea[:, i]) > 1e-3 else None)
                    for plane, i in (("XY", 1), ("XZ", 2))
                }
            out["point_agreement"] = table
        out.update({k: v for k, v in self.extra.items() if isinstance(v, (int, float, str, list, dict))})
        return out
