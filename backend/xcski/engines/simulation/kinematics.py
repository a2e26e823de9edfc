"""ZXY Euler-angle kinematics (thesis §2.4: "The applied sequence of Euler angles is ZXY").

Convention (decided in docs/simulation.md, notes §1.2 point 1): ``A = Rz(φ)·Rx(θ)·Ry(ψ)``, intrinsic
z–x′–y″; φ is the heading about global Z (up), θ the roll about the body's forward x′ axis, ψ the pitch
about the body's lateral y″ axis.  The angular velocity in body axes is ``ω̄ = Ḡ(θ)·θ̇`` with the Ḡ
below (derived from ``ω̃̄ = Aᵀ Ȧ``); det Ḡ = cos θ, so the only singularity is θ = ±90°.
"""

from __future__ import annotations

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


@nb.njit(cache=True)
def rotation_zxy(phi: float, theta: float, psi: float) -> FloatArray:
    """Rotation matrix A = Rz(φ) Rx(θ) Ry(ψ) (body → global)."""
    cf, sf = np.cos(phi), np.sin(phi)
    ct, st = np.cos(theta), np.sin(theta)
    cp, sp = np.cos(psi), np.sin(psi)
    a = np.empty((3, 3))
    a[0, 0] = cf * cp - sf * st * sp
    a[0, 1] = -sf * ct
    a[0, 2] = cf * sp + sf * st * cp
    a[1, 0] = sf * cp + cf * st * sp
    a[1, 1] = cf * ct
    a[1, 2] = sf * sp - cf * st * cp
    a[2, 0] = -ct * sp
    a[2, 1] = st
    a[2, 2] = ct * cp
    return a


@nb.njit(cache=True)
def g_bar(theta: float, psi: float) -> FloatArray:
    """Ḡ: body-frame angular velocity ω̄ = Ḡ [φ̇, θ̇, ψ̇] (columns: φ̇, θ̇, ψ̇)."""
    ct, st = np.cos(theta), np.sin(theta)
    cp, sp = np.cos(psi), np.sin(psi)
    g = np.zeros((3, 3))
    g[0, 0] = -sp * ct
    g[0, 1] = cp
    g[1, 0] = st
    g[1, 2] = 1.0
    g[2, 0] = cp * ct
    g[2, 1] = sp
    return g


@nb.njit(cache=True)
def g_bar_dot(theta: float, psi: float, theta_d: float, psi_d: float) -> FloatArray:
    """Time derivative of Ḡ (its entries depend on θ and ψ only)."""
    ct, st = np.cos(theta), np.sin(theta)
    cp, sp = np.cos(psi), np.sin(psi)
    g = np.zeros((3, 3))
    g[0, 0] = -cp * ct * psi_d + sp * st * theta_d
    g[0, 1] = -sp * psi_d
    g[1, 0] = ct * theta_d
    g[2, 0] = -sp * ct * psi_d - cp * st * theta_d
    g[2, 1] = cp * psi_d
    return g


def rotation_zxy_many(angles: ArrayLike) -> FloatArray:
    """Vectorised A for angles of shape (..., 3) → (..., 3, 3)."""
    ang = np.asarray(angles, dtype=float)
    f, t, p = ang[..., 0], ang[..., 1], ang[..., 2]
    cf, sf, ct, st, cp, sp = np.cos(f), np.sin(f), np.cos(t), np.sin(t), np.cos(p), np.sin(p)
    a = np.empty(ang.shape[:-1] + (3, 3))
    a[..., 0, 0] = cf * cp - sf * st * sp
    a[..., 0, 1] = -sf * ct
    a[..., 0, 2] = cf * sp + sf * st * cp
    a[..., 1, 0] = sf * cp + cf * st * sp
    a[..., 1, 1] = cf * ct
    a[..., 1, 2] = sf * sp - cf * st * cp
    a[..., 2, 0] = -ct * sp
    a[..., 2, 1] = st
    a[..., 2, 2] = ct * cp
    return a


def euler_zxy_from_matrix(a: ArrayLike) -> FloatArray:
    """Inverse of :func:`rotation_zxy` for (..., 3, 3) → (..., 3) with θ ∈ [−π/2, π/2].

    From the entries: A32 = sin θ, (A12, A22) = cos θ (−sin φ, cos φ),
    (A31, A33) = cos θ (−sin ψ, cos ψ).
    """
    m = np.asarray(a, dtype=float)
    if m.shape[-2:] != (3, 3):
        raise ValueError(f"rotation matrices must have shape (..., 3, 3), got {m.shape}")
    theta = np.arcsin(np.clip(m[..., 2, 1], -1.0, 1.0))
    phi = np.arctan2(-m[..., 0, 1], m[..., 1, 1])
    psi = np.arctan2(-m[..., 2, 0], m[..., 2, 2])
    return np.stack([phi, theta, psi], axis=-1)
