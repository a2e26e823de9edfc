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

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.ndimage import uniform_filter1d

from ._kernels import (
    free_contact_mask,
    inertial_block_means,
    integrate_gyro_trapezoid,
    keep_long_runs,
    mcginnis_filter,
    pendulum_kernel,
    residual_mask_from_blocks,
    rest_bias_apply,
    roll_pitch_dcm,
    roll_pitch_of_up,
    row_norm,
    vertical_and_angles,
)
from .filtering import G, as_vectors, butter_sos, check_rate, detect_rest, filtfilt_sos, lowpass, runs
from .pendulum import as_offset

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
