"""Compiled inner loops of the pole engine (numba, ``cache=True``).

Only the parts that are inherently sequential live here: strapdown integration of the gyro and the
McGinnis et al. gated PI complementary filter. Everything else in the engine is vectorised numpy/scipy.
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
        ang = np.sqrt(rx * rx + ry * ry + rz * rz)
        s = np.sin(0.5 * ang) / ang if ang > 1e-12 else 0.5  # sin(x/2)/x → ½ as x → 0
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
    sensor → lab). Returns the DCMs (n×3×3) and the integral bias state c (n×3, rad/s).
    """
    n = w.shape[0]
    Rs = np.empty((n, 3, 3))
    cs = np.zeros((n, 3))
    Rs[0] = R0
    c = np.zeros(3)
    what_prev = w[0].copy()
    Rm = np.empty((3, 3))
    Rk = np.empty((3, 3))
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
            Rs[k - 1],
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
        # 4. correction step with the trapezoid of the corrected rates
        _phi(
            Rs[k - 1],
            0.5 * dt * (what_prev[0] + wh0),
            0.5 * dt * (what_prev[1] + wh1),
            0.5 * dt * (what_prev[2] + wh2),
            Rk,
        )
        for i in range(3):
            for j in range(3):
                Rs[k, i, j] = Rk[i, j]
        what_prev[0] = wh0
        what_prev[1] = wh1
        what_prev[2] = wh2
        cs[k, 0] = c[0]
        cs[k, 1] = c[1]
        cs[k, 2] = c[2]
    return Rs, cs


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
def sosfilt_columns(sos: FloatArray, x: FloatArray, zi: FloatArray) -> FloatArray:
    """Cascade of biquads (scipy ``sos`` layout, transposed direct form II) along axis 0 of x (n×c).

    ``zi`` (sections × 2 × c) is the initial state. Same recursion as ``scipy.signal.sosfilt``; compiled and
    column-wise so that 3-axis IMU signals are filtered in one pass over memory.
    """
    n, c = x.shape
    ns = sos.shape[0]
    y = np.empty((n, c))
    z = zi.copy()
    for j in range(c):
        for k in range(n):
            v = x[k, j]
            for s in range(ns):
                b0, b1, b2, a1, a2 = sos[s, 0], sos[s, 1], sos[s, 2], sos[s, 4], sos[s, 5]
                out = b0 * v + z[s, 0, j]
                z[s, 0, j] = b1 * v - a1 * out + z[s, 1, j]
                z[s, 1, j] = b2 * v - a2 * out
                v = out
            y[k, j] = v
    return y


@nb.njit(cache=True)
def rotate_vectors(q: FloatArray, v: FloatArray, inverse: bool) -> FloatArray:
    """R(q)·v (or R(q)ᵀ·v) per row for unit quaternions (w, x, y, z), without forming the n×3×3 DCMs."""
    n = q.shape[0]
    out = np.empty((n, 3))
    for k in range(n):
        w, x, y, z = q[k, 0], q[k, 1], q[k, 2], q[k, 3]
        r00 = 1 - 2 * (y * y + z * z)
        r01 = 2 * (x * y - w * z)
        r02 = 2 * (x * z + w * y)
        r10 = 2 * (x * y + w * z)
        r11 = 1 - 2 * (x * x + z * z)
        r12 = 2 * (y * z - w * x)
        r20 = 2 * (x * z - w * y)
        r21 = 2 * (y * z + w * x)
        r22 = 1 - 2 * (x * x + y * y)
        a, b, c = v[k, 0], v[k, 1], v[k, 2]
        if inverse:
            out[k, 0] = r00 * a + r10 * b + r20 * c
            out[k, 1] = r01 * a + r11 * b + r21 * c
            out[k, 2] = r02 * a + r12 * b + r22 * c
        else:
            out[k, 0] = r00 * a + r01 * b + r02 * c
            out[k, 1] = r10 * a + r11 * b + r12 * c
            out[k, 2] = r20 * a + r21 * b + r22 * c
    return out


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
