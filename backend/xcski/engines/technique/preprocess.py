"""Pre-processing before DTW (thesis §4.3, §4.5): "orient results according to the same reference system,
correct baseline offset, perform DTW".

* :func:`map_axes` — channel/axis mapping between systems (axis swaps and sign flips).
* :func:`offset_correction` — baseline-offset correction.  Thesis §4.3: the standing knee angle should be
  about 180°; the system whose standing value is closest to that anatomical value is the reference and the
  other system is shifted by the difference.  ``method="mean"`` removes each signal's mean instead
  ("baseline removal", §4.4).
* :func:`resample` — to a common sampling rate (the two systems of §4.2 both ran at 120 Hz; ours need not).
* :func:`lowpass` — zero-phase Butterworth low-pass, 4th order, 12 Hz by default (Vicon processing, §4.2).
* :func:`trim_standstill` — every trial began with ≥ 3 s of standstill (§4.2); find where motion starts.
* :func:`split_cycles`, :func:`find_cycle_events`, :func:`events_from_times` — gait/stroke cycles from
  event times (c3d foot strikes, pole plants) or from signal peaks.
* :func:`cycle_outliers` — cycles whose length or shape is unlike the others, with the reason.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import signal as sps
from scipy.interpolate import CubicSpline

__all__ = [
    "CycleOutliers",
    "OffsetCorrection",
    "cycle_outliers",
    "events_from_times",
    "find_cycle_events",
    "lowpass",
    "map_axes",
    "offset_correction",
    "resample",
    "split_cycles",
    "standing_value",
    "trim_standstill",
]

FloatArray = NDArray[np.float64]


def _signal(name: str, a: ArrayLike, *, allow_2d: bool = True) -> FloatArray:
    arr = np.asarray(a, dtype=np.float64)
    if arr.ndim not in ((1, 2) if allow_2d else (1,)):
        raise ValueError(f"{name}: expected a 1-D signal{' or samples × channels' if allow_2d else ''}, "
                         f"got shape {arr.shape}")
    if arr.shape[0] == 0:
        raise ValueError(f"{name}: the signal is empty")
    bad = ~np.isfinite(arr)
    if bad.any():
        idx = np.argwhere(bad)[0]
        raise ValueError(f"{name}: non-finite value at sample {int(idx[0])}"
                         + (f", channel {int(idx[1])}" if arr.ndim == 2 else ""))
    return arr


def _positive(name: str, v: float) -> float:
    v = float(v)
    if not (np.isfinite(v) and v > 0):
        raise ValueError(f"{name} must be a positive finite number, got {v!r}")
    return v


def map_axes(data: ArrayLike, order: Sequence[int], signs: Sequence[float] | None = None) -> FloatArray:
    """Reorder and sign-flip channels: ``out[:, k] = signs[k] * data[:, order[k]]``.

    E.g. an IMU suit reporting knee flexion as −x and a camera system as +z: ``map_axes(imu, [0], [-1])``.
    """
    arr = _signal("data", data)
    if arr.ndim == 1:
        arr = arr[:, None]
    order = [int(o) for o in order]
    if not order:
        raise ValueError("map_axes: order is empty")
    for o in order:
        if not 0 <= o < arr.shape[1]:
            raise ValueError(f"map_axes: channel {o} does not exist (data has {arr.shape[1]} channels)")
    s = np.ones(len(order)) if signs is None else np.asarray(signs, dtype=np.float64)
    if s.shape != (len(order),):
        raise ValueError(f"map_axes: {len(order)} channels in order but {s.size} signs")
    if not np.all(np.isin(s, (-1.0, 1.0))):
        raise ValueError(f"map_axes: signs must be +1 or -1, got {s.tolist()}")
    return arr[:, order] * s


def standing_value(signal: ArrayLike, fs: float, standing_s: float = 1.0) -> float:
    """Median over the first ``standing_s`` seconds (the standstill that starts each trial, §4.2)."""
    x = _signal("signal", signal, allow_2d=False)
    fs = _positive("fs", fs)
    n = max(1, int(round(_positive("standing_s", standing_s) * fs)))
    return float(np.median(x[:n]))


@dataclass(frozen=True)
class OffsetCorrection:
    """Offset-corrected pair.  ``reference`` is ``"a"``, ``"b"`` or ``None`` (mean removal);
    ``offset_a``/``offset_b`` were *added* to the originals."""

    a: FloatArray
    b: FloatArray
    reference: str | None
    offset_a: float
    offset_b: float


def offset_correction(
    a: ArrayLike,
    b: ArrayLike,
    *,
    fs_a: float,
    fs_b: float,
    method: Literal["anatomical", "mean"] = "anatomical",
    anatomical: float | None = None,
    standing_s: float = 1.0,
) -> OffsetCorrection:
    """Correct the baseline offset between two systems measuring the same angle (thesis §4.3).

    ``method="anatomical"``: standing values ``s_a``, ``s_b`` (median of the first ``standing_s``
    seconds); the system with ``|s - anatomical|`` smallest is the reference; the other is shifted by
    ``s_ref - s_other`` so both stand at the same value.  ``anatomical`` is in the signals' unit
    (e.g. ``np.pi`` rad = 180° for a knee angle measured as the included angle, ``0`` for Plug-in Gait
    flexion).  ``method="mean"`` subtracts each signal's mean.
    """
    xa = _signal("a", a, allow_2d=False)
    xb = _signal("b", b, allow_2d=False)
    if method == "mean":
        oa, ob = -float(xa.mean()), -float(xb.mean())
        return OffsetCorrection(xa + oa, xb + ob, None, oa, ob)
    if method != "anatomical":
        raise ValueError(f"offset_correction: method must be 'anatomical' or 'mean', got {method!r}")
    if anatomical is None or not np.isfinite(anatomical):
        raise ValueError("offset_correction: method='anatomical' needs the anatomical standing value "
                         "(e.g. pi rad for a fully extended knee)")
    sa = standing_value(xa, fs_a, standing_s)
    sb = standing_value(xb, fs_b, standing_s)
    if abs(sa - anatomical) <= abs(sb - anatomical):
        return OffsetCorrection(xa, xb + (sa - sb), "a", 0.0, sa - sb)
    return OffsetCorrection(xa + (sb - sa), xb, "b", sb - sa, 0.0)


def resample(signal: ArrayLike, fs_in: float, fs_out: float,
             method: Literal["linear", "cubic"] = "linear") -> FloatArray:
    """Resample to ``fs_out`` on the grid ``t = k / fs_out`` covering ``[0, (N-1)/fs_in]``.

    Interpolation in time (linear, or a not-a-knot cubic spline) rather than FFT resampling, because
    recordings are not periodic and their ends must not ring.  Works on 1-D or samples × channels.
    """
    x = _signal("signal", signal)
    fs_in = _positive("fs_in", fs_in)
    fs_out = _positive("fs_out", fs_out)
    n = x.shape[0]
    t_in = np.arange(n) / fs_in
    n_out = int(np.floor((n - 1) / fs_in * fs_out + 1e-9)) + 1
    t_out = np.arange(n_out) / fs_out
    if method == "linear" or n < 4:
        if x.ndim == 1:
            return np.interp(t_out, t_in, x)
        return np.column_stack([np.interp(t_out, t_in, x[:, k]) for k in range(x.shape[1])])
    if method != "cubic":
        raise ValueError(f"resample: method must be 'linear' or 'cubic', got {method!r}")
    return CubicSpline(t_in, x, axis=0)(t_out)


def lowpass(signal: ArrayLike, fs: float, cutoff: float = 12.0, order: int = 4) -> FloatArray:
    """Zero-phase Butterworth low-pass (thesis §4.2: 4th order, 12 Hz, as Vicon's marker processing).

    The ``order``-th order design is run forwards and backwards (``sosfiltfilt``): no phase lag, so
    events keep their timing, and the magnitude response is |H|², i.e. exactly 0.5 at ``cutoff``.
    """
    x = _signal("signal", signal)
    fs = _positive("fs", fs)
    cutoff = _positive("cutoff", cutoff)
    if cutoff >= fs / 2:
        raise ValueError(f"lowpass: cutoff {cutoff} Hz must be below the Nyquist frequency {fs / 2} Hz")
    if int(order) < 1:
        raise ValueError(f"lowpass: order must be >= 1, got {order}")
    sos = sps.butter(int(order), cutoff, btype="low", fs=fs, output="sos")
    padlen = 3 * (2 * len(sos) + 1)
    if x.shape[0] <= padlen:
        raise ValueError(f"lowpass: the signal has {x.shape[0]} samples; the filter needs more than {padlen}")
    return sps.sosfiltfilt(sos, x, axis=0)


def trim_standstill(
    signal: ArrayLike,
    fs: float,
    *,
    quiet_s: float = 1.0,
    threshold: float | None = None,
) -> int:
    """Index of the first sample where motion starts after the initial standstill.

    The standing value is the median of the first ``quiet_s`` seconds; the signal has started moving at
    the first sample whose deviation from it (largest over channels) exceeds ``threshold``.  By default
    ``threshold = max(6·σ_noise, 1 % of the signal's range)`` with ``σ_noise = 1.4826·MAD`` of the quiet
    part (robust to a few spikes).  Raises ``ValueError`` if the signal never leaves the standstill.
    """
    x = _signal("signal", signal)
    fs = _positive("fs", fs)
    if x.ndim == 1:
        x = x[:, None]
    nq = max(1, int(round(_positive("quiet_s", quiet_s) * fs)))
    if nq >= x.shape[0]:
        raise ValueError(f"trim_standstill: quiet_s={quiet_s} s covers the whole signal "
                         f"({x.shape[0]} samples)")
    ref = np.median(x[:nq], axis=0)
    dev = np.abs(x - ref)
    if threshold is None:
        mad = np.median(np.abs(x[:nq] - ref), axis=0) * 1.4826
        span = np.ptp(x, axis=0)
        thr = np.maximum(6.0 * mad, 0.01 * span)
    else:
        thr = np.full(x.shape[1], _positive("threshold", threshold))
    moving = np.nonzero((dev > thr).any(axis=1))[0]
    if moving.size == 0:
        raise ValueError("trim_standstill: the signal never leaves the standstill")
    return int(moving[0])


def events_from_times(times: ArrayLike, fs: float, t0: float = 0.0) -> NDArray[np.int64]:
    """Event times (s) to sample indices: ``round((t - t0)·fs)``, sorted (e.g. c3d EVENT times with
    ``t0`` = time of the first frame)."""
    t = np.sort(_signal("times", times, allow_2d=False))
    return np.round((t - float(t0)) * _positive("fs", fs)).astype(np.int64)


def split_cycles(signal: ArrayLike, events: ArrayLike) -> list[FloatArray]:
    """Cut ``[e_k, e_{k+1})`` for consecutive events (e.g. foot strikes of one foot → gait cycles).

    A cycle is half-open so that cycle time = length / fs; events outside the signal raise.
    """
    x = _signal("signal", signal)
    e = np.asarray(events)
    if e.ndim != 1 or e.size < 2:
        raise ValueError("split_cycles: need at least two events (start and end of one cycle)")
    if not np.issubdtype(e.dtype, np.integer):
        if not np.all(np.isfinite(e)) or not np.all(e == np.round(e)):
            raise ValueError("split_cycles: events must be integer sample indices")
        e = e.astype(np.int64)
    if np.any(np.diff(e) <= 0):
        raise ValueError("split_cycles: events must be strictly increasing")
    if e[0] < 0 or e[-1] > x.shape[0]:
        raise ValueError(f"split_cycles: events span [{e[0]}, {e[-1]}] but the signal has "
                         f"{x.shape[0]} samples")
    return [x[int(a):int(b)].copy() for a, b in zip(e[:-1], e[1:], strict=True)]


def find_cycle_events(
    signal: ArrayLike,
    fs: float,
    *,
    min_period_s: float,
    kind: Literal["max", "min"] = "max",
    prominence: float | None = None,
) -> NDArray[np.int64]:
    """Cycle events from peaks (e.g. gyroscope minima at mid-stance, knee-flexion peaks, pole-force peaks).

    ``min_period_s`` is the shortest plausible cycle (peaks closer than that are merged, keeping the
    higher); ``prominence`` defaults to 30 % of the 5–95 % range so small wiggles are not events.
    """
    x = _signal("signal", signal, allow_2d=False)
    fs = _positive("fs", fs)
    dist = max(1, int(round(_positive("min_period_s", min_period_s) * fs)))
    if kind not in ("max", "min"):
        raise ValueError(f"find_cycle_events: kind must be 'max' or 'min', got {kind!r}")
    s = x if kind == "max" else -x
    if prominence is None:
        lo, hi = np.percentile(s, [5, 95])
        prominence = 0.3 * float(hi - lo)
    peaks, _ = sps.find_peaks(s, distance=dist, prominence=prominence if prominence > 0 else None)
    return peaks.astype(np.int64)


@dataclass(frozen=True)
class CycleOutliers:
    """Per cycle: ``length_z`` and ``shape_z`` (modified z-scores), ``flagged`` and the ``reasons`` in words
    ("" for an ordinary cycle)."""

    length_z: FloatArray
    shape_z: FloatArray
    flagged: NDArray[np.bool_]
    reasons: list[str]


def _modified_z(x: FloatArray) -> FloatArray:
    # Iglewicz & Hoaglin (1993), *How to Detect and Handle Outliers*: M = 0.6745 (x − median) / MAD, robust
    # to the outliers it looks for; MAD = 0 (most values equal) falls back to the mean absolute deviation
    # (1.253314 · mean|x − median| estimates σ for normal data, as 1.4826 · MAD does).
    med = float(np.median(x))
    mad = float(np.median(np.abs(x - med)))
    if mad > 0:
        return 0.6745 * (x - med) / mad
    mean_ad = float(np.mean(np.abs(x - med)))
    if mean_ad > 0:
        return (x - med) / (1.253314 * mean_ad)
    return np.zeros_like(x)


def cycle_outliers(lengths: ArrayLike, distances: ArrayLike | None = None, *, threshold: float = 3.5,
                   fs: float | None = None) -> CycleOutliers:
    """Mark cycles that are unlike the others of the same recording.

    ``lengths`` — samples per cycle (a missed or an extra event makes a cycle twice or half as long);
    ``distances`` — each cycle's DTW distance to the template (a marker swap, a stumble, a turn); a cycle
    is marked when the modified z-score of its length (either side) or of its distance (large side only)
    exceeds ``threshold`` (3.5, the authors' recommendation).  ``fs`` (Hz) puts seconds in the reasons.
    Needs at least 4 cycles to judge; fewer are never marked.
    """
    n = np.asarray(lengths, dtype=np.float64).reshape(-1)
    if np.any(~np.isfinite(n)) or np.any(n <= 0):
        raise ValueError("cycle_outliers: cycle lengths must be positive numbers")
    d = None if distances is None else np.asarray(distances, dtype=np.float64).reshape(-1)
    if d is not None and d.shape != n.shape:
        raise ValueError(f"cycle_outliers: {d.size} distances for {n.size} cycles")
    if not (np.isfinite(threshold) and threshold > 0):
        raise ValueError(f"cycle_outliers: threshold must be positive, got {threshold}")
    if n.size < 4:
        zeros = np.zeros(n.size)
        return CycleOutliers(zeros, zeros.copy(), np.zeros(n.size, dtype=bool), [""] * n.size)
    lz = _modified_z(n)
    sz = _modified_z(d) if d is not None else np.zeros(n.size)
    med = float(np.median(n))
    reasons = []
    for k in range(n.size):
        why = []
        if abs(lz[k]) > threshold:
            if fs:
                why.append(f"{'longer' if lz[k] > 0 else 'shorter'} than the others "
                           f"({n[k] / fs:.2f} s against a median of {med / fs:.2f} s)")
            else:
                why.append(f"{'longer' if lz[k] > 0 else 'shorter'} than the others "
                           f"({n[k]:.0f} against a median of {med:.0f} samples)")
        if sz[k] > threshold:
            why.append(f"shape unlike the others (DTW distance {sz[k]:.1f} robust SD above their median)")
        reasons.append("; ".join(why))
    return CycleOutliers(length_z=lz, shape_z=sz, flagged=np.array([bool(r) for r in reasons]),
                         reasons=reasons)
