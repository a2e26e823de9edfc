"""Compiled inner loops of the pole engine (numba, ``cache=True``).

The inherently sequential parts (strapdown integration, the McGinnis et al. gated PI filter, recursive
low-pass filters, per-cycle event searches) and the per-sample passes of the default pipeline, fused so that
an hour at 1 kHz is read a few times and never expanded into n×3×3 or chains of n×3 temporaries: float64
outputs are allocated once and filled in place.
"""

from __future__ import annotations

import numba as nb
import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


@nb.njit(cache=True, fastmath=False)
def integrate_gyro_trapezoid(gyro: FloatArray, dt: float) -> FloatArray:
    """Strapdown quaternion (w, x, y, z; sensor → integration frame), q[0] = identity.

    The rotation over [t_{k-1}, t_k] is the exponential map of ½·dt·(ω_{k-1} + ω_k): the trapezoid rule.
    A rectangle rule (ω_k·dt) leads the truth by dt/2 (notes §1.4 b; 0.34° RMS on a 1-Hz swing at 100 Hz).
    """
    n = gyro.shape[0]
    q = np.empty((n, 4))
    q[0, 0] = 1.0
    q[0, 1] = 0.0
    q[0, 2] = 0.0
    q[0, 3] = 0.0
    w, x, y, z = 1.0, 0.0, 0.0, 0.0
    for k in range(1, n):
        rx = 0.5 * dt * (gyro[k - 1, 0] + gyro[k, 0])
        ry = 0.5 * dt * (gyro[k - 1, 1] + gyro[k, 1])
        rz = 0.5 * dt * (gyro[k - 1, 2] + gyro[k, 2])
        a2 = rx * rx + ry * ry + rz * rz
        if a2 < 2.5e-3:
            # |angle| < 0.05 rad per step (< 2860 °/s at 1 kHz, 286 °/s at 100 Hz): Taylor series of
            # sin(x/2)/x and cos(x/2) in x², truncated after x⁶ (error < 3e-14 relative at the bound)
            s = 0.5 - a2 * (1.0 / 48.0 - a2 * (1.0 / 3840.0 - a2 * (1.0 / 645120.0)))
            c = 1.0 - a2 * (0.125 - a2 * (1.0 / 384.0 - a2 * (1.0 / 46080.0)))
        else:
            ang = np.sqrt(a2)
            s = np.sin(0.5 * ang) / ang
            c = np.cos(0.5 * ang)
        dw, dx, dy, dz = c, rx * s, ry * s, rz * s
        # q ← q ⊗ Δq (body-frame increment)
        nw = w * dw - x * dx - y * dy - z * dz
        nx = w * dx + x * dw + y * dz - z * dy
        ny = w * dy - x * dz + y * dw + z * dx
        nz = w * dz + x * dy - y * dx + z * dw
        norm = np.sqrt(nw * nw + nx * nx + ny * ny + nz * nz)
        w, x, y, z = nw / norm, nx / norm, ny / norm, nz / norm
        q[k, 0] = w
        q[k, 1] = x
        q[k, 2] = y
        q[k, 3] = z
    return q


@nb.njit(cache=True)
def _phi(R: FloatArray, tx: float, ty: float, tz: float, out: FloatArray) -> None:
    """out = R·Φ(θ), Φ(θ) = I + 2/(1 + ½θᵀθ)·(½[θ×] + ¼[θ×]²) (notes §1.1, the Cayley/Rodrigues-type map).

    Written out element by element with [θ×]² = θθᵀ − θᵀθ·I so the loop allocates nothing. With ½θᵀθ
    (not the exact Cayley ¼θᵀθ) Φ is orthogonal only to O(θ⁴): ~1e-12 per step at 1 kHz, negligible.
    """
    tt = tx * tx + ty * ty + tz * tz
    f = 2.0 / (1.0 + 0.5 * tt)
    h = 0.5 * f
    q = 0.25 * f
    p00 = 1.0 + q * (tx * tx - tt)
    p11 = 1.0 + q * (ty * ty - tt)
    p22 = 1.0 + q * (tz * tz - tt)
    p01 = -h * tz + q * tx * ty
    p10 = h * tz + q * tx * ty
    p02 = h * ty + q * tx * tz
    p20 = -h * ty + q * tx * tz
    p12 = -h * tx + q * ty * tz
    p21 = h * tx + q * ty * tz
    for i in range(3):
        r0, r1, r2 = R[i, 0], R[i, 1], R[i, 2]
        out[i, 0] = r0 * p00 + r1 * p10 + r2 * p20
        out[i, 1] = r0 * p01 + r1 * p11 + r2 * p21
        out[i, 2] = r0 * p02 + r1 * p12 + r2 * p22


@nb.njit(cache=True)
def mcginnis_filter(
    acc_unit: FloatArray,
    w: FloatArray,
    R0: FloatArray,
    dt: float,
    kp0: float,
    ki0: float,
    a_lo: float,
    a_hi: float,
    w_ub: float,
    acc_norm: FloatArray,
) -> tuple[FloatArray, FloatArray]:
    """Gated PI complementary filter of McGinnis et al. (2014), re-stated in notes §1.1 (not ported).

    ``acc_unit`` unit accelerometer direction, ``w`` debiased gyro (rad/s), ``R0`` initial DCM (rows X, Y, Z;
    sensor → lab). The DCM is carried as a 3×3 state; returned are its third row R(3,:) — the lab vertical
    in sensor axes, all that roll and pitch need — per sample (n×3) and the integral bias state c (n×3,
    rad/s). Storing the n×3×3 DCMs would cost 72 bytes a sample (260 MB for an hour at 1 kHz).
    """
    n = w.shape[0]
    up = np.empty((n, 3))
    cs = np.zeros((n, 3))
    c = np.zeros(3)
    what_prev = w[0].copy()
    R = R0.copy()
    Rm = np.empty((3, 3))
    Rk = np.empty((3, 3))
    up[0, 0], up[0, 1], up[0, 2] = R[2, 0], R[2, 1], R[2, 2]
    for k in range(1, n):
        an = acc_norm[k]
        wn = np.sqrt(w[k, 0] ** 2 + w[k, 1] ** 2 + w[k, 2] ** 2)
        # gain schedule: the gates use |a| and the debiased *measured* rate
        if a_lo < an < a_hi and wn < w_ub:
            kp, ki = kp0, ki0
        elif a_lo < an < a_hi and wn < 5.0 * w_ub:
            kp, ki = kp0 / 10.0, ki0 / 10.0
        else:
            kp, ki = 0.0, 0.0
        # 1. prediction with the uncorrected trapezoid rate
        _phi(
            R,
            0.5 * dt * (w[k - 1, 0] + w[k, 0]),
            0.5 * dt * (w[k - 1, 1] + w[k, 1]),
            0.5 * dt * (w[k - 1, 2] + w[k, 2]),
            Rm,
        )
        # 2. error: measured up × predicted up (both in sensor axes)
        ux, uy, uz = Rm[2, 0], Rm[2, 1], Rm[2, 2]
        ax, ay, az = acc_unit[k, 0], acc_unit[k, 1], acc_unit[k, 2]
        ex = ay * uz - az * uy
        ey = az * ux - ax * uz
        ez = ax * uy - ay * ux
        # 3. integral (bias) term and corrected rate
        c[0] -= ki * ex * dt
        c[1] -= ki * ey * dt
        c[2] -= ki * ez * dt
        wh0 = w[k, 0] - c[0] + kp * ex
        wh1 = w[k, 1] - c[1] + kp * ey
        wh2 = w[k, 2] - c[2] + kp * ez
        # 4. correction step from R_{k-1} with the trapezoid of the corrected rates
        _phi(
            R,
            0.5 * dt * (what_prev[0] + wh0),
            0.5 * dt * (what_prev[1] + wh1),
            0.5 * dt * (what_prev[2] + wh2),
            Rk,
        )
        for i in range(3):
            for j in range(3):
                R[i, j] = Rk[i, j]
        up[k, 0], up[k, 1], up[k, 2] = R[2, 0], R[2, 1], R[2, 2]
        what_prev[0] = wh0
        what_prev[1] = wh1
        what_prev[2] = wh2
        cs[k, 0] = c[0]
        cs[k, 1] = c[1]
        cs[k, 2] = c[2]
    return up, cs


@nb.njit(cache=True)
def debounce_runs(state: NDArray[np.int8], stable: int) -> NDArray[np.int64]:
    """Indices where the debounced state changes: the *first* sample of each run of ``stable`` equal samples.

    A candidate change is confirmed once the new state has held for ``stable`` samples; the event is
    stamped at the first sample of that stable run, not at the confirmation sample (which would add a
    bias of (stable − 1) sample periods to every event, notes §1.4 g). Element 0 of the output is the
    initial debounced state (0/1) followed by the change indices.
    """
    n = state.shape[0]
    out = np.empty(n + 1, dtype=np.int64)
    cur = state[0]
    out[0] = cur
    m = 1
    run_start = 0
    run_val = state[0]
    for k in range(1, n):
        if state[k] != run_val:
            run_val = state[k]
            run_start = k
        if run_val != cur and k - run_start + 1 >= stable:
            cur = run_val
            out[m] = run_start
            m += 1
    return out[:m]


@nb.njit(cache=True)
def pendulum_kernel(w: FloatArray, rate: float, r: FloatArray) -> FloatArray:
    """ω̇ × r + ω × (ω × r) (eq. 5.3, a_O = 0) with ω̇ by central differences (one-sided at the ends)."""
    n = w.shape[0]
    out = np.empty((n, 3))
    rx, ry, rz = r[0], r[1], r[2]
    for k in range(n):
        if n == 1:
            ax = ay = az = 0.0
        elif k == 0:
            ax, ay, az = (w[1, 0] - w[0, 0]) * rate, (w[1, 1] - w[0, 1]) * rate, (w[1, 2] - w[0, 2]) * rate
        elif k == n - 1:
            ax = (w[k, 0] - w[k - 1, 0]) * rate
            ay = (w[k, 1] - w[k - 1, 1]) * rate
            az = (w[k, 2] - w[k - 1, 2]) * rate
        else:
            ax = 0.5 * (w[k + 1, 0] - w[k - 1, 0]) * rate
            ay = 0.5 * (w[k + 1, 1] - w[k - 1, 1]) * rate
            az = 0.5 * (w[k + 1, 2] - w[k - 1, 2]) * rate
        wx, wy, wz = w[k, 0], w[k, 1], w[k, 2]
        # ω × r
        cx = wy * rz - wz * ry
        cy = wz * rx - wx * rz
        cz = wx * ry - wy * rx
        out[k, 0] = (ay * rz - az * ry) + (wy * cz - wz * cy)
        out[k, 1] = (az * rx - ax * rz) + (wz * cx - wx * cz)
        out[k, 2] = (ax * ry - ay * rx) + (wx * cy - wy * cx)
    return out


@nb.njit(cache=True)
def roll_pitch_dcm(roll: FloatArray, pitch: FloatArray) -> FloatArray:
    """R = Ry(pitch)·Rx(roll) per sample (sensor → lab, heading 0)."""
    n = roll.shape[0]
    R = np.empty((n, 3, 3))
    for k in range(n):
        cr, sr, cp, sp = np.cos(roll[k]), np.sin(roll[k]), np.cos(pitch[k]), np.sin(pitch[k])
        R[k, 0, 0] = cp
        R[k, 0, 1] = sp * sr
        R[k, 0, 2] = sp * cr
        R[k, 1, 0] = 0.0
        R[k, 1, 1] = cr
        R[k, 1, 2] = -sr
        R[k, 2, 0] = -sp
        R[k, 2, 1] = cp * sr
        R[k, 2, 2] = cp * cr
    return R


@nb.njit(cache=True)
def impact_onset(mag: FloatArray, k: int, lo: int, hi: int) -> float:
    """Sub-sample half-height crossing before peak k; baseline = median of mag[lo:hi] (contacts._onset)."""
    base = np.median(mag[lo:hi]) if hi > lo else mag[lo]
    half = base + 0.5 * (mag[k] - base)
    j = k
    while j > lo and mag[j - 1] > half:
        j -= 1
    if j == 0 or mag[j] == mag[j - 1]:
        return float(j)
    return (j - 1) + (half - mag[j - 1]) / (mag[j] - mag[j - 1])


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
def row_norm(x: FloatArray) -> FloatArray:
    n = x.shape[0]
    out = np.empty(n)
    for k in range(n):
        out[k] = np.sqrt(x[k, 0] * x[k, 0] + x[k, 1] * x[k, 1] + x[k, 2] * x[k, 2])
    return out


@nb.njit(cache=True)
def rotate_roll_pitch(roll: FloatArray, pitch: FloatArray, v: FloatArray) -> FloatArray:
    """Ry(pitch)·Rx(roll)·v per row (sensor → heading-free lab) without building the DCMs."""
    n = v.shape[0]
    out = np.empty((n, 3))
    for k in range(n):
        cr, sr, cp, sp = np.cos(roll[k]), np.sin(roll[k]), np.cos(pitch[k]), np.sin(pitch[k])
        a, b, c = v[k, 0], v[k, 1], v[k, 2]
        y = cr * b - sr * c
        z = sr * b + cr * c
        out[k, 0] = cp * a + sp * z
        out[k, 1] = y
        out[k, 2] = -sp * a + cp * z
    return out


# ---- fused passes of the whole pipeline (each reads its inputs once and allocates only its outputs) -------


@nb.njit(cache=True)
def _filtfilt_biquad(
    sos: FloatArray,
    x: FloatArray,
    p: int,
    odd: bool,
    zi: FloatArray,
    out: FloatArray,
    src: FloatArray,
    tail: FloatArray,
) -> None:
    """filtfilt_columns for a single section, column by column with scalar state (see there)."""
    n, c = x.shape
    b0, b1, b2, a1, a2 = sos[0, 0], sos[0, 1], sos[0, 2], sos[0, 4], sos[0, 5]
    zi0, zi1 = zi[0, 0], zi[0, 1]
    for j in range(c):
        x0 = x[0, j]
        e0 = x[p, j] if p > 0 else x0
        if p > 0 and odd:
            e0 = 2.0 * x0 - e0
        z0, z1 = zi0 * e0, zi1 * e0
        for i in range(p):
            v = x[p - i, j]
            if odd:
                v = 2.0 * x0 - v
            o = b0 * v + z0
            z0 = b1 * v - a1 * o + z1
            z1 = b2 * v - a2 * o
        for k in range(n):
            v = x[k, j]
            o = b0 * v + z0
            z0 = b1 * v - a1 * o + z1
            z1 = b2 * v - a2 * o
            out[k, j] = o
        for i in range(p):
            v = src[i + 1, j]
            if odd:
                v = 2.0 * src[0, j] - v
            o = b0 * v + z0
            z0 = b1 * v - a1 * o + z1
            z1 = b2 * v - a2 * o
            tail[i, j] = o
        e1 = tail[p - 1, j] if p > 0 else out[n - 1, j]
        z0, z1 = zi0 * e1, zi1 * e1
        for i in range(p - 1, -1, -1):
            v = tail[i, j]
            o = b0 * v + z0
            z0 = b1 * v - a1 * o + z1
            z1 = b2 * v - a2 * o
        for k in range(n - 1, -1, -1):
            v = out[k, j]
            o = b0 * v + z0
            z0 = b1 * v - a1 * o + z1
            z1 = b2 * v - a2 * o
            out[k, j] = o


@nb.njit(cache=True)
def _filtfilt_biquad3(
    sos: FloatArray,
    x: FloatArray,
    p: int,
    odd: bool,
    zi: FloatArray,
    out: FloatArray,
    src: FloatArray,
    tail: FloatArray,
) -> None:
    """_filtfilt_biquad for exactly three columns, interleaved (same arithmetic per column)."""
    n = x.shape[0]
    b0, b1, b2, a1, a2 = sos[0, 0], sos[0, 1], sos[0, 2], sos[0, 4], sos[0, 5]
    zi0, zi1 = zi[0, 0], zi[0, 1]
    xa, xb, xc = x[0, 0], x[0, 1], x[0, 2]
    ea, eb, ec = (x[p, 0], x[p, 1], x[p, 2]) if p > 0 else (xa, xb, xc)
    if p > 0 and odd:
        ea, eb, ec = 2.0 * xa - ea, 2.0 * xb - eb, 2.0 * xc - ec
    pa, qa, pb, qb, pc, qc = zi0 * ea, zi1 * ea, zi0 * eb, zi1 * eb, zi0 * ec, zi1 * ec
    for i in range(p):
        va, vb, vc = x[p - i, 0], x[p - i, 1], x[p - i, 2]
        if odd:
            va, vb, vc = 2.0 * xa - va, 2.0 * xb - vb, 2.0 * xc - vc
        oa, ob, oc = b0 * va + pa, b0 * vb + pb, b0 * vc + pc
        pa, pb, pc = b1 * va - a1 * oa + qa, b1 * vb - a1 * ob + qb, b1 * vc - a1 * oc + qc
        qa, qb, qc = b2 * va - a2 * oa, b2 * vb - a2 * ob, b2 * vc - a2 * oc
    for k in range(n):
        va, vb, vc = x[k, 0], x[k, 1], x[k, 2]
        oa, ob, oc = b0 * va + pa, b0 * vb + pb, b0 * vc + pc
        pa, pb, pc = b1 * va - a1 * oa + qa, b1 * vb - a1 * ob + qb, b1 * vc - a1 * oc + qc
        qa, qb, qc = b2 * va - a2 * oa, b2 * vb - a2 * ob, b2 * vc - a2 * oc
        out[k, 0], out[k, 1], out[k, 2] = oa, ob, oc
    for i in range(p):
        va, vb, vc = src[i + 1, 0], src[i + 1, 1], src[i + 1, 2]
        if odd:
            va, vb, vc = 2.0 * src[0, 0] - va, 2.0 * src[0, 1] - vb, 2.0 * src[0, 2] - vc
        oa, ob, oc = b0 * va + pa, b0 * vb + pb, b0 * vc + pc
        pa, pb, pc = b1 * va - a1 * oa + qa, b1 * vb - a1 * ob + qb, b1 * vc - a1 * oc + qc
        qa, qb, qc = b2 * va - a2 * oa, b2 * vb - a2 * ob, b2 * vc - a2 * oc
        tail[i, 0], tail[i, 1], tail[i, 2] = oa, ob, oc
    if p > 0:
        ea, eb, ec = tail[p - 1, 0], tail[p - 1, 1], tail[p - 1, 2]
    else:
        ea, eb, ec = out[n - 1, 0], out[n - 1, 1], out[n - 1, 2]
    pa, qa, pb, qb, pc, qc = zi0 * ea, zi1 * ea, zi0 * eb, zi1 * eb, zi0 * ec, zi1 * ec
    for i in range(p - 1, -1, -1):
        va, vb, vc = tail[i, 0], tail[i, 1], tail[i, 2]
        oa, ob, oc = b0 * va + pa, b0 * vb + pb, b0 * vc + pc
        pa, pb, pc = b1 * va - a1 * oa + qa, b1 * vb - a1 * ob + qb, b1 * vc - a1 * oc + qc
        qa, qb, qc = b2 * va - a2 * oa, b2 * vb - a2 * ob, b2 * vc - a2 * oc
    for k in range(n - 1, -1, -1):
        va, vb, vc = out[k, 0], out[k, 1], out[k, 2]
        oa, ob, oc = b0 * va + pa, b0 * vb + pb, b0 * vc + pc
        pa, pb, pc = b1 * va - a1 * oa + qa, b1 * vb - a1 * ob + qb, b1 * vc - a1 * oc + qc
        qa, qb, qc = b2 * va - a2 * oa, b2 * vb - a2 * ob, b2 * vc - a2 * oc
        out[k, 0], out[k, 1], out[k, 2] = oa, ob, oc


@nb.njit(cache=True, inline="always")
def _cascade_step(sos: np.ndarray, z: np.ndarray, v: np.ndarray) -> None:
    """One sample through the biquad cascade, every column at once (transposed direct form II, as
    scipy's sosfilt): ``v`` holds the sample in and the output after it; ``z`` the sections' state."""
    for s in range(sos.shape[0]):
        b0, b1, b2, a1, a2 = sos[s, 0], sos[s, 1], sos[s, 2], sos[s, 4], sos[s, 5]
        for j in range(v.shape[0]):
            o = b0 * v[j] + z[s, 0, j]
            z[s, 0, j] = b1 * v[j] - a1 * o + z[s, 1, j]
            z[s, 1, j] = b2 * v[j] - a2 * o
            v[j] = o


@nb.njit(cache=True)
def filtfilt_columns(
    sos: FloatArray, x: FloatArray, padlen: int, odd: bool, zi: FloatArray, out: FloatArray
) -> None:
    """Zero-phase sos filtering along axis 0 of x (n×c) into ``out`` (may be x itself: in place).

    Exactly scipy's ``sosfiltfilt``: an odd (or even) reflection of ``padlen`` samples at both ends, the
    forward pass started from the steady state ``zi·ext[0]``, the backward pass from ``zi·y_fwd[-1]``, the
    padding cut off. The padding is generated on the fly and the forward outputs of the right padding are
    the only extra storage (padlen×c), so a 1-h, 1-kHz signal is filtered without any n-sized temporary.
    """
    n, c = x.shape
    ns = sos.shape[0]
    p = padlen
    # right-padding sources x[n-2-i] (i < p) and the end values, saved before `out` may overwrite x
    src = np.empty((p + 1, c))
    for i in range(p + 1):
        for j in range(c):
            src[i, j] = x[n - 1 - i, j]
    tail = np.empty((max(p, 1), c))
    if ns == 1:
        # one biquad (every 1st/2nd-order Butterworth of the engine): the state lives in registers; three
        # axes are run side by side so that their independent recursions overlap in the pipeline
        if c == 3:
            _filtfilt_biquad3(sos, x, p, odd, zi, out, src, tail)
        else:
            _filtfilt_biquad(sos, x, p, odd, zi, out, src, tail)
        return
    z = np.empty((ns, 2, c))
    v = np.empty(c)
    for j in range(c):
        e0 = x[p, j] if p > 0 else x[0, j]
        if p > 0 and odd:
            e0 = 2.0 * x[0, j] - e0
        for s in range(ns):
            z[s, 0, j] = zi[s, 0] * e0
            z[s, 1, j] = zi[s, 1] * e0
    # forward over the left padding ext[i] = (2·x0 −) x[p − i]
    for i in range(p):
        for j in range(c):
            val = x[p - i, j]
            v[j] = 2.0 * x[0, j] - val if odd else val
        _cascade_step(sos, z, v)
    # forward over the signal
    for k in range(n):
        for j in range(c):
            v[j] = x[k, j]
        _cascade_step(sos, z, v)
        for j in range(c):
            out[k, j] = v[j]
    # forward over the right padding ext = (2·x_{n−1} −) x[n − 2 − i]
    for i in range(p):
        for j in range(c):
            val = src[i + 1, j]
            v[j] = 2.0 * src[0, j] - val if odd else val
        _cascade_step(sos, z, v)
        for j in range(c):
            tail[i, j] = v[j]
    # backward: from the end of the right padding, over it, then over the signal (the left padding is cut)
    for j in range(c):
        e1 = tail[p - 1, j] if p > 0 else out[n - 1, j]
        for s in range(ns):
            z[s, 0, j] = zi[s, 0] * e1
            z[s, 1, j] = zi[s, 1] * e1
    for i in range(p - 1, -1, -1):
        for j in range(c):
            v[j] = tail[i, j]
        _cascade_step(sos, z, v)
    for k in range(n - 1, -1, -1):
        for j in range(c):
            v[j] = out[k, j]
        _cascade_step(sos, z, v)
        for j in range(c):
            out[k, j] = v[j]


@nb.njit(cache=True)
def rest_bias_apply(
    gyro: FloatArray, starts: NDArray[np.int64], ends: NDArray[np.int64]
) -> tuple[FloatArray, FloatArray]:
    """Gyro bias = mean rate of each rest run, linearly interpolated between run centres (ends held), and
    the debiased gyro, in one pass: (bias, gyro − bias)."""
    n = gyro.shape[0]
    m = starts.shape[0]
    means = np.zeros((m, 3))
    centres = np.empty(m)
    for r in range(m):
        for k in range(starts[r], ends[r]):
            for j in range(3):
                means[r, j] += gyro[k, j]
        for j in range(3):
            means[r, j] /= ends[r] - starts[r]
        centres[r] = 0.5 * (starts[r] + ends[r] - 1)
    bias = np.empty((n, 3))
    w = np.empty((n, 3))
    r = 0
    for k in range(n):
        x = float(k)
        while r < m - 2 and x >= centres[r + 1]:
            r += 1
        for j in range(3):
            if x <= centres[0]:
                b = means[0, j]
            elif x >= centres[m - 1]:
                b = means[m - 1, j]
            else:
                b = means[r, j] + (x - centres[r]) * (means[r + 1, j] - means[r, j]) / (
                    centres[r + 1] - centres[r]
                )
            bias[k, j] = b
            w[k, j] = gyro[k, j] - b
    return bias, w


@nb.njit(cache=True)
def free_contact_mask(f_lp: FloatArray, a_pred: FloatArray, g: float, threshold: float) -> NDArray[np.bool_]:
    """|‖f − a_pred‖ − g| < threshold per row: the orientation-free planted-tip test (notes §1.4 e)."""
    n = f_lp.shape[0]
    out = np.empty(n, dtype=np.bool_)
    for k in range(n):
        x = f_lp[k, 0] - a_pred[k, 0]
        y = f_lp[k, 1] - a_pred[k, 1]
        z = f_lp[k, 2] - a_pred[k, 2]
        out[k] = abs(np.sqrt(x * x + y * y + z * z) - g) < threshold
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


@nb.njit(cache=True)
def keep_long_runs(mask: NDArray[np.bool_], min_length: int) -> NDArray[np.bool_]:
    """``mask`` with its True runs shorter than ``min_length`` samples removed."""
    n = mask.shape[0]
    out = np.zeros(n, dtype=np.bool_)
    k = 0
    while k < n:
        if mask[k]:
            s = k
            while k < n and mask[k]:
                k += 1
            if k - s >= min_length:
                out[s:k] = True
        else:
            k += 1
    return out


@nb.njit(cache=True)
def inertial_block_means(
    q: FloatArray,
    acc: FloatArray,
    a_pred: FloatArray,
    comp: NDArray[np.bool_],
    rest: NDArray[np.bool_],
    swing_weight: float,
    b: int,
) -> FloatArray:
    """Block means (b rows, tail dropped) of [w·R(q)(f − comp·a_pred), w] with w = 1 on compensated-contact
    or rest samples and ``swing_weight`` elsewhere: the numerator and weight of the normalised convolution
    of orientation._pole, decimated in the same pass that rotates the specific force into the strapdown
    frame (no n-sized temporaries)."""
    n = acc.shape[0]
    m = n // b
    out = np.zeros((m, 4))
    for i in range(m):
        s0 = s1 = s2 = s3 = 0.0
        for k in range(i * b, (i + 1) * b):
            fx, fy, fz = acc[k, 0], acc[k, 1], acc[k, 2]
            if comp[k]:
                fx -= a_pred[k, 0]
                fy -= a_pred[k, 1]
                fz -= a_pred[k, 2]
            wt = 1.0 if (comp[k] or rest[k]) else swing_weight
            w, x, y, z = q[k, 0], q[k, 1], q[k, 2], q[k, 3]
            s0 += wt * ((1 - 2 * (y * y + z * z)) * fx + 2 * (x * y - w * z) * fy + 2 * (x * z + w * y) * fz)
            s1 += wt * (2 * (x * y + w * z) * fx + (1 - 2 * (x * x + z * z)) * fy + 2 * (y * z - w * x) * fz)
            s2 += wt * (2 * (x * z - w * y) * fx + 2 * (y * z + w * x) * fy + (1 - 2 * (x * x + y * y)) * fz)
            s3 += wt
        out[i, 0] = s0 / b
        out[i, 1] = s1 / b
        out[i, 2] = s2 / b
        out[i, 3] = s3 / b
    return out


@nb.njit(cache=True)
def _up_at(q: FloatArray, yd: FloatArray, b: int, k: int) -> tuple[float, float, float]:
    """Lab vertical in sensor axes at sample k: filtered block values (first 3 columns: the strapdown-frame
    gravity direction) interpolated linearly from block centres (i + ½)·b − ½ (ends held; cf.
    upsample_linear), normalised, rotated back to sensor axes with R(q_k)ᵀ."""
    m = yd.shape[0]
    pos = (k - 0.5 * (b - 1)) / b
    if pos <= 0.0:
        ux, uy, uz = yd[0, 0], yd[0, 1], yd[0, 2]
    elif pos >= m - 1:
        ux, uy, uz = yd[m - 1, 0], yd[m - 1, 1], yd[m - 1, 2]
    else:
        i = int(pos)
        f = pos - i
        ux = (1.0 - f) * yd[i, 0] + f * yd[i + 1, 0]
        uy = (1.0 - f) * yd[i, 1] + f * yd[i + 1, 1]
        uz = (1.0 - f) * yd[i, 2] + f * yd[i + 1, 2]
    nrm = np.sqrt(ux * ux + uy * uy + uz * uz)
    ux, uy, uz = ux / nrm, uy / nrm, uz / nrm
    w, x, y, z = q[k, 0], q[k, 1], q[k, 2], q[k, 3]
    return (
        (1 - 2 * (y * y + z * z)) * ux + 2 * (x * y + w * z) * uy + 2 * (x * z - w * y) * uz,
        2 * (x * y - w * z) * ux + (1 - 2 * (x * x + z * z)) * uy + 2 * (y * z + w * x) * uz,
        2 * (x * z + w * y) * ux + 2 * (y * z - w * x) * uy + (1 - 2 * (x * x + y * y)) * uz,
    )


@nb.njit(cache=True)
def vertical_and_angles(
    q: FloatArray, yd: FloatArray, b: int, n: int
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The lab vertical in sensor axes (n×3, _up_at) and its ZYX roll = atan2(u_y, u_z) and
    pitch = atan2(−u_x, √(u_y² + u_z²)), in one pass."""
    up = np.empty((n, 3))
    roll = np.empty(n)
    pitch = np.empty(n)
    for k in range(n):
        ux, uy, uz = _up_at(q, yd, b, k)
        up[k, 0], up[k, 1], up[k, 2] = ux, uy, uz
        roll[k] = np.arctan2(uy, uz)
        pitch[k] = np.arctan2(-ux, np.hypot(uy, uz))
    return up, roll, pitch


@nb.njit(cache=True)
def residual_mask_from_blocks(
    q: FloatArray, yd: FloatArray, b: int, acc: FloatArray, a_pred: FloatArray, g: float, threshold: float
) -> NDArray[np.bool_]:
    """‖f − g·up − a_pred‖ < threshold — the orientation-aware planted-tip test (eq. 5.3) — with up
    evaluated on the fly (_up_at): the first-pass vertical is only needed for this test, so it is never
    stored."""
    n = acc.shape[0]
    out = np.empty(n, dtype=np.bool_)
    for k in range(n):
        ux, uy, uz = _up_at(q, yd, b, k)
        x = acc[k, 0] - g * ux - a_pred[k, 0]
        y = acc[k, 1] - g * uy - a_pred[k, 1]
        z = acc[k, 2] - g * uz - a_pred[k, 2]
        out[k] = np.sqrt(x * x + y * y + z * z) < threshold
    return out


@nb.njit(cache=True)
def roll_pitch_of_up(up: FloatArray) -> tuple[FloatArray, FloatArray]:
    """ZYX roll = atan2(u_y, u_z) and pitch = atan2(−u_x, √(u_y² + u_z²)) of the lab vertical u."""
    n = up.shape[0]
    roll = np.empty(n)
    pitch = np.empty(n)
    for k in range(n):
        roll[k] = np.arctan2(up[k, 1], up[k, 2])
        pitch[k] = np.arctan2(-up[k, 0], np.hypot(up[k, 1], up[k, 2]))
    return roll, pitch


@nb.njit(cache=True)
def measured_and_residual(
    acc: FloatArray, up: FloatArray, a_pred: FloatArray, g: float
) -> tuple[FloatArray, FloatArray]:
    """a_meas = f − g·up (grip linear acceleration, sensor axes) and ‖a_meas − a_pred‖ (eq. 5.3)."""
    n = acc.shape[0]
    meas = np.empty((n, 3))
    resid = np.empty(n)
    for k in range(n):
        x = acc[k, 0] - g * up[k, 0]
        y = acc[k, 1] - g * up[k, 1]
        z = acc[k, 2] - g * up[k, 2]
        meas[k, 0], meas[k, 1], meas[k, 2] = x, y, z
        x -= a_pred[k, 0]
        y -= a_pred[k, 1]
        z -= a_pred[k, 2]
        resid[k] = np.sqrt(x * x + y * y + z * z)
    return meas, resid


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


@nb.njit(cache=True)
def impact_onsets(mag: FloatArray, peaks: NDArray[np.int64], lookback: int, skip: int) -> FloatArray:
    """impact_onset for every peak k with the baseline window [k − lookback, k − skip) (contacts._onset)."""
    out = np.empty(peaks.shape[0])
    for i in range(peaks.shape[0]):
        k = peaks[i]
        lo = max(0, k - lookback)
        hi = max(lo + 1, k - skip)
        out[i] = impact_onset(mag, k, lo, min(hi, k))
    return out


@nb.njit(cache=True)
def first_run_above(x: FloatArray, threshold: float, start: int, stop: int, hold: int) -> int:
    """First i in [start, stop − hold] with x[i:i+hold] > threshold everywhere, or −1."""
    if stop - start < hold:
        return -1
    run = 0
    for i in range(start, stop):
        if x[i] > threshold:
            run += 1
            if run >= hold:
                return i - hold + 1
        else:
            run = 0
    return -1


@nb.njit(cache=True)
def velocity_ratio_lifts(
    plants: NDArray[np.int64],
    n: int,
    nb: int,
    hold: int,
    rate: float,
    a_meas: FloatArray,
    tip_acc: FloatArray,
    up: FloatArray,
    g: float,
    v1_0: FloatArray,
    v2_0: FloatArray,
    limit: float,
    grip_time: FloatArray,
    tip_time: FloatArray,
    resample_tip: bool,
) -> tuple[FloatArray, FloatArray]:
    """Hypothesis 1 (eq. 5.5): from each plant (+ blanking) integrate the lab-frame linear accelerations of
    grip (a_meas) and tip (f_tip − g·up) with the trapezoid rule, starting from the planted-pendulum
    velocities v1_0, v2_0 (ω × r in the lab, per plant), rotating to the heading-free lab with
    R = Ry(pitch)·Rx(roll) rebuilt from the vertical ``up`` (no trigonometry); lift where
    ‖v_grip‖/‖v_tip‖ stays below ``limit`` for ``hold`` samples. Returns (lift times s, the ratio per
    sample — NaN outside the contact windows). With ``resample_tip`` the tip samples are at ``tip_time``
    (grip clock, increasing) and are interpolated linearly at ``grip_time`` on the fly (np.interp, ends
    held) instead of being resampled onto the grip time base beforehand; else tip_acc row k is grip
    sample k."""
    m = plants.shape[0]
    lift = np.full(m, np.nan)
    crit = np.full(n, np.nan)
    for i in range(m):
        s = plants[i] + nb
        e = plants[i + 1] if i + 1 < m else n
        if e - s < 3:
            continue
        v1x, v1y, v1z = v1_0[i, 0], v1_0[i, 1], v1_0[i, 2]
        v2x, v2y, v2z = v2_0[i, 0], v2_0[i, 1], v2_0[i, 2]
        p1x = p1y = p1z = p2x = p2y = p2z = 0.0
        run = 0
        found = False
        j = 0
        mt = tip_time.shape[0]
        if resample_tip:
            j = max(0, min(np.searchsorted(tip_time, grip_time[s], "right") - 1, mt - 2))
        for k in range(s, e):
            # R = Ry(pitch)·Rx(roll) from its third row up = [−sin p, cos p·sin r, cos p·cos r]
            h = np.hypot(up[k, 1], up[k, 2])
            u = np.sqrt(up[k, 0] * up[k, 0] + h * h)
            sp, cp = -up[k, 0] / u, h / u
            sr, cr = (up[k, 1] / h, up[k, 2] / h) if h > 0.0 else (0.0, 1.0)
            a, b_, c = a_meas[k, 0], a_meas[k, 1], a_meas[k, 2]
            yy = cr * b_ - sr * c
            zz = sr * b_ + cr * c
            l1x, l1y, l1z = cp * a + sp * zz, yy, -sp * a + cp * zz
            if resample_tip:
                x = grip_time[k]
                if x <= tip_time[0]:
                    tx, ty, tz = tip_acc[0, 0], tip_acc[0, 1], tip_acc[0, 2]
                elif x >= tip_time[mt - 1]:
                    tx, ty, tz = tip_acc[mt - 1, 0], tip_acc[mt - 1, 1], tip_acc[mt - 1, 2]
                else:
                    while tip_time[j + 1] <= x:
                        j += 1
                    f = (x - tip_time[j]) / (tip_time[j + 1] - tip_time[j])
                    tx = tip_acc[j, 0] + f * (tip_acc[j + 1, 0] - tip_acc[j, 0])
                    ty = tip_acc[j, 1] + f * (tip_acc[j + 1, 1] - tip_acc[j, 1])
                    tz = tip_acc[j, 2] + f * (tip_acc[j + 1, 2] - tip_acc[j, 2])
            else:
                tx, ty, tz = tip_acc[k, 0], tip_acc[k, 1], tip_acc[k, 2]
            a = tx - g * up[k, 0]
            b_ = ty - g * up[k, 1]
            c = tz - g * up[k, 2]
            yy = cr * b_ - sr * c
            zz = sr * b_ + cr * c
            l2x, l2y, l2z = cp * a + sp * zz, yy, -sp * a + cp * zz
            if k > s:
                v1x += 0.5 * (l1x + p1x) / rate
                v1y += 0.5 * (l1y + p1y) / rate
                v1z += 0.5 * (l1z + p1z) / rate
                v2x += 0.5 * (l2x + p2x) / rate
                v2y += 0.5 * (l2y + p2y) / rate
                v2z += 0.5 * (l2z + p2z) / rate
            p1x, p1y, p1z, p2x, p2y, p2z = l1x, l1y, l1z, l2x, l2y, l2z
            ratio = np.sqrt(v1x * v1x + v1y * v1y + v1z * v1z) / max(
                np.sqrt(v2x * v2x + v2y * v2y + v2z * v2z), 1e-6
            )
            crit[k] = ratio
            if not found:
                if ratio < limit:
                    run += 1
                    if run >= hold:
                        lift[i] = (k - hold + 1) / rate
                        found = True
                else:
                    run = 0
    return lift, crit


@nb.njit(cache=True)
def myklebust_events(
    acc: FloatArray,
    span: FloatArray,
    plants: NDArray[np.int64],
    n: int,
    nb: int,
    nv: int,
    hold: int,
    rate: float,
    lookback: int,
    jerk_fraction: float,
    span_factor: float,
) -> tuple[FloatArray, FloatArray]:
    """The jerk/span template (notes §1.3): hit = first sample in the ``lookback`` before the peak where the
    jerk ‖Δa‖·rate exceeds ``jerk_fraction`` of its maximum there; leave = first sustained
    ``span > span_factor·max(level, 0.1)`` after the minimum contact, level = median span over the contact's
    start. The jerk is evaluated only inside those windows."""
    m = plants.shape[0]
    plant = np.empty(m)
    lift = np.full(m, np.nan)
    for i in range(m):
        k = plants[i]
        lo = max(0, k - lookback)
        jmax = -1.0
        for p in range(lo, k + 1):
            jp = 0.0
            if p > 0:
                dx, dy, dz = acc[p, 0] - acc[p - 1, 0], acc[p, 1] - acc[p - 1, 1], acc[p, 2] - acc[p - 1, 2]
                jp = np.sqrt(dx * dx + dy * dy + dz * dz) * rate
            jmax = max(jmax, jp)
        hit = -1
        for p in range(lo, k + 1):
            jp = 0.0
            if p > 0:
                dx, dy, dz = acc[p, 0] - acc[p - 1, 0], acc[p, 1] - acc[p - 1, 1], acc[p, 2] - acc[p - 1, 2]
                jp = np.sqrt(dx * dx + dy * dy + dz * dz) * rate
            if jp > jerk_fraction * jmax:
                hit = p
                break
        plant[i] = (hit if hit >= 0 else k) / rate
        s = k + nv
        e = plants[i + 1] if i + 1 < m else n
        if e - s < 2:
            continue
        level = np.median(span[k + nb : s]) if s > k + nb else span[s]
        j = first_run_above(span, span_factor * max(level, 0.1), s, e, hold)
        if j >= 0:
            lift[i] = j / rate
    return plant, lift


@nb.njit(cache=True)
def contact_state(n: int, plants: FloatArray, lifts: FloatArray, rate: float) -> NDArray[np.bool_]:
    """Contact mask: True from ceil(plant·rate) to ceil(lift·rate) (exclusive) where the lift exists."""
    st = np.zeros(n, dtype=np.bool_)
    for i in range(plants.shape[0]):
        if np.isfinite(lifts[i]):
            a = max(0, int(np.ceil(plants[i] * rate)))
            b = min(n, int(np.ceil(lifts[i] * rate)))
            for k in range(a, b):
                st[k] = True
    return st


@nb.njit(cache=True)
def propulsive_kernel(force: FloatArray, roll: FloatArray, pitch: FloatArray) -> FloatArray:
    """F·sin(pitch)·cos(roll) per sample (cycles.propulsive_force)."""
    n = force.shape[0]
    out = np.empty(n)
    for k in range(n):
        out[k] = force[k] * np.sin(pitch[k]) * np.cos(roll[k])
    return out


@nb.njit(cache=True)
def greedy_match(
    cand_d: NDArray[np.int64], cand_r: NDArray[np.int64], order: NDArray[np.int64], nd: int, nr: int
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """One-to-one matching: take candidate pairs in ``order`` (increasing |Δt|), skip used events."""
    used_d = np.zeros(nd, dtype=np.bool_)
    used_r = np.zeros(nr, dtype=np.bool_)
    md = np.empty(order.shape[0], dtype=np.int64)
    mr = np.empty(order.shape[0], dtype=np.int64)
    m = 0
    for k in order:
        d, r = cand_d[k], cand_r[k]
        if used_d[d] or used_r[r]:
            continue
        used_d[d] = True
        used_r[r] = True
        md[m] = d
        mr[m] = r
        m += 1
    return md[:m].copy(), mr[:m].copy()


@nb.njit(cache=True)
def cycle_contact_stats(
    t: FloatArray,
    roll: FloatArray,
    pitch: FloatArray,
    force: FloatArray,
    lo: NDArray[np.int64],
    hi: NDArray[np.int64],
    with_force: bool,
) -> FloatArray:
    """Per cycle over the contact samples [lo, hi): mean roll, mean pitch, trapezoid impulse ∫F dt and peak
    F (NaN where the slice is too short)."""
    m = lo.shape[0]
    out = np.full((m, 4), np.nan)
    for i in range(m):
        a, b = lo[i], hi[i]
        if b - a < 1:
            continue
        sr = 0.0
        sp = 0.0
        for k in range(a, b):
            sr += roll[k]
            sp += pitch[k]
        out[i, 0] = sr / (b - a)
        out[i, 1] = sp / (b - a)
        if with_force and b - a >= 2:
            imp = 0.0
            peak = force[a]
            for k in range(a + 1, b):
                imp += 0.5 * (force[k] + force[k - 1]) * (t[k] - t[k - 1])
                peak = max(peak, force[k])
            out[i, 2] = imp
            out[i, 3] = peak
    return out


@nb.njit(cache=True)
def _crossing_up(x: FloatArray, level: float, start: int, stop: int) -> float:
    """First sub-sample index in [start, stop) where x rises through ``level`` (linear interpolation);
    −1 if it does not."""
    for j in range(max(start, 1), stop):
        if x[j] >= level and x[j - 1] < level:
            return (j - 1) + (level - x[j - 1]) / (x[j] - x[j - 1])
    return -1.0


@nb.njit(cache=True)
def snow_events(
    resid: FloatArray,
    a_up: FloatArray,
    quiet_start: NDArray[np.int64],
    quiet_stop: NDArray[np.int64],
    rate: float,
    threshold: float,
    lift_low: float,
    impact_min: float,
    lookback: int,
    lift_search: int,
) -> tuple[FloatArray, FloatArray, NDArray[np.int64]]:
    """Plant and lift per contact core (a run where the tip-acceleration residual ``resid`` stays below
    ``threshold``), for tip stops that take tens of ms and lifts that ease out (thesis §5.2 hypothesis 2).

    Plant: the snow stops the tip with an upward deceleration pulse ``a_up`` (the residual on the lab
    vertical) that ends in the contact core. Walking back from the core: up the pulse to its peak P, then
    down to the trough b before it (the end of the swing); the touch-down is the rising edge's 20–50 %
    line extrapolated to b — unbiased for any pulse whose start is linear in time (a Gamma(2) stop: −0.013
    τ0), where a half-height rule is late by 0.23 τ0. A peak less than 2·``impact_min`` (m/s²) above the
    core is no plant (a pole held still in the air is as quiet as a planted one); a rise of less than
    ``impact_min`` from the trough is a shoulder, and the touch-down is the trough itself. Lift: after the
    core the residual is the tip's own acceleration, growing from zero; the line through its crossings of
    1× and 2× ``threshold`` extrapolated to zero (the asymptote of ‖noise + J·τ‖) gives the departure,
    also for a gentle lift; if the residual never gets that high within ``lift_search`` samples, the
    crossing of ``threshold`` stepped back to ``lift_low`` (hysteresis). Times in samples (NaN where not
    found); the third output is the index of the pulse peak (−1: no plant)."""
    m = quiet_start.shape[0]
    n = resid.shape[0]
    plant = np.full(m, np.nan)
    lift = np.full(m, np.nan)
    peak = np.full(m, -1, dtype=np.int64)
    prev_stop = 0
    for i in range(m):
        qs = quiet_start[i]
        qe = quiet_stop[i]
        lo = max(prev_stop, qs - lookback, 1)
        prev_stop = qe
        if qs - lo < 2:
            continue
        # hysteresis δ from the noise of a_up in the core (MAD of its differences): 4σ, at least 0.2 m/s²
        nq = qe - qs
        if nq >= 3:
            dd = np.abs(np.diff(a_up[qs:qe]))
            sigma = 1.4826 * np.median(dd) / np.sqrt(2.0)
        else:
            sigma = 0.25
        delta = max(4.0 * sigma, 0.2)
        # up the pulse (backwards in time) to its peak, stopping once it has fallen by δ from the best
        k = qs
        best = a_up[qs]
        j = qs
        while j > lo:
            j -= 1
            if a_up[j] > best:
                best = a_up[j]
                k = j
            elif a_up[j] < best - delta:
                break
        if best - a_up[qs] < 2.0 * impact_min:
            # no stopping pulse: a pole held still in the air, or a slow swing drifting below the threshold
            continue
        # down to the trough before it
        kd = k
        low = a_up[k]
        j = k
        while j > lo:
            j -= 1
            if a_up[j] < low:
                low = a_up[j]
                kd = j
            elif a_up[j] > low + delta:
                break
        height = best - low
        if k == kd:
            continue
        if height < impact_min:
            # a shoulder, not a pulse: at 100 Hz a 10-ms stop right after a hard braking of the swing is
            # one or two samples, with no trough between them; the touch-down is at the shoulder
            plant[i] = float(kd)
            peak[i] = k
        else:
            c20 = _crossing_up(a_up, low + 0.2 * height, kd + 1, k + 1)
            c50 = _crossing_up(a_up, low + 0.5 * height, kd + 1, k + 1)
            if c20 < 0 or c50 < 0:
                continue
            # the line through (c20, b + 0.2h) and (c50, b + 0.5h) meets b at c20 − (c50 − c20)·0.2/0.3
            plant[i] = max(c20 - (c50 - c20) * (0.2 / 0.3), float(kd))
            peak[i] = k
        # lift
        stop = min(n, qe + lift_search)
        if i + 1 < m:
            stop = min(stop, quiet_start[i + 1])
        c1 = _crossing_up(resid, threshold, qe - 1, stop)
        c2 = _crossing_up(resid, 2.0 * threshold, qe, stop) if c1 >= 0 else -1.0
        if c1 >= 0 and c2 > c1:
            # the line through (c1, thr) and (c2, 2·thr) meets zero at c1 − (c2 − c1)
            lift[i] = max(c1 - (c2 - c1), float(qs))
        elif qe < n:
            j = qe
            while j > qs and resid[j - 1] > lift_low:
                j -= 1
            if j > 0 and resid[j] != resid[j - 1]:
                lift[i] = (j - 1) + (lift_low - resid[j - 1]) / (resid[j] - resid[j - 1])
            else:
                lift[i] = float(j)
    return plant, lift, peak


@nb.njit(cache=True)
def quiet_cores(
    resid: FloatArray, threshold: float, gap: int, spike: float, min_length: int
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Runs where ``resid`` ≤ ``threshold`` at least ``min_length`` samples long, bridging excursions
    above it that are shorter than ``gap`` samples *and* never reach ``spike`` (sensor noise, not a lift
    or an impact: a hard 2-ms impact is as short but far higher). Start and end (exclusive) indices."""
    n = resid.shape[0]
    quiet = np.empty(n, dtype=np.bool_)
    for k in range(n):
        quiet[k] = resid[k] <= threshold
    k = 0
    while k < n:
        if not quiet[k]:
            s = k
            top = resid[k]
            while k < n and not quiet[k]:
                if resid[k] > top:
                    top = resid[k]
                k += 1
            if s > 0 and k < n and k - s < gap and top < spike:
                quiet[s:k] = True
        else:
            k += 1
    return true_runs(quiet, min_length)
