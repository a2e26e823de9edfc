"""Synthetic knee-flexion recordings (c3d, Plug-in-Gait layout) — labelled *synthetic* wherever shown.

The knee flexion–extension curve of a gait or skating cycle is modelled as a sum of harmonics whose
shape follows the classic two-peak knee curve (loading response, swing peak); the technique "trend"
of the demo changes the swing peak and its timing week after week. Written with ezc3d, read back by
our own importer like any lab file.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np


def knee_flexion_cycle(
    phase: np.ndarray, peak_deg: float = 62.0, peak_phase: float = 0.72, loading_deg: float = 18.0
) -> np.ndarray:
    """Knee flexion (deg) over a cycle, phase in [0, 1): a loading bump at ~15 % and a swing peak."""
    loading = loading_deg * np.exp(-0.5 * ((phase - 0.15) / 0.07) ** 2)
    swing = (peak_deg - 5.0) * np.exp(-0.5 * ((phase - peak_phase) / 0.11) ** 2)
    return 5.0 + loading + swing


def write_knee_c3d(
    path: Path,
    *,
    peak_deg: float,
    peak_phase: float = 0.72,
    n_cycles: int = 6,
    cycle_s: float = 1.1,
    rate: float = 100.0,
    noise_deg: float = 0.6,
    seed: int = 0,
) -> None:
    """A c3d with RKneeAngles/LKneeAngles (deg, POINT:ANGLES) and Foot Strike events per side."""
    import ezc3d

    rng = np.random.default_rng(seed)
    durations = cycle_s * (1.0 + 0.03 * rng.standard_normal(n_cycles))
    starts = np.concatenate(([0.2], 0.2 + np.cumsum(durations)))
    total = float(starts[-1] + 0.3)
    t = np.arange(int(total * rate)) / rate
    right = np.full(t.size, 5.0)
    for k in range(n_cycles):
        inside = (t >= starts[k]) & (t < starts[k + 1])
        phase = (t[inside] - starts[k]) / durations[k]
        right[inside] = knee_flexion_cycle(phase, peak_deg + rng.normal(0, 1.0), peak_phase)
    right += noise_deg * rng.standard_normal(t.size)
    # The left leg runs half a cycle later (alternating legs), with the same technique.
    left = np.interp(t - 0.5 * cycle_s, t, right, left=5.0)
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [rate]
    labels = ["RKneeAngles", "LKneeAngles"]
    c["parameters"]["POINT"]["LABELS"]["value"] = labels
    c["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    pts = np.zeros((4, 2, t.size))
    pts[0, 0], pts[0, 1] = right, left  # Plug-in Gait: flexion/extension is the X component
    pts[3] = 1.0
    c["data"]["points"] = pts
    c.add_parameter("POINT", "ANGLES", labels)
    c.add_parameter("POINT", "ANGLE_UNITS", ["deg"])
    times = list(starts[: n_cycles + 1]) + list(starts[: n_cycles + 1] + 0.5 * cycle_s)
    contexts = ["Right"] * (n_cycles + 1) + ["Left"] * (n_cycles + 1)
    keep = [i for i, tt in enumerate(times) if tt < total]
    c.add_parameter("EVENT", "USED", [len(keep)])
    c.add_parameter("EVENT", "LABELS", ["Foot Strike"] * len(keep))
    c.add_parameter("EVENT", "CONTEXTS", [contexts[i] for i in keep])
    c.add_parameter("EVENT", "TIMES", np.array([[0.0] * len(keep), [times[i] for i in keep]]))
    c.add_parameter("SUBJECTS", "NAMES", ["synthetic"])
    c.write(str(path))
