"""Compiled equations of motion (eq. 2.29 / 3.1) for the 18-coordinate augmented formulation.

    [ M   Cqᵀ ] [ q̈ ]   [ Qe + Qv                                ]
    [ Cq  0   ] [ λ  ] = [ Qd − 2α(Cq q̇ + Ct) − β² C              ]

M and Qv per body with R at the CoM (Shabana, Computational Dynamics, Euler-angle form; notes §4.3):
M = diag(m I₃, Ḡᵀ Ī Ḡ),  Qv = [0; −Ḡᵀ(ω̄ × Ī ω̄ + Ī Ḡ̇ θ̇)].  Forces (all through CoMs, eq. 2.26–2.28):
gravity on every body, Coulomb ski–snow friction on the ski (eq. 2.23, regularised by tanh(|v|/ε) so the
right-hand side stays smooth at rest), air drag on body 3 (eq. 2.25) and the pushing leg's binding force
on body 3 (eq. 2.28, rotated from the pushing ski's axes).
"""

from __future__ import annotations

import numba as nb
import numpy as np
from numpy.typing import NDArray

from xcski.engines.simulation import _gen_model1, _gen_model2
from xcski.engines.simulation.kinematics import g_bar, g_bar_dot
from xcski.engines.simulation.laws import eval_law

FloatArray = NDArray[np.float64]
N_Q = 18
N_C = 17
# scalar slots
S_G, S_MU, S_NORMAL, S_EPS, S_HALF_RHO_CDA, S_ALPHA, S_BETA, S_T0, S_PUSH_HEADING = range(9)
N_SCALARS = 9


@nb.njit(cache=True)
def eval_constraints(
    model: int, q: FloatArray, u: FloatArray, d: FloatArray, dd: FloatArray, ddd: FloatArray, p: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    C = np.zeros(N_C)
    Cq = np.zeros((N_C, N_Q))
    Ct = np.zeros(N_C)
    Qd = np.zeros(N_C)
    if model == 1:
        _gen_model1.evaluate(q, u, d, dd, ddd, p, C, Cq, Ct, Qd)
    else:
        _gen_model2.evaluate(q, u, d, dd, ddd, p, C, Cq, Ct, Qd)
    return C, Cq, Ct, Qd


@nb.njit(cache=True)
def drivers_at(laws: FloatArray, tau: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    m = laws.shape[0]
    d = np.empty(m)
    dd = np.empty(m)
    ddd = np.empty(m)
    for j in range(m):
        d[j], dd[j], ddd[j] = eval_law(laws[j], tau)
    return d, dd, ddd


@nb.njit(cache=True)
def mass_matrix_qv(
    q: FloatArray, u: FloatArray, masses: FloatArray, inertias: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """M = diag(m I₃, Ḡᵀ Ī Ḡ) and Qv = [0; −Ḡᵀ(ω̄ × Ī ω̄ + Ī Ḡ̇ θ̇)] per body (3×3 products written out:
    a BLAS call per 3×3 product cost more than the product)."""
    M = np.zeros((N_Q, N_Q))
    Qv = np.zeros(N_Q)
    w, gdu, Iw, r = np.empty(3), np.empty(3), np.empty(3), np.empty(3)
    for i in range(3):
        o = 6 * i
        for k in range(3):
            M[o + k, o + k] = masses[i]
        th, ps = q[o + 4], q[o + 5]
        G = g_bar(th, ps)
        Gd = g_bar_dot(th, ps, u[o + 4], u[o + 5])
        I = inertias[i]
        for a in range(3):  # ω̄ = Ḡ θ̇ and Ḡ̇ θ̇
            w[a] = G[a, 0] * u[o + 3] + G[a, 1] * u[o + 4] + G[a, 2] * u[o + 5]
            gdu[a] = Gd[a, 0] * u[o + 3] + Gd[a, 1] * u[o + 4] + Gd[a, 2] * u[o + 5]
        for a in range(3):
            Iw[a] = I[a, 0] * w[0] + I[a, 1] * w[1] + I[a, 2] * w[2]
        # r = ω̄ × Ī ω̄ + Ī Ḡ̇ θ̇
        r[0] = w[1] * Iw[2] - w[2] * Iw[1]
        r[1] = w[2] * Iw[0] - w[0] * Iw[2]
        r[2] = w[0] * Iw[1] - w[1] * Iw[0]
        for a in range(3):
            r[a] += I[a, 0] * gdu[0] + I[a, 1] * gdu[1] + I[a, 2] * gdu[2]
        for a in range(3):
            Qv[o + 3 + a] = -(G[0, a] * r[0] + G[1, a] * r[1] + G[2, a] * r[2])
            for b in range(3):
                acc = 0.0
                for c in range(3):
                    acc += G[c, a] * (I[c, 0] * G[0, b] + I[c, 1] * G[1, b] + I[c, 2] * G[2, b])
                M[o + 3 + a, o + 3 + b] = acc
    return M, Qv


@nb.njit(cache=True)
def coulomb_friction(speed: float, mu_n: float, eps: float) -> float:
    """Magnitude of the ski–snow friction force, μ|N| (eq. 2.23), regularised as tanh(|v|/ε) at rest.

    The one copy of the law: the full model (applied_forces), the reduced 1-DoF path (reduced._accel)
    and the steady-state power balance (steady) all call it."""
    return mu_n * np.tanh(speed / eps)


@nb.njit(cache=True)
def applied_forces(
    t: float, u: FloatArray, masses: FloatArray, push_laws: FloatArray, scal: FloatArray
) -> FloatArray:
    """External forces on each body (3×3, rows = bodies), gravity excluded."""
    F = np.zeros((3, 3))
    # eq. 2.23: friction opposes the ski's velocity, |N| = body weight (thesis), regularised at rest
    v1 = u[0:3]
    sp1 = np.sqrt(v1[0] ** 2 + v1[1] ** 2 + v1[2] ** 2)
    if sp1 > 0.0:
        f = -coulomb_friction(sp1, scal[S_MU] * scal[S_NORMAL], scal[S_EPS]) / sp1
        F[0, 0] = f * v1[0]
        F[0, 1] = f * v1[1]
        F[0, 2] = f * v1[2]
    # eq. 2.25: drag −½ρ|v|² cd A v/|v| on body 3
    v3 = u[12:15]
    sp3 = np.sqrt(v3[0] ** 2 + v3[1] ** 2 + v3[2] ** 2)
    for k in range(3):
        F[2, k] = -scal[S_HALF_RHO_CDA] * sp3 * v3[k]
    # eq. 2.28: pushing-leg binding force, measured in the pushing ski's axes (x along, y left, z up)
    tau = t - scal[S_T0]
    fx = eval_law(push_laws[0], tau)[0]
    fy = eval_law(push_laws[1], tau)[0]
    fz = eval_law(push_laws[2], tau)[0]
    c = np.cos(scal[S_PUSH_HEADING])
    s = np.sin(scal[S_PUSH_HEADING])
    F[2, 0] += c * fx - s * fy
    F[2, 1] += s * fx + c * fy
    F[2, 2] += fz
    return F


@nb.njit(cache=True)
def accelerations(
    model: int,
    t: float,
    q: FloatArray,
    u: FloatArray,
    masses: FloatArray,
    inertias: FloatArray,
    laws: FloatArray,
    push_laws: FloatArray,
    p: FloatArray,
    scal: FloatArray,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Solve eq. 2.29 once: returns (q̈, λ, C, Ċ)."""
    d, dd, ddd = drivers_at(laws, t - scal[S_T0])
    C, Cq, Ct, Qd = eval_constraints(model, q, u, d, dd, ddd, p)
    M, Qv = mass_matrix_qv(q, u, masses, inertias)
    F = applied_forces(t, u, masses, push_laws, scal)
    Q = Qv.copy()
    for i in range(3):
        for k in range(3):
            Q[6 * i + k] += F[i, k]
        Q[6 * i + 2] -= masses[i] * scal[S_G]
    Cdot = Cq @ u + Ct
    gamma = Qd - 2.0 * scal[S_ALPHA] * Cdot - scal[S_BETA] ** 2 * C
    # eq. 2.29 by its Schur complement: M is block-diagonal (m I₃ and Ḡᵀ Ī Ḡ per body), so with
    # S = Cq M⁻¹ Cqᵀ (17×17, Cq of full rank): λ = S⁻¹ (Cq M⁻¹ Q − γ), q̈ = M⁻¹ (Q − Cqᵀ λ)
    Minv = np.zeros((N_Q, N_Q))
    for i in range(3):
        o = 6 * i
        for k in range(3):
            Minv[o + k, o + k] = 1.0 / masses[i]
        Minv[o + 3 : o + 6, o + 3 : o + 6] = np.linalg.inv(M[o + 3 : o + 6, o + 3 : o + 6])
    MinvCqT = Minv @ Cq.T
    lam = np.linalg.solve(Cq @ MinvCqT, Cq @ (Minv @ Q) - gamma)
    qdd = Minv @ Q - MinvCqT @ lam
    return qdd, lam, C, Cdot


@nb.njit(cache=True)
def rhs(
    model: int,
    t: float,
    y: FloatArray,
    masses: FloatArray,
    inertias: FloatArray,
    laws: FloatArray,
    push_laws: FloatArray,
    p: FloatArray,
    scal: FloatArray,
) -> FloatArray:
    q = y[:N_Q]
    u = y[N_Q:]
    qdd, _, _, _ = accelerations(model, t, q, u, masses, inertias, laws, push_laws, p, scal)
    out = np.empty(2 * N_Q)
    out[:N_Q] = u
    out[N_Q:] = qdd
    return out


@nb.njit(cache=True)
def outputs(
    model: int,
    ts: FloatArray,
    Y: FloatArray,
    masses: FloatArray,
    inertias: FloatArray,
    laws: FloatArray,
    push_laws: FloatArray,
    p: FloatArray,
    scal: FloatArray,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """q̈, λ, applied forces, ‖C‖ and ‖Ċ‖ at the output samples (Y: n × 36)."""
    n = ts.size
    qdd = np.empty((n, N_Q))
    lam = np.empty((n, N_C))
    Fap = np.empty((n, 3, 3))
    cn = np.empty(n)
    cdn = np.empty(n)
    for k in range(n):
        q = Y[k, :N_Q].copy()
        u = Y[k, N_Q:].copy()
        a, l, C, Cd = accelerations(model, ts[k], q, u, masses, inertias, laws, push_laws, p, scal)
        qdd[k] = a
        lam[k] = l
        Fap[k] = applied_forces(ts[k], u, masses, push_laws, scal)
        cn[k] = np.sqrt(np.sum(C * C))
        cdn[k] = np.sqrt(np.sum(Cd * Cd))
    return qdd, lam, Fap, cn, cdn
