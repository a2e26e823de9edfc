"""Calibration and low-pass filtering of pole IMU signals (thesis §5.3).

The thesis calibrates bias and cross-axis sensitivity in the lab and then applies a first-order Butterworth
low-pass at 10 Hz. Offline we apply it zero-phase (forward–backward): the causal filter delays a 1-Hz swing
by ~16 ms and an impact peak by 5–10 ms, more than the event accuracy being claimed (notes §1.4 a).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.ndimage import uniform_filter1d
from scipy.signal import butter, find_peaks, sosfilt, sosfilt_zi

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

G = 9.80665  # standard gravity, m/s²


@lru_cache(maxsize=64)
def _butter_sos_cached(order: int, wn: float) -> FloatArray:
    sos = np.ascontiguousarray(butter(order, wn, output="sos"), dtype=float)
    sos.setflags(write=False)
    return sos


def butter_sos(order: int, wn: float) -> FloatArray:
    """``scipy.signal.butter(order, wn, output="sos")``, designed once per (order, wn): the design costs
    ~1 ms, more than filtering a minute of data, and the engine asks for the same few filters every call.
    Each caller gets its own (writable: scipy's sosfilt insists) copy of the cached design."""
    return _butter_sos_cached(int(order), float(wn)).copy()


@lru_cache(maxsize=64)
def _sos_zi_cached(key: bytes, shape: tuple[int, int]) -> FloatArray:
    zi = np.ascontiguousarray(sosfilt_zi(np.frombuffer(key).reshape(shape)), dtype=float)
    zi.setflags(write=False)
    return zi


def as_vectors(name: str, x: ArrayLike, n: int | None = None) -> FloatArray:
    """Validate an n×3 float array of finite samples; ``name`` is used in the error message."""
    a = np.asarray(x, dtype=float)
    if a.ndim == 2 and not a.flags.c_contiguous:  # the compiled passes read rows: give them C order
        a = np.ascontiguousarray(a)
    if a.ndim != 2 or a.shape[1] != 3:
        raise ValueError(f"{name}: expected an n×3 array (one row per sample), got shape {a.shape}")
    if a.shape[0] < 2:
        raise ValueError(f"{name}: need at least 2 samples, got {a.shape[0]}")
    if n is not None and a.shape[0] != n:
        raise ValueError(f"{name}: has {a.shape[0]} samples but the other stream has {n}")
    # a finite sum proves every element finite (NaN and ±inf propagate) in one SIMD pass; only when it is
    # not (a bad sample, or an overflow of huge finite values) is the element-wise mask built
    if not np.isfinite(a.sum()) and not np.isfinite(a).all():
        row = int(np.flatnonzero((~np.isfinite(a)).any(axis=1))[0])
        raise ValueError(f"{name}: non-finite value at sample {row}")
    return a


def index_to_time(x: ArrayLike, t: FloatArray) -> FloatArray:
    """Times at fractional sample indices x on the time base t — ``np.interp(x, arange(n), t)`` without the
    n-sized index array: linear between samples, ends held."""
    xc = np.clip(np.asarray(x, dtype=float), 0.0, t.size - 1)
    if t.size < 2:
        return np.full(xc.shape, float(t[0]) if t.size else np.nan)
    i = np.minimum(np.floor(xc).astype(np.int64), t.size - 2)
    return t[i] + (xc - i) * (t[i + 1] - t[i])


def prominent_peaks(
    x: FloatArray, prominence: float, distance: int | None = None, wlen: int | None = None
) -> NDArray[np.int64]:
    """``scipy.signal.find_peaks(x, prominence=, distance=, wlen=)`` indices, with an exact shortcut.

    A peak's prominence is its height above a base that is a sample of x, so every peak that can pass
    has x[p] ≥ min(x) + prominence. scipy applies ``height`` before ``distance`` and a peak is only ever
    suppressed by a *higher* one within ``distance``, so dropping the lower peaks first cannot change which
    of the others survive (up to the order of exactly equal heights, which numpy's sort leaves open
    anyway) — but it spares sorting the ~10⁶ noise maxima of an hour at 1 kHz.
    """
    if x.size == 0:
        return np.zeros(0, dtype=np.int64)
    pk, _ = find_peaks(
        x, height=float(np.min(x)) + float(prominence), prominence=prominence, distance=distance, wlen=wlen
    )
    return pk.astype(np.int64)


def check_rate(rate: float) -> float:
    r = float(rate)
    if not np.isfinite(r) or r <= 0:
        raise ValueError(f"rate must be a positive sampling rate in Hz, got {rate!r}")
    return r


def filtfilt_sos(
    sos: FloatArray,
    x: ArrayLike,
    padlen: int | None = None,
    padtype: str = "odd",
    out: FloatArray | None = None,
) -> FloatArray:
    """Forward–backward sos filtering along axis 0 with scipy's ``sosfiltfilt`` conventions (edge padding,
    steady-state initial conditions), run by one compiled kernel that builds the padding on the fly and
    needs no n-sized temporary. ``out`` (same shape as x, float64; may be x itself) receives the result.
    Checked against ``scipy.signal.sosfiltfilt`` in the tests."""
    a = np.asarray(x, dtype=float)
    if a.ndim not in (1, 2):
        raise ValueError(f"filtfilt_sos: expected a 1-D or 2-D array, got shape {a.shape}")
    if padtype not in ("odd", "even"):
        raise ValueError(f"filtfilt_sos: padtype must be 'odd' or 'even', got {padtype!r}")
    one_d = a.ndim == 1
    a2 = a[:, None] if one_d else a
    n = a2.shape[0]
    if padlen is None:  # scipy's default: 3 × the number of taps, first-order sections counted as such
        ntaps = 2 * sos.shape[0] + 1 - min(int((sos[:, 2] == 0).sum()), int((sos[:, 5] == 0).sum()))
        padlen = 3 * ntaps
    padlen = int(min(max(padlen, 0), n - 1))
    if out is None:
        y = np.empty(a.shape)
    else:
        if out.shape != a.shape or out.dtype != np.float64:
            raise ValueError(f"filtfilt_sos: out must be float64 of shape {a.shape}")
        y = out
    y2 = y[:, None] if one_d else y
    sos_c = np.ascontiguousarray(sos, dtype=float)
    zi = _sos_zi_cached(sos_c.tobytes(), (int(sos_c.shape[0]), int(sos_c.shape[1]))).copy()
    filtfilt_columns(sos_c, a2, padlen, padtype == "odd", zi, y2)
    return y


def lowpass_slow(
    x: ArrayLike, rate: float, cutoff: float, order: int = 2, padtime: float = 0.0
) -> FloatArray:
    """Zero-phase low-pass for cut-offs far below the sample rate: block means down to ≥ 40·cutoff
    (and ≥ 25 Hz), filter there, interpolate back. The block mean is a boxcar with negligible loss at the
    cut-off (sinc(b·f/rate) ≈ 1), so this matches full-rate filtering while touching each sample once."""
    rate = check_rate(rate)
    a = np.asarray(x, dtype=float)
    one_d = a.ndim == 1
    a2 = a[:, None] if one_d else a
    n = a2.shape[0]
    b = int(max(1, np.floor(rate / max(40.0 * cutoff, 25.0))))
    m = n // b
    if b == 1 or m < 8:
        sos = butter_sos(order, min(cutoff, 0.45 * rate) / (rate / 2))
        y = filtfilt_sos(sos, a2, padlen=int(padtime * rate), padtype="even")
    else:
        head = block_mean(np.ascontiguousarray(a2), b)
        r2 = rate / b
        sos = butter_sos(order, min(cutoff, 0.45 * r2) / (r2 / 2))
        yd = filtfilt_sos(sos, head, padlen=int(padtime * r2), padtype="even")
        y = upsample_linear(np.ascontiguousarray(yd), b, n)
    return y[:, 0] if one_d else y


def lowpass(
    x: ArrayLike,
    rate: float,
    cutoff: float = 10.0,
    order: int = 1,
    zero_phase: bool = True,
    *,
    out: FloatArray | None = None,
) -> FloatArray:
    """Butterworth low-pass along axis 0 (thesis §5.3: first order, 10 Hz).

    ``zero_phase=True`` runs the filter forward and backward (no delay, squared magnitude: |H|² = 0.990 at
    1 Hz for 1st order/10 Hz); ``False`` is the causal filter the thesis describes. ``out`` (zero-phase
    only; float64, x's shape, may be x itself) receives the result without allocating.
    """
    rate = check_rate(rate)
    a = np.asarray(x, dtype=float)
    if order < 1:
        raise ValueError(f"lowpass: order must be ≥ 1, got {order}")
    if not 0 < cutoff < rate / 2:
        raise ValueError(
            f"lowpass: cutoff {cutoff} Hz must lie between 0 and the Nyquist frequency {rate / 2} Hz"
        )
    sos = butter_sos(order, cutoff / (rate / 2))
    if zero_phase:
        padlen = min(a.shape[0] - 1, 3 * (2 * sos.shape[0] + 1) * 10)
        return filtfilt_sos(sos, a, padlen=padlen, out=out)
    if out is not None:
        raise ValueError("lowpass: out= is only supported for the zero-phase filter")
    # causal: start from the first sample's steady state so the output does not ramp up from zero
    zi0 = sosfilt_zi(sos)
    zi = zi0[:, :, None] * a[0][None, None, :] if a.ndim == 2 else zi0 * a[0]
    y, _ = sosfilt(sos, a, axis=0, zi=zi)
    return np.asarray(y)


def detect_rest(
    acc: ArrayLike,
    gyro: ArrayLike,
    rate: float,
    window: float = 1.0,
    gyro_std: float = np.deg2rad(2.0),
    gyro_abs: float = np.deg2rad(2.0),
    acc_std: float = 0.5,
    acc_dev: float = 0.6,
) -> BoolArray:
    """Rest (quasi-static) samples: gyro and accelerometer steady over a centred ``window`` (s).

    Thresholds follow the spirit of VQF's rest detection (Laidig & Seel 2023: 2 °/s, 0.5 m/s²), applied to
    10-Hz zero-phase low-passed signals so that they do not depend on sample rate or noise density (the
    McGinnis gates do, notes §1.1). ``gyro_abs`` bounds the mean rate, which admits any realistic MEMS bias.
    """
    rate = check_rate(rate)
    a = as_vectors("acc", acc)
    g = as_vectors("gyro", gyro, a.shape[0])
    # statistics on block means at ≥ 50 Hz: the 10-Hz band is all the test looks at, and a 1-kHz
    # recording then costs a twentieth
    n_full = a.shape[0]
    blk = int(max(1, np.floor(rate / 50.0)))
    m = n_full // blk
    if blk > 1 and m >= 8:
        a = block_mean(a, blk)
        g = block_mean(g, blk)
        rate_d = rate / blk
    else:
        blk, rate_d = 1, rate
    cut = min(10.0, 0.45 * rate_d)
    al = lowpass(a, rate_d, cut, order=2)
    gl = lowpass(g, rate_d, cut, order=2)
    n = max(3, int(round(window * rate_d)))
    gm = uniform_filter1d(gl, n, axis=0, mode="nearest")
    am = uniform_filter1d(al, n, axis=0, mode="nearest")
    # running variances; clip the round-off negatives of the running mean before the square root
    gv = np.maximum(uniform_filter1d(np.sum((gl - gm) ** 2, axis=1), n, mode="nearest"), 0.0)
    av = np.maximum(uniform_filter1d(np.sum((al - am) ** 2, axis=1), n, mode="nearest"), 0.0)
    rest = (
        (np.sqrt(gv) < gyro_std)
        & (np.linalg.norm(gm, axis=1) < gyro_abs)
        & (np.sqrt(av) < acc_std)
        & (np.abs(np.linalg.norm(am, axis=1) - G) < acc_dev)
    )
    if blk == 1:
        return rest
    out = np.zeros(n_full, dtype=bool)
    out[: m * blk] = np.repeat(rest, blk)
    out[m * blk :] = rest[-1]
    return out


def runs(mask: BoolArray, min_length: int = 1) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Start and end (exclusive) indices of the True runs of ``mask`` at least ``min_length`` long."""
    return true_runs(np.ascontiguousarray(mask, dtype=bool).reshape(-1), int(min_length))


@dataclass(frozen=True)
class Calibration:
    """Per-axis sensor model ``true = (raw − bias) / scale`` for accelerometer and gyro (SI units)."""

    acc_bias: FloatArray
    acc_scale: FloatArray
    gyro_bias: FloatArray
    gyro_scale: FloatArray

    def apply(self, acc: ArrayLike, gyro: ArrayLike) -> tuple[FloatArray, FloatArray]:
        a = as_vectors("acc", acc)
        g = as_vectors("gyro", gyro, a.shape[0])
        return (a - self.acc_bias) / self.acc_scale, (g - self.gyro_bias) / self.gyro_scale

    def summary(self) -> dict[str, list[float]]:
        return {
            "acc_bias": self.acc_bias.tolist(),
            "acc_scale": self.acc_scale.tolist(),
            "gyro_bias": self.gyro_bias.tolist(),
            "gyro_scale": self.gyro_scale.tolist(),
        }


def calibrate(
    acc: ArrayLike,
    gyro: ArrayLike,
    rate: float,
    static: ArrayLike | slice | None = None,
    acc_bias: ArrayLike | None = None,
    acc_scale: ArrayLike | None = None,
    gyro_scale: ArrayLike | None = None,
) -> Calibration:
    """Gyro bias from a static period; accelerometer bias/scale only when a lab calibration is supplied.

    ``static`` is a boolean mask or a slice of samples known to be still; by default the first rest run found
    by :func:`detect_rest`. A single static pose cannot separate accelerometer bias from tilt, so the
    accelerometer is left as is unless ``acc_bias``/``acc_scale`` come from a multi-pose lab calibration
    (thesis §5.3: calibrated beforehand in the lab).
    """
    a = as_vectors("acc", acc)
    g = as_vectors("gyro", gyro, a.shape[0])
    if static is None:
        start, end = runs(detect_rest(a, g, rate), min_length=max(2, int(0.5 * check_rate(rate))))
        if start.size == 0:
            raise ValueError(
                "calibrate: no static period found (need ≥ 0.5 s of rest); pass static= explicitly"
            )
        sel = slice(int(start[0]), int(end[0]))
        gb = g[sel].mean(axis=0)
    else:
        sel_arr = g[static if isinstance(static, slice) else np.asarray(static)]
        if sel_arr.shape[0] < 2:
            raise ValueError("calibrate: the static selection holds fewer than 2 samples")
        gb = sel_arr.mean(axis=0)

    def vec(name: str, v: ArrayLike | None, default: float) -> FloatArray:
        if v is None:
            return np.full(3, default)
        arr = np.asarray(v, dtype=float).reshape(-1)
        if arr.size != 3 or not np.all(np.isfinite(arr)):
            raise ValueError(f"calibrate: {name} must be 3 finite numbers, got {v!r}")
        if "scale" in name and np.any(arr <= 0):
            raise ValueError(f"calibrate: {name} must be positive, got {v!r}")
        return arr

    return Calibration(
        acc_bias=vec("acc_bias", acc_bias, 0.0),
        acc_scale=vec("acc_scale", acc_scale, 1.0),
        gyro_bias=np.asarray(gb, dtype=float),
        gyro_scale=vec("gyro_scale", gyro_scale, 1.0),
    )


# ---- compiled kernels (numba, cache=True): the inner loops of this module's functions ----------


@nb.njit(cache=True)
def row_norm(x: FloatArray) -> FloatArray:
    n = x.shape[0]
    out = np.empty(n)
    for k in range(n):
        out[k] = np.sqrt(x[k, 0] * x[k, 0] + x[k, 1] * x[k, 1] + x[k, 2] * x[k, 2])
    return out


@nb.njit(cache=True)
def block_mean(x: FloatArray, b: int) -> FloatArray:
    """Means of consecutive blocks of ``b`` rows (the tail shorter than b is dropped)."""
    n, c = x.shape
    m = n // b
    out = np.zeros((m, c))
    for i in range(m):
        for k in range(i * b, (i + 1) * b):
            for j in range(c):
                out[i, j] += x[k, j]
        for j in range(c):
            out[i, j] /= b
    return out


@nb.njit(cache=True)
def upsample_linear(y: FloatArray, b: int, n: int) -> FloatArray:
    """Linear interpolation from block centres ((i + ½)·b − ½) back to n samples; ends held."""
    m, c = y.shape
    out = np.empty((n, c))
    half = 0.5 * (b - 1)
    for k in range(n):
        pos = (k - half) / b
        if pos <= 0.0:
            for j in range(c):
                out[k, j] = y[0, j]
        elif pos >= m - 1:
            for j in range(c):
                out[k, j] = y[m - 1, j]
        else:
            i = int(pos)
            f = pos - i
            for j in range(c):
                out[k, j] = (1.0 - f) * y[i, j] + f * y[i + 1, j]
    return out


@nb.njit(cache=True)
def true_runs(mask: NDArray[np.bool_], min_length: int) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Start and end (exclusive) indices of the True runs of ``mask`` at least ``min_length`` long."""
    n = mask.shape[0]
    starts = np.empty(n // 2 + 1, dtype=np.int64)
    ends = np.empty(n // 2 + 1, dtype=np.int64)
    m = 0
    k = 0
    while k < n:
        if mask[k]:
            s = k
            while k < n and mask[k]:
                k += 1
            if k - s >= min_length:
                starts[m] = s
                ends[m] = k
                m += 1
        else:
            k += 1
    return starts[:m].copy(), ends[:m].copy()


@nb.njit(cache=True, inline="always")
def _biquad_step3(
    sos: FloatArray, z: FloatArray, va: float, vb: float, vc: float
) -> tuple[float, float, float]:
    """One sample of three columns through the biquad cascade (transposed direct form II, as scipy's
    sosfilt); ``z[s]`` holds section s's two states per column (a, b, c interleaved)."""
    for s in range(sos.shape[0]):
        b0, b1, b2, a1, a2 = sos[s, 0], sos[s, 1], sos[s, 2], sos[s, 4], sos[s, 5]
        oa, ob, oc = b0 * va + z[s, 0], b0 * vb + z[s, 2], b0 * vc + z[s, 4]
        z[s, 0] = b1 * va - a1 * oa + z[s, 1]
        z[s, 2] = b1 * vb - a1 * ob + z[s, 3]
        z[s, 4] = b1 * vc - a1 * oc + z[s, 5]
        z[s, 1], z[s, 3], z[s, 5] = b2 * va - a2 * oa, b2 * vb - a2 * ob, b2 * vc - a2 * oc
        va, vb, vc = oa, ob, oc
    return va, vb, vc


@nb.njit(cache=True, inline="always")
def _steady_state3(z: FloatArray, zi: FloatArray, ea: float, eb: float, ec: float) -> None:
    """Start every section from its steady state ``zi`` scaled by the first input of each column."""
    for s in range(zi.shape[0]):
        z[s, 0], z[s, 1] = zi[s, 0] * ea, zi[s, 1] * ea
        z[s, 2], z[s, 3] = zi[s, 0] * eb, zi[s, 1] * eb
        z[s, 4], z[s, 5] = zi[s, 0] * ec, zi[s, 1] * ec


@nb.njit(cache=True)
def filtfilt_columns(
    sos: FloatArray, x: FloatArray, padlen: int, odd: bool, zi: FloatArray, out: FloatArray
) -> None:
    """Zero-phase sos filtering along axis 0 of x (n×c) into ``out`` (may be x itself: in place).

    Exactly scipy's ``sosfiltfilt``: an odd (or even) reflection of ``padlen`` samples at both ends, the
    forward pass started from the steady state ``zi·ext[0]``, the backward pass from ``zi·y_fwd[-1]``, the
    padding cut off. The padding is generated on the fly and the forward outputs of the right padding are
    the only extra storage (padlen×3), so a 1-h, 1-kHz signal is filtered without any n-sized temporary.
    The one filter of the engine (issue 17): columns run three at a time side by side, so that their
    independent recursions overlap in the CPU pipeline (a last group of one or two columns repeats its
    last column: the same arithmetic, written twice).
    """
    n, c = x.shape
    p = padlen
    # right-padding sources x[n-2-i] (i < p) and the end values, saved before `out` may overwrite x
    src = np.empty((p + 1, c))
    for i in range(p + 1):
        for j in range(c):
            src[i, j] = x[n - 1 - i, j]
    tail = np.empty((max(p, 1), 3))
    z = np.empty((sos.shape[0], 6))
    for g in range(0, c, 3):
        ja, jb, jc = g, min(g + 1, c - 1), min(g + 2, c - 1)
        xa, xb, xc = x[0, ja], x[0, jb], x[0, jc]
        if p > 0:
            ea, eb, ec = x[p, ja], x[p, jb], x[p, jc]
            if odd:
                ea, eb, ec = 2.0 * xa - ea, 2.0 * xb - eb, 2.0 * xc - ec
        else:
            ea, eb, ec = xa, xb, xc
        _steady_state3(z, zi, ea, eb, ec)
        # forward over the left padding ext[i] = (2·x0 −) x[p − i]
        for i in range(p):
            va, vb, vc = x[p - i, ja], x[p - i, jb], x[p - i, jc]
            if odd:
                va, vb, vc = 2.0 * xa - va, 2.0 * xb - vb, 2.0 * xc - vc
            _biquad_step3(sos, z, va, vb, vc)
        # forward over the signal
        for k in range(n):
            oa, ob, oc = _biquad_step3(sos, z, x[k, ja], x[k, jb], x[k, jc])
            out[k, ja], out[k, jb], out[k, jc] = oa, ob, oc
        # forward over the right padding ext = (2·x_{n−1} −) x[n − 2 − i]
        for i in range(p):
            va, vb, vc = src[i + 1, ja], src[i + 1, jb], src[i + 1, jc]
            if odd:
                va, vb, vc = 2.0 * src[0, ja] - va, 2.0 * src[0, jb] - vb, 2.0 * src[0, jc] - vc
            oa, ob, oc = _biquad_step3(sos, z, va, vb, vc)
            tail[i, 0], tail[i, 1], tail[i, 2] = oa, ob, oc
        # backward: from the end of the right padding, over it, then over the signal (left padding cut)
        if p > 0:
            ea, eb, ec = tail[p - 1, 0], tail[p - 1, 1], tail[p - 1, 2]
        else:
            ea, eb, ec = out[n - 1, ja], out[n - 1, jb], out[n - 1, jc]
        _steady_state3(z, zi, ea, eb, ec)
        for i in range(p - 1, -1, -1):
            _biquad_step3(sos, z, tail[i, 0], tail[i, 1], tail[i, 2])
        for k in range(n - 1, -1, -1):
            oa, ob, oc = _biquad_step3(sos, z, out[k, ja], out[k, jb], out[k, jc])
            out[k, ja], out[k, jb], out[k, jc] = oa, ob, oc
