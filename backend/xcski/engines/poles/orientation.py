"""Pole roll and pitch from a 6-axis IMU (thesis §5.3).

Three methods, so users can compare:

``"mcginnis"`` (the "thesis method")
    The thesis's method: the gated PI complementary filter of McGinnis et al. (2014), implemented from the
    equations re-stated in the notes (§1.1; the authors' code is GPL and was not ported). Its gates freeze
    the correction while the pole moves, so it drifts without still periods. As in the thesis (§5.3) the
    gyro and accelerometer are first low-passed (1st-order Butterworth, 10 Hz, zero-phase): that is the
    default, ``prefilter=True``. The filter then integrates a gyro whose fast rotation has been cut
    (|H| = 1/√(1 + (f/10 Hz)²)), which costs accuracy on fast motion: BROAD trial 07 (fast rotation)
    21.1° inclination RMSE with the prefilter, 2.8° with ``prefilter=False`` (raw gyro), same camera lag
    (tests/engines/poles/test_poles_broad.py).

``"pole"`` (default, ours)
    An offline tilt smoother. (1) The gyro bias is measured at *every* rest period and interpolated
    between them. (2) The debiased gyro is integrated with the trapezoid rule into a strapdown frame I
    that drifts only slowly. (3) The specific force is rotated into I and low-passed zero-phase there:
    over a few seconds the mean linear acceleration of a body with bounded velocity is Δv/T ≈ 0, so what
    is left is gravity, i.e. the vertical of I — the same physics as VQF's inertial-frame accelerometer
    filter (Laidig & Seel 2023), but acausal, so it has no lag. (4) With ``grip_offset`` the specific
    force is first compensated by the inverted-pendulum prediction (eq. 5.3) wherever the tip is planted,
    so the input to (3) is pure gravity there (notes §1.4 f).

``"vqf"``
    The ``vqf`` package's offline filter (the best open filter measured in the notes, §2.4).

Yaw is unobservable without a magnetometer (thesis §5.6): no method invents it. ``dcm`` is returned with
heading zero, ``R = Ry(pitch)·Rx(roll)`` (sensor → lab, z up), and roll/pitch are the ZYX Euler angles
``roll = atan2(u_y, u_z)``, ``pitch = atan2(−u_x, √(u_y² + u_z²))`` of the lab vertical u in sensor axes.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.ndimage import uniform_filter1d

from .filtering import (
    G,
    as_vectors,
    butter_sos,
    check_rate,
    detect_rest,
    filtfilt_sos,
    lowpass,
    row_norm,
    runs,
)
from .pendulum import as_offset, pendulum_kernel

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
Progress = Callable[[float, str], None]

METHODS = ("pole", "mcginnis", "vqf")


@dataclass(frozen=True)
class Orientation:
    """Roll/pitch of the sensor (rad), the heading-free DCM (n×3×3, sensor → lab) and the gyro bias used."""

    method: str
    rate: float
    roll: FloatArray
    pitch: FloatArray
    up: FloatArray
    gyro_bias: FloatArray
    rest: BoolArray
    compensated: BoolArray

    @cached_property
    def dcm(self) -> FloatArray:
        """Heading-free DCMs R = Ry(pitch)·Rx(roll) (n×3×3, sensor → lab), built on first use: at 72 bytes a
        sample they would otherwise dominate the memory of an hour at 1 kHz."""
        return dcm_from_roll_pitch(self.roll, self.pitch)

    def to_arrays(self) -> dict[str, np.ndarray]:
        return {
            "roll": self.roll,
            "pitch": self.pitch,
            "up": self.up,
            "gyro_bias": self.gyro_bias,
            "rest": self.rest,
            "compensated": self.compensated,
        }

    def summary(self) -> dict[str, Any]:
        return {
            "method": self.method,
            "rate_hz": self.rate,
            "n": int(self.roll.size),
            "rest_fraction": float(self.rest.mean()),
            "compensated_fraction": float(self.compensated.mean()),
            "roll_deg_range": [float(np.degrees(self.roll.min())), float(np.degrees(self.roll.max()))],
            "pitch_deg_range": [float(np.degrees(self.pitch.min())), float(np.degrees(self.pitch.max()))],
            "gyro_bias_dps_mean": np.degrees(self.gyro_bias.mean(axis=0)).tolist(),
            "yaw": "unobservable without a magnetometer; dcm has heading 0",
        }


def roll_pitch_from_up(up: FloatArray) -> tuple[FloatArray, FloatArray]:
    """ZYX roll and pitch from the lab vertical expressed in sensor axes (third row of the DCM)."""
    return roll_pitch_of_up(np.ascontiguousarray(up, dtype=float))


def dcm_from_roll_pitch(roll: FloatArray, pitch: FloatArray) -> FloatArray:
    """R = Ry(pitch)·Rx(roll): sensor → lab with zero heading (compiled; n×3×3)."""
    return roll_pitch_dcm(np.ascontiguousarray(roll, dtype=float), np.ascontiguousarray(pitch, dtype=float))


def quat_to_dcm(q: FloatArray) -> FloatArray:
    """Unit quaternions (w, x, y, z) → rotation matrices (n×3×3)."""
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    R = np.empty((q.shape[0], 3, 3))
    R[:, 0, 0] = 1 - 2 * (y * y + z * z)
    R[:, 0, 1] = 2 * (x * y - w * z)
    R[:, 0, 2] = 2 * (x * z + w * y)
    R[:, 1, 0] = 2 * (x * y + w * z)
    R[:, 1, 1] = 1 - 2 * (x * x + z * z)
    R[:, 1, 2] = 2 * (y * z - w * x)
    R[:, 2, 0] = 2 * (x * z - w * y)
    R[:, 2, 1] = 2 * (y * z + w * x)
    R[:, 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def quat_up(q: FloatArray) -> FloatArray:
    """Third row of the rotation matrix of unit quaternions (w, x, y, z): the lab vertical in sensor axes
    (n×3), without forming the n×3×3 DCMs."""
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    return np.column_stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)])


def rest_bias(
    gyro: FloatArray, rest: BoolArray, rate: float, min_rest: float
) -> tuple[FloatArray, FloatArray, int]:
    """Gyro bias per rest run (mean rate), linearly interpolated in time between run centres; returns
    (bias, gyro − bias, number of rest runs).

    Tracking the bias at every rest — not only the first, as McGinnis does — follows temperature drift
    over long sessions. Before the first and after the last rest the nearest estimate is held.
    """
    start, end = runs(rest, min_length=max(2, int(round(min_rest * rate))))
    if start.size == 0:
        return np.zeros(gyro.shape), gyro.copy(), 0
    bias, w = rest_bias_apply(np.ascontiguousarray(gyro), start, end)
    return bias, w, int(start.size)


def _mask_runs(mask: BoolArray, min_length: int) -> BoolArray:
    """``mask`` with True runs shorter than ``min_length`` samples removed."""
    return keep_long_runs(np.ascontiguousarray(mask, dtype=bool), int(min_length))


def _vertical_blocks(
    q: FloatArray,
    acc: FloatArray,
    a_pred: FloatArray,
    comp: BoolArray,
    rest: BoolArray,
    swing_weight: float,
    rate: float,
    cutoff: float,
    padtime: float,
) -> tuple[FloatArray, int]:
    """The gravity direction in the strapdown frame, low-passed: rotate f − comp·a_pred into the frame and
    low-pass it zero-phase there (2nd-order Butterworth at ``cutoff``, normalised convolution with weight 1
    on compensated contact and rest, ``swing_weight`` elsewhere). Returns the filtered block values and the
    block length; the kernels vertical_and_angles and residual_mask_from_blocks interpolate, normalise
    and rotate them back to sensor axes per sample.

    The cut-off is far below the sample rate, so the filtering runs on block means (≥ 40·cutoff and
    ≥ 25 Hz; a boxcar, sinc(b·f/rate) ≈ 1 at the cut-off) computed in the same pass as the rotation, and
    the back-rotation interpolates: no n-sized intermediate at all. The weight column only rescales each
    3-vector by a positive number, so the direction is unaffected by it.
    """
    n = acc.shape[0]
    b = int(max(1, np.floor(rate / max(40.0 * cutoff, 25.0))))
    if n // b < 8:
        b = 1
    blocks = inertial_block_means(q, acc, a_pred, comp, rest, float(swing_weight), b)
    r2 = rate / b
    sos = butter_sos(2, min(cutoff, 0.45 * r2) / (r2 / 2))
    # mirror (even) padding over ~3 time constants: a short odd extension would initialise this slow
    # filter from a single noisy edge sample (degrees of error in the first seconds)
    filtfilt_sos(sos, blocks, padlen=int(padtime * r2), padtype="even", out=blocks)
    return blocks, b


def _pole(
    acc: FloatArray,
    gyro: FloatArray,
    rate: float,
    grip_offset: ArrayLike | None,
    tau_acc: float = 3.0,
    rest_window: float = 1.0,
    min_rest: float = 1.5,
    contact_threshold: float = 1.5,
    min_contact: float = 0.05,
    contact: ArrayLike | None = None,
    swing_weight: float = 1e-3,
    refine: bool = True,
    pendulum_cutoff: float = 10.0,
    min_support: float = 0.01,
    progress: Progress | None = None,
) -> Orientation:
    if tau_acc <= 0:
        raise ValueError(f"tau_acc must be positive seconds, got {tau_acc!r}")
    n = acc.shape[0]
    rest = detect_rest(acc, gyro, rate, window=rest_window)
    bias, w, _ = rest_bias(gyro, rest, rate, min_rest)
    if progress:
        progress(0.2, "orientation: gyro bias")
    q = integrate_gyro_trapezoid(w, 1.0 / rate)
    if progress:
        progress(0.4, "orientation: strapdown")
    comp = np.zeros(n, dtype=bool)
    a_pred = np.zeros((1, 3))  # read only where comp is True
    if grip_offset is not None:
        r = as_offset(grip_offset)
        # eq. 5.3 prediction from the 10-Hz low-passed debiased gyro (pendulum.pendulum_acceleration),
        # filtered in place: the raw debiased rate is not needed after the strapdown integration
        lowpass(w, rate, min(pendulum_cutoff, 0.45 * rate), order=2, out=w)
        a_pred = pendulum_kernel(w, float(rate), r)
        del w  # before the force filter allocates its buffer
        if contact is None and refine:
            pass  # first pass without the model (below); its residual gives the contact mask
        elif contact is None:
            # orientation-free contact test (|‖f − a_pred‖ − g| small) on the low-passed force
            f_lp = lowpass(acc, rate, min(10.0, 0.45 * rate), order=2)
            ok = free_contact_mask(f_lp, a_pred, G, float(contact_threshold))
            del f_lp
            comp = keep_long_runs(ok, max(1, int(round(min_contact * rate))))
        else:
            comp = np.asarray(contact, dtype=bool)
            if comp.shape != (n,):
                raise ValueError(f"contact mask must have {n} samples, got shape {comp.shape}")
            comp = np.ascontiguousarray(comp)
    else:
        del w
    fc = 1.0 / (2.0 * np.pi * tau_acc)
    padtime = 3.0 * tau_acc
    # Normalised convolution: only samples known to be pure gravity (compensated contact, rest) vote —
    # while the tip is planted f − a_pred is gravity alone (eq. 5.3, notes §1.4 f). Removing the linear
    # acceleration during contact alone would break the Δv/T ≈ 0 argument: the swing's own mean acceleration
    # is minus the contact's, so it must not be averaged in. Other samples keep a tiny weight so that long
    # swings without any contact still have an estimate. Without the pendulum model every sample weighs 1.
    sw = float(swing_weight) if grip_offset is not None else 1.0
    two_pass = grip_offset is not None and contact is None and refine
    # with refinement the first pass weighs every sample alike and uses no model (Δv/T ≈ 0 alone): an
    # orientation-free contact test (|‖f − a_pred‖ − g| small) is blind to tip accelerations perpendicular
    # to gravity, and on slow swings and gentle lifts it passed half the swing, whose weight-1 votes then
    # flipped the vertical (up to 125° on a 0.5-Hz session with 60-ms lifts)
    blocks, b = _vertical_blocks(q, acc, a_pred, comp, rest, 1.0 if two_pass else sw, rate, fc, padtime)
    if two_pass:
        # second pass: the orientation-aware residual ‖f − g·up − a_pred‖ (eq. 5.3) is a much sharper
        # contact test than the orientation-free one, which swing samples sometimes pass by chance
        ok = residual_mask_from_blocks(q, blocks, b, acc, a_pred, G, float(contact_threshold))
        comp = keep_long_runs(ok, max(1, int(round(min_contact * rate))))
        first, b1 = blocks, b
        blocks, b = _vertical_blocks(q, acc, a_pred, comp, rest, sw, rate, fc, padtime)
        up, roll, pitch = vertical_and_angles(q, blocks, b, n)
        # where no planted or resting sample lies within ±tau_acc (a tip that never comes to rest in the
        # contact, e.g. a 30-ms snow stop in a 0.17-s push) the compensated vertical rests on far-away
        # rests through the filter's tails and follows the strapdown drift (errors of 45–130° on such a
        # session); there the model-free first pass (Δv/T ≈ 0 over all samples) is the estimate to keep
        win = max(1, int(round(2.0 * tau_acc * rate)))
        support = uniform_filter1d((comp | rest).astype(np.float32), win, mode="nearest")
        off = support < min_support
        if off.any():
            up1, _, _ = vertical_and_angles(q, first, b1, n)
            up[off] = up1[off]
            del up1
            roll, pitch = roll_pitch_of_up(up)
    else:
        up, roll, pitch = vertical_and_angles(q, blocks, b, n)
    if progress:
        progress(1.0, "orientation: done")
    return Orientation("pole", rate, roll, pitch, up, bias, rest, comp)


def _mcginnis(
    acc: FloatArray,
    gyro: FloatArray,
    rate: float,
    kp: float = 2.0,
    ki: float = 1.0,
    still: ArrayLike | None = None,
    prefilter: bool = True,
    progress: Progress | None = None,
) -> Orientation:
    n = acc.shape[0]
    rest = detect_rest(acc, gyro, rate)
    if still is None:
        s, e = runs(rest, min_length=max(2, int(round(0.5 * rate))))
        if s.size == 0 or s[0] > 0.2 * n:
            raise ValueError("mcginnis: needs a still period (≥ 0.5 s) near the start of the recording")
        S = np.zeros(n, dtype=bool)
        S[s[0] : e[0]] = True
    else:
        S = np.asarray(still, dtype=bool)
        if S.shape != (n,) or S.sum() < 2:
            raise ValueError(f"mcginnis: still mask must be {n} booleans with at least 2 True")
    if prefilter:  # thesis §5.3: 1st-order 10-Hz Butterworth before the filter (zero-phase offline)
        cut = min(10.0, 0.45 * rate)
        acc = lowpass(acc, rate, cut)
        gyro = lowpass(gyro, rate, cut)
    an = np.linalg.norm(acc, axis=1)
    gn = np.linalg.norm(gyro, axis=1)
    g0, sa = an[S].mean(), an[S].std()
    w0, sw = gn[S].mean(), gn[S].std()
    b0 = gyro[S].mean(axis=0)
    w = np.ascontiguousarray(gyro - b0)
    Z = acc[S].mean(axis=0)
    Z = Z / np.linalg.norm(Z)
    # initial frame: k̂ × Z degenerates when the sensor z axis is vertical (the usual pole mounting),
    # so use the sensor axis least parallel to Z (notes §1.1)
    ax = np.zeros(3)
    ax[int(np.argmin(np.abs(Z)))] = 1.0
    X = np.cross(ax, Z)
    X /= np.linalg.norm(X)
    Y = np.cross(Z, X)
    R0 = np.vstack([X, Y, Z])
    unit = np.ascontiguousarray(acc / np.maximum(an, 1e-12)[:, None])
    up, c = mcginnis_filter(unit, w, R0, 1.0 / rate, kp, ki, g0 - 3 * sa, g0 + 3 * sa, w0 + 3 * sw, an)
    up /= row_norm(up)[:, None]
    roll, pitch = roll_pitch_of_up(up)
    if progress:
        progress(1.0, "orientation: done")
    bias = b0[None, :] + c
    return Orientation(
        "mcginnis",
        rate,
        roll,
        pitch,
        up,
        bias,
        rest,
        np.zeros(n, dtype=bool),
    )


def _vqf(
    acc: FloatArray, gyro: FloatArray, rate: float, progress: Progress | None = None, **params: Any
) -> Orientation:
    from vqf import offlineVQF

    out = offlineVQF(np.ascontiguousarray(gyro), np.ascontiguousarray(acc), None, 1.0 / rate, params or None)
    up = quat_up(np.asarray(out["quat6D"]))
    roll, pitch = roll_pitch_of_up(up)
    rest = np.asarray(out.get("restDetected", np.zeros(acc.shape[0])), dtype=bool)
    if progress:
        progress(1.0, "orientation: done")
    return Orientation(
        "vqf",
        rate,
        roll,
        pitch,
        up,
        np.asarray(out["bias"], dtype=float),
        rest,
        np.zeros(acc.shape[0], dtype=bool),
    )


def estimate_orientation(
    acc: ArrayLike,
    gyro: ArrayLike,
    rate: float,
    method: str = "pole",
    grip_offset: ArrayLike | None = None,
    progress: Progress | None = None,
    **gains: Any,
) -> Orientation:
    """Roll and pitch of a pole IMU.

    ``acc`` specific force in m/s², ``gyro`` in rad/s, both n×3 in sensor axes at ``rate`` Hz.
    ``grip_offset`` (m, tip → sensor, sensor axes) enables the inverted-pendulum compensation of the
    ``"pole"`` method. ``gains`` per method — pole: ``tau_acc`` (s, 3), ``rest_window`` (s, 1),
    ``min_rest`` (s, 1.5), ``contact_threshold`` (m/s², 1.5), ``contact`` (mask); mcginnis: ``kp`` (2),
    ``ki`` (1), ``still`` (mask), ``prefilter`` (True); vqf: any ``offlineVQF`` parameter.
    """
    rate = check_rate(rate)
    a = as_vectors("acc", acc)
    g = as_vectors("gyro", gyro, a.shape[0])
    if method == "pole":
        return _pole(a, g, rate, grip_offset, progress=progress, **gains)
    if grip_offset is not None:
        as_offset(grip_offset)  # validated, but only the pole method uses it
    if method == "mcginnis":
        return _mcginnis(a, g, rate, progress=progress, **gains)
    if method == "vqf":
        return _vqf(a, g, rate, progress=progress, **gains)
    raise ValueError(f"unknown orientation method {method!r}; choose one of {', '.join(METHODS)}")


# ---- compiled kernels (numba, cache=True): the inner loops of this module's functions ----------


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
