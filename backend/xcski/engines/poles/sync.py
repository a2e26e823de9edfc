"""Three-tap synchronisation of the grip IMU, tip IMU and button logger (thesis §5.4.2; notes §1.4 c).

The athlete taps the pole on the ground three times at the start and three times at the end. Each tap is
an impact: a sharp peak in the acceleration magnitude of each IMU, a short press of the tip button. From
the six tap instants of a stream and of the reference stream a linear clock model
``t_ref = alpha·t_stream + beta`` is fitted by least squares (offset *and* clock-rate drift — the thesis
aligned the signals by hand with an offset only); the RMS of the fit residuals is the sync quality.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray

from .contacts import onsets
from .filtering import as_vectors, check_rate, index_to_time, prominent_peaks, row_norm

FloatArray = NDArray[np.float64]


class SyncError(ValueError):
    """The tap groups could not be found or paired."""


@dataclass(frozen=True)
class ClockFit:
    """``t_ref = alpha·t_stream + beta``; residuals (s) of the taps used."""

    alpha: float
    beta: float
    residuals: FloatArray
    stream_taps: FloatArray
    reference_taps: FloatArray
    manual: bool = False

    @property
    def residual_rms(self) -> float:
        return float(np.sqrt(np.mean(self.residuals**2))) if self.residuals.size else 0.0

    @property
    def drift_ppm(self) -> float:
        return (self.alpha - 1.0) * 1e6

    def to_reference(self, t: ArrayLike) -> FloatArray:
        return self.alpha * np.asarray(t, dtype=float) + self.beta

    def to_stream(self, t_ref: ArrayLike) -> FloatArray:
        return (np.asarray(t_ref, dtype=float) - self.beta) / self.alpha

    def summary(self) -> dict[str, Any]:
        return {
            "alpha": self.alpha,
            "beta_s": self.beta,
            "drift_ppm": self.drift_ppm,
            "residual_rms_ms": 1e3 * self.residual_rms,
            "residual_max_ms": 1e3 * float(np.max(np.abs(self.residuals))) if self.residuals.size else 0.0,
            "n_taps": int(self.residuals.size),
            "manual": self.manual,
        }


def _groups(times: FloatArray, name: str, n_taps: int, max_gap: float) -> FloatArray:
    """First ``n_taps`` and last ``n_taps`` events, each group with consecutive gaps ≤ ``max_gap``."""
    if times.size < 2 * n_taps:
        raise SyncError(
            f"{name}: found {times.size} tap candidates, need {n_taps} at the start and {n_taps} at the end"
        )
    start, end = times[:n_taps], times[-n_taps:]
    for label, grp in (("start", start), ("end", end)):
        gaps = np.diff(grp)
        if np.any(gaps > max_gap):
            raise SyncError(
                f"{name}: the {n_taps} {label} taps are not a group "
                f"(gaps {np.round(gaps, 3).tolist()} s > {max_gap} s)"
            )
    return np.concatenate([start, end])


def imu_taps(
    time: ArrayLike,
    acc: ArrayLike,
    rate: float,
    n_taps: int = 3,
    threshold: float | None = None,
    min_separation: float = 0.2,
    max_gap: float = 1.5,
    name: str = "imu",
) -> FloatArray:
    """Tap instants (s, the stream's clock) from the acceleration magnitude: impact onsets (half-height).

    ``threshold`` (m/s², peak prominence of ‖f‖) defaults to 40 % of the largest peak of the recording but
    at least 1.5 g: a tap is an impact, and sensor noise or arm swing must never pass for one.
    """
    rate = check_rate(rate)
    t = np.asarray(time, dtype=float).reshape(-1)
    a = as_vectors(f"{name} acc", acc, t.size)
    mag = row_norm(a)
    if threshold is None:
        # max(mag − median) = max(mag) − median exactly (rounding is monotone), without an n-sized temporary
        thr = max(0.4 * (float(np.max(mag)) - float(np.median(mag))), 1.5 * 9.80665)
    else:
        thr = float(threshold)
    pk = prominent_peaks(
        mag,
        thr,
        distance=max(1, int(round(min_separation * rate))),
        wlen=max(3, int(round(0.15 * rate)) | 1),
    )
    if pk.size < 2 * n_taps:
        raise SyncError(f"{name}: found {pk.size} impacts above {thr:.1f} m/s², need {2 * n_taps} taps")
    times = index_to_time(onsets(mag, pk, rate), t)
    return _groups(times, name, n_taps, max_gap)


def button_taps(
    press_times: ArrayLike, n_taps: int = 3, max_gap: float = 1.5, name: str = "button"
) -> FloatArray:
    """Tap instants of the button stream: the first and last ``n_taps`` debounced presses."""
    return _groups(np.sort(np.asarray(press_times, dtype=float)), name, n_taps, max_gap)


def fit_clock(stream_taps: ArrayLike, reference_taps: ArrayLike, drift: bool = True) -> ClockFit:
    """Least-squares ``t_ref = alpha·t_stream + beta`` from paired taps (``drift=False``: alpha = 1)."""
    ts = np.asarray(stream_taps, dtype=float).reshape(-1)
    tr = np.asarray(reference_taps, dtype=float).reshape(-1)
    if ts.size != tr.size:
        raise SyncError(f"tap counts differ: stream {ts.size}, reference {tr.size}")
    if ts.size < (3 if drift else 1):
        raise SyncError(f"need at least {3 if drift else 1} paired taps, got {ts.size}")
    if drift:
        A = np.column_stack([ts, np.ones_like(ts)])
        (alpha, beta), *_ = np.linalg.lstsq(A, tr, rcond=None)
    else:
        alpha, beta = 1.0, float(np.mean(tr - ts))
    res = tr - (alpha * ts + beta)
    return ClockFit(float(alpha), float(beta), res, ts, tr)


def manual_clock(offset: float, alpha: float = 1.0) -> ClockFit:
    """A user-supplied clock model (overrides tap sync): ``t_ref = alpha·t_stream + offset``."""
    if not np.isfinite(offset) or not np.isfinite(alpha) or alpha <= 0:
        raise ValueError(
            f"manual clock needs a finite offset and a positive alpha, got {offset!r}, {alpha!r}"
        )
    return ClockFit(float(alpha), float(offset), np.zeros(0), np.zeros(0), np.zeros(0), manual=True)


def resample(
    stream_time: ArrayLike, values: ArrayLike, clock: ClockFit, reference_time: ArrayLike, hold: bool = False
) -> FloatArray:
    """Values of a stream at reference instants (linear interpolation; ``hold=True``: last sample, for 0/1
    streams). Outside the stream's span the edge value is held."""
    ts = clock.to_reference(stream_time)
    v = np.asarray(values, dtype=float)
    tr = np.asarray(reference_time, dtype=float)
    if hold:
        k = np.clip(np.searchsorted(ts, tr, side="right") - 1, 0, ts.size - 1)
        return v[k]
    if v.ndim == 1:
        return np.interp(tr, ts, v)
    if tr.ndim == 1 and tr.size > 1 and np.all(tr[1:] >= tr[:-1]) and np.all(ts[1:] > ts[:-1]):
        # sorted reference and stream times (every real recording): one compiled merge pass for all
        # columns, np.interp's result without a binary search per sample and column
        vc = np.ascontiguousarray(v, dtype=float)
        return interp_rows(np.ascontiguousarray(tr), np.ascontiguousarray(ts), vc)
    return np.column_stack([np.interp(tr, ts, v[:, i]) for i in range(v.shape[1])])


# ---- compiled kernels (numba, cache=True): the inner loops of this module's functions ----------


@nb.njit(cache=True)
def interp_rows(t_ref: FloatArray, t_stream: FloatArray, v: FloatArray) -> FloatArray:
    """``np.interp`` of every column of v (strictly increasing ``t_stream``) at non-decreasing ``t_ref``,
    ends held, in one merge pass instead of a binary search per sample and column."""
    n = t_ref.shape[0]
    m, c = v.shape
    out = np.empty((n, c))
    i = 0
    for k in range(n):
        x = t_ref[k]
        if x <= t_stream[0]:
            for j in range(c):
                out[k, j] = v[0, j]
            continue
        if x >= t_stream[m - 1]:
            for j in range(c):
                out[k, j] = v[m - 1, j]
            continue
        while t_stream[i + 1] <= x:  # both sorted: the segment only moves forward (x < t_stream[m − 1])
            i += 1
        f = (x - t_stream[i]) / (t_stream[i + 1] - t_stream[i])
        for j in range(c):
            out[k, j] = v[i, j] + f * (v[i + 1, j] - v[i, j])
    return out
