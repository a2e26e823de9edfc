"""The pole as an inverted pendulum about its planted tip (thesis §5.2, eq. 5.3).

With the tip O fixed (v_O = a_O = 0) the acceleration of a point at r from the tip is
``a = ω̇ × r + ω × (ω × r)`` (eq. 5.3 with a_O = 0); everything is expressed in sensor axes, so no
orientation is needed for the prediction itself.
"""

from __future__ import annotations

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray

from .filtering import as_vectors, check_rate, lowpass

FloatArray = NDArray[np.float64]


def as_offset(grip_offset: ArrayLike) -> FloatArray:
    """Validate a tip → sensor vector (m, sensor axes)."""
    r = np.asarray(grip_offset, dtype=float).reshape(-1)
    if r.size != 3 or not np.all(np.isfinite(r)):
        raise ValueError(
            f"grip_offset must be a 3-vector in metres (tip → sensor, sensor axes), got {grip_offset!r}"
        )
    if not 0.05 <= float(np.linalg.norm(r)) <= 3.0:
        raise ValueError(
            f"grip_offset length {np.linalg.norm(r):.3f} m is not a plausible pole position (0.05–3 m)"
        )
    return r


def pendulum_acceleration(
    gyro: ArrayLike, rate: float, grip_offset: ArrayLike, cutoff: float | None = 10.0, order: int = 2
) -> tuple[FloatArray, FloatArray]:
    """Predicted sensor acceleration ``ω̇ × r + ω × (ω × r)`` (eq. 5.3, a_O = 0) and the ω used for it.

    ``gyro`` (rad/s, bias removed) is low-passed zero-phase at ``cutoff`` Hz before differentiating
    (``None`` skips that, e.g. when the caller has filtered already).
    """
    rate = check_rate(rate)
    w = as_vectors("gyro", gyro)
    r = as_offset(grip_offset)
    if cutoff is not None:
        w = lowpass(w, rate, min(cutoff, 0.45 * rate), order=order)
    # compiled: ω̇ by central differences of the low-passed ω (raw-gyro noise at 1 kHz would give ~35 m/s²
    # of noise in ω̇ × r, notes §1.4 e) and both cross products, in one pass
    a_pred = pendulum_kernel(np.ascontiguousarray(w), float(rate), r)
    return a_pred, w


def tip_residual(
    acc: ArrayLike, up_sensor: ArrayLike | None, a_pred: FloatArray, g: float = 9.80665
) -> FloatArray:
    """Linear acceleration left unexplained by the pendulum: ≈ 0 while the tip is planted (hypothesis 2).

    With an orientation (``up_sensor``, the lab vertical in sensor axes) the grip's linear acceleration is
    ``f − g·up`` (f the specific force) and the residual is ``‖f − g·up − a_pred‖``. Without one, the
    orientation-free variant ``| ‖f − a_pred‖ − g |`` is used (blind to residuals perpendicular to gravity).
    """
    f = np.asarray(acc, dtype=float)
    if up_sensor is None:
        return np.abs(np.linalg.norm(f - a_pred, axis=1) - g)
    u = np.asarray(up_sensor, dtype=float)
    return np.linalg.norm(f - g * u - a_pred, axis=1)


# ---- compiled kernels (numba, cache=True): the inner loops of this module's functions ----------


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
