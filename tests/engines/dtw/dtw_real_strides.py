"""Real strides for the DTW tests and benchmarks: the foot's sagittal (pitch) angle of gaitmap's 2×20 m
walk, one cycle per heel strike to heel strike (MIT, MaD Lab FAU; see ../shared/data/external/gaitmap).

The pitch angle is the medio-lateral gyroscope (``gyr_y`` in gaitmap's sensor frame, deg/s, 204.8 Hz)
integrated over each stride between the mocap-derived mid-stance instants (``min_vel``: the foot rests
flat, angle 0) with the integration drift removed linearly, the usual zero-velocity update of foot-IMU
gait analysis (Peruzzi, Della Croce & Cereatti 2011, *J. Biomech.* 44:1991).  Cycles are then cut at the
initial contacts (``ic``), so stance is about 0–62 % of the cycle and swing 62–100 %, as for a knee angle.
Strides at the turn and at the bout ends (not contiguous with their neighbours) are left out.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

FS = 204.8
COLUMN = {"left": 9, "right": 10}


def foot_pitch_strides(external_dir: Path, foot: str = "left") -> tuple[list[np.ndarray], np.ndarray]:
    """``(cycles, toe_off)``: pitch-angle cycles (deg) and each cycle's toe-off as a fraction of it."""
    root = external_dir / "gaitmap"
    data = np.loadtxt(root / "imu_sample.csv", delimiter=",", skiprows=2)
    ev = np.genfromtxt(root / "stride_events_sample.csv", delimiter=",", skip_header=1, dtype=None,
                       encoding=None)
    rows = np.array([(r[2], r[3], r[4], r[5]) for r in ev if r[1] == foot], dtype=np.float64)
    start, end, ic, tc = (rows[:, k].astype(np.int64) for k in range(4))
    gyr = data[:, COLUMN[foot]]
    pitch = np.full(gyr.size, np.nan)
    for a, b in zip(start, end, strict=True):
        w = gyr[a:b + 1]
        ang = np.concatenate(([0.0], np.cumsum(0.5 * (w[1:] + w[:-1])) / FS))
        pitch[a:b + 1] = ang - np.linspace(0.0, ang[-1], ang.size)  # zero at both mid-stance instants
    cycles, toe_off = [], []
    for k in range(start.size - 1):
        if start[k + 1] != end[k]:  # a gap between strides (turn, end of a bout)
            continue
        a, b = int(ic[k]), int(ic[k + 1])
        if b - a > 1.6 * np.median(end - start):  # the turning stride
            continue
        cycles.append(pitch[a:b].copy())
        toe_off.append((tc[k + 1] - a) / (b - a))
    return cycles, np.array(toe_off)
