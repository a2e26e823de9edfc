"""Symbolic constraint library (thesis Table 2.1, eqs. 2.3–2.21 and 3.3–3.6).

Each building block returns sympy expressions in the generalised coordinates of the bodies it joins.
Time enters only through *driver* symbols ``d_j`` (a time law's value); their first and second time
derivatives are supplied at run time by the laws themselves.  :mod:`codegen` differentiates the assembled
vector once, symbolically, and writes ``C``, ``Cq``, ``Ct`` and ``Qd`` as plain scalar code with common
subexpressions eliminated, so no finite difference ever enters the time loop.

Body layout of q (18): body i ∈ {ski, lower leg, upper leg} owns ``q[6i:6i+6] = [Rx, Ry, Rz, φ, θ, ψ]``
with R at the body's centre of mass.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from xcski.engines.simulation.slots import (  # noqa: F401  (re-exported for the generator and its tests)
    D_HEIGHT,
    D_LAST,
    D_LEG_HEADING,
    D_LEG_PITCH,
    D_LEG_ROLL,
    D_LINE_OFFSET,
    D_SKI_HEADING,
    D_SKI_PITCH,
    D_SKI_ROLL,
    N_BODIES,
    N_C,
    N_DRIVERS,
    N_PARAMS,
    N_Q,
    P_ANKLE_ON_SHANK,
    P_ANKLE_ON_SKI,
    P_GRADE,
    P_KNEE_ON_SHANK,
    P_KNEE_ON_THIGH,
)


def rotation_zxy(phi: sp.Expr, theta: sp.Expr, psi: sp.Expr) -> sp.Matrix:
    """A = Rz(φ) Rx(θ) Ry(ψ) (same convention as :func:`kinematics.rotation_zxy`)."""
    rz = sp.Matrix([[sp.cos(phi), -sp.sin(phi), 0], [sp.sin(phi), sp.cos(phi), 0], [0, 0, 1]])
    rx = sp.Matrix([[1, 0, 0], [0, sp.cos(theta), -sp.sin(theta)], [0, sp.sin(theta), sp.cos(theta)]])
    ry = sp.Matrix([[sp.cos(psi), 0, sp.sin(psi)], [0, 1, 0], [-sp.sin(psi), 0, sp.cos(psi)]])
    return rz * rx * ry


@dataclass(frozen=True)
class SymBody:
    """Symbols of one body: position R (3), Euler angles (φ, θ, ψ) and rotation matrix A."""

    R: sp.Matrix
    angles: tuple[sp.Symbol, sp.Symbol, sp.Symbol]
    A: sp.Matrix

    def point(self, u_bar: sp.Matrix) -> sp.Matrix:
        """Global position of the body-fixed point ū: R + A ū."""
        return self.R + self.A * u_bar

    def axis(self, k: int) -> sp.Matrix:
        """Global direction of body axis k (k-th column of A)."""
        return self.A[:, k]


def make_bodies(q: list[sp.Symbol]) -> list[SymBody]:
    bodies = []
    for i in range(N_BODIES):
        qi = q[6 * i : 6 * i + 6]
        bodies.append(SymBody(sp.Matrix(qi[:3]), (qi[3], qi[4], qi[5]), rotation_zxy(qi[3], qi[4], qi[5])))
    return bodies


# --- building blocks ---------------------------------------------------------------------------------------


def fixed_angle(body: SymBody, k: int, value: sp.Expr) -> list[sp.Expr]:
    """Coordinate/angle driver angle_k − value: eqs. 2.3–2.5 (constant), 2.15–2.19 and 3.3–3.6 (laws)."""
    return [body.angles[k] - value]


def no_lateral_slip(body: SymBody, offset: sp.Expr) -> list[sp.Expr]:
    """Eq. 2.6 with the heading φ (our naming) and a per-stroke line offset: Rx sinφ − Ry cosφ − c = 0."""
    phi = body.angles[0]
    return [body.R[0] * sp.sin(phi) - body.R[1] * sp.cos(phi) - offset]


def spherical(b1: SymBody, u1: sp.Matrix, b2: SymBody, u2: sp.Matrix) -> list[sp.Expr]:
    """Eq. 2.7: R¹ + A¹ū¹ − R² − A²ū² = 0 (force on body 2 from body 1 is +λ)."""
    return list(b1.point(u1) - b2.point(u2))


def prismatic(b2: SymBody, u2: sp.Matrix, b3: SymBody, u3: sp.Matrix) -> list[sp.Expr]:
    """Eqs. 2.8–2.12 along body 2's z axis: no relative rotation (3) and no perpendicular offset (2)."""
    r_al = b3.point(u3) - b2.point(u2)
    x2, y2 = b2.axis(0), b2.axis(1)
    x3, z3 = b3.axis(0), b3.axis(2)
    return [(x2.T * z3)[0], (y2.T * z3)[0], (y2.T * x3)[0], (x2.T * r_al)[0], (y2.T * r_al)[0]]


def revolute(b2: SymBody, u2: sp.Matrix, b3: SymBody, u3: sp.Matrix, hinge: int = 1) -> list[sp.Expr]:
    """Revolute joint: points coincide (3) and the hinge axes (body axis ``hinge``) stay parallel (2)."""
    h2 = b2.axis(hinge)
    others = [k for k in range(3) if k != hinge]
    return list(b2.point(u2) - b3.point(u3)) + [(h2.T * b3.axis(k))[0] for k in others]


def height_law(body: SymBody, value: sp.Expr, grade: sp.Expr) -> list[sp.Expr]:
    """Eq. 2.14 generalised: Rz − z(t) − grade·Rx.

    grade = 0 is the thesis's prescribed height z(t); grade = tan γ with a constant z is terrain as height
    over distance along the track (X), z(s) — the default, because a prescribed z(t) does no work on the
    glide coordinate (notes §0 point 3).
    """
    return [body.R[2] - value - grade * body.R[0]]


def distance_driver(b1: SymBody, b3: SymBody, value: sp.Expr) -> list[sp.Expr]:
    """Eq. 2.21: ‖R³ − R¹‖ − l(t)."""
    r = b3.R - b1.R
    return [sp.sqrt((r.T * r)[0]) - value]


@dataclass(frozen=True)
class SymbolicModel:
    """Assembled constraint vector with its symbols and the joint → row map."""

    name: str
    q: list[sp.Symbol]
    d: list[sp.Symbol]
    p: list[sp.Symbol]
    C: list[sp.Expr]
    joints: dict[str, tuple[int, int]]


def _assemble(name: str, knee: str) -> SymbolicModel:
    q = list(sp.symbols(f"q0:{N_Q}", real=True))
    d = list(sp.symbols(f"d0:{N_DRIVERS}", real=True))
    p = list(sp.symbols(f"p0:{N_PARAMS}", real=True))
    ski, shank, thigh = make_bodies(q)

    def vec(k: int) -> sp.Matrix:
        return sp.Matrix(p[k : k + 3])

    blocks: list[tuple[str, list[sp.Expr]]] = [
        (
            "ski_angles",
            fixed_angle(ski, 0, d[D_SKI_HEADING])
            + fixed_angle(ski, 1, d[D_SKI_ROLL])
            + fixed_angle(ski, 2, d[D_SKI_PITCH]),
        ),
        ("no_slip", no_lateral_slip(ski, d[D_LINE_OFFSET])),
        ("ankle", spherical(ski, vec(P_ANKLE_ON_SKI), shank, vec(P_ANKLE_ON_SHANK))),
    ]
    if knee == "prismatic":
        blocks.append(("knee", prismatic(shank, vec(P_KNEE_ON_SHANK), thigh, vec(P_KNEE_ON_THIGH))))
    else:
        blocks.append(("knee", revolute(shank, vec(P_KNEE_ON_SHANK), thigh, vec(P_KNEE_ON_THIGH))))
    blocks.append(("height", height_law(ski, d[D_HEIGHT], p[P_GRADE])))
    blocks.append(
        (
            "leg_angles",
            fixed_angle(shank, 0, d[D_LEG_HEADING])
            + fixed_angle(shank, 1, d[D_LEG_ROLL])
            + fixed_angle(shank, 2, d[D_LEG_PITCH]),
        )
    )
    if knee == "prismatic":
        blocks.append(("extension", distance_driver(ski, thigh, d[D_LAST])))
    else:
        # eq. 3.6: the thigh's angle about the knee hinge (its y axis, see docs) follows the fitted law
        blocks.append(("knee_angle", fixed_angle(thigh, 2, d[D_LAST])))
    C: list[sp.Expr] = []
    joints: dict[str, tuple[int, int]] = {}
    for jname, rows in blocks:
        joints[jname] = (len(C), len(C) + len(rows))
        C.extend(rows)
    return SymbolicModel(name=name, q=q, d=d, p=p, C=C, joints=joints)


def model1_symbolic() -> SymbolicModel:
    """Model 1 (thesis ch. 2, Table 2.1): prismatic knee, leg-extension driver C17."""
    return _assemble("model1", "prismatic")


def model2_symbolic() -> SymbolicModel:
    """Model 2 (thesis ch. 3): revolute knee, knee-angle driver C17 (eq. 3.6)."""
    return _assemble("model2", "revolute")
