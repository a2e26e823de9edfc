"""Energy budget and vertical support balance of a full (18-coordinate) run, hand-overs included.

Within a stroke the work–energy theorem of the constrained system is (notes §4, Shabana)

    ΔT = W_push + W_friction + W_drag + W_gravity + W_drivers,   W_drivers = ∫ −λᵀ Cq q̇ dt        (E1)

where T is the kinetic energy (translation of every CoM plus ½ ω̄ᵀ Ī ω̄, ω̄ = Ḡ θ̇) and the constraint
forces do work only through the rheonomic driving constraints (C13–C17: the prescribed track height, leg
angles and leg extension) - that is the muscular work of the modelled leg's own motion, which the thesis
prescribes instead of computing.  At each hand-over the model is placed on the new ski (engine.py): the
prescribed velocities of the new stroke's start replace the old ones, so T and the potential energy V
jump; those jumps are listed on their own line.  The residual of (E1) summed over the run measures the
quadrature error (Simpson's rule on the output samples).

Hand-over impulse: the new stance constraint (ski on snow) absorbs the difference of the leg's momentum
(bodies 2 + 3) across the hand-over, J = Σ m_i (v_i⁺ − v_i⁻).  Nothing is added to the glide: the momentum
along X is kept (engine.py), the rest is this impulse, reported here.  Over whole strokes the vertical
support of the leg then balances its weight less what the pushing leg and drag carry,

    ∫ F_z dt + Σ J_z = (m₂ + m₃) g T − ∫ (F_push,z + F_drag,z) dt   (momentum of bodies 2 + 3)      (E2)

with the touchdown at the first stroke taken from the run's last state (the cycle closed).
"""

from __future__ import annotations

import numba as nb
import numpy as np
from numpy.typing import NDArray
from scipy.integrate import simpson

from xcski.engines.simulation import dynamics as dyn
from xcski.engines.simulation import slots as cs
from xcski.engines.simulation.kinematics import g_bar

FloatArray = NDArray[np.float64]


@nb.njit(cache=True)
def _constraint_power_and_spin(
    model: int, q: FloatArray, u: FloatArray, lam: FloatArray, inertias: FloatArray, p: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Per sample: −λᵀ Cq q̇ (power of the constraint forces) and the rotational kinetic energy."""
    n = q.shape[0]
    power = np.empty(n)
    spin = np.zeros(n)
    z = np.zeros(cs.N_DRIVERS)
    for k in range(n):
        uk = u[k].copy()
        Cq = dyn.eval_constraints(model, q[k], uk, z, z, z, p)[1]
        power[k] = -(lam[k].copy() @ (Cq @ uk))
        for i in range(3):
            w = g_bar(q[k, 6 * i + 4], q[k, 6 * i + 5]) @ uk[6 * i + 3 : 6 * i + 6].copy()
            spin[k] += 0.5 * (w @ (inertias[i] @ w))
    return power, spin


def energies(
    model: int,
    q: FloatArray,
    u: FloatArray,
    masses: FloatArray,
    inertias: FloatArray,
    points: FloatArray,
    g: float,
) -> tuple[FloatArray, FloatArray]:
    """Kinetic (translation + rotation) and potential energy per sample."""
    _, spin = _constraint_power_and_spin(model, q, u, np.zeros((q.shape[0], cs.N_C)), inertias, points)
    V = u.reshape(-1, 3, 6)[:, :, :3]
    R = q.reshape(-1, 3, 6)[:, :, :3]
    kinetic = 0.5 * np.einsum("i,nij,nij->n", masses, V, V) + spin
    potential = g * np.einsum("i,ni->n", masses, R[:, :, 2])
    return kinetic, potential


def stroke_work(
    model: int,
    t: FloatArray,
    q: FloatArray,
    u: FloatArray,
    lam: FloatArray,
    applied: FloatArray,
    masses: FloatArray,
    inertias: FloatArray,
    points: FloatArray,
    g: float,
    half_rho_cda: float,
) -> dict[str, float]:
    """Work of each force over one stroke's samples (both ends included; Simpson) and ΔT of (E1)."""
    power_c, spin = _constraint_power_and_spin(model, q, u, lam, inertias, points)
    v1, v3 = u[:, 0:3], u[:, 12:15]
    drag = -half_rho_cda * np.linalg.norm(v3, axis=1)[:, None] * v3
    powers = {
        "push": np.sum((applied[:, 2] - drag) * v3, axis=1),
        "friction": np.sum(applied[:, 0] * v1, axis=1),
        "drag": np.sum(drag * v3, axis=1),
        "gravity": -g * (u[:, [2, 8, 14]] @ masses),
        "drivers": power_c,
    }
    out = {key: float(simpson(val, x=t)) for key, val in powers.items()}
    V = u[[0, -1]].reshape(-1, 3, 6)[:, :, :3]
    kinetic = 0.5 * np.einsum("i,nij,nij->n", masses, V, V) + spin[[0, -1]]
    out["kinetic_change"] = float(kinetic[1] - kinetic[0])
    return out
