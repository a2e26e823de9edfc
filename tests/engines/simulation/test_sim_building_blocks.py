"""Building blocks against finite differences and a symbolic Lagrangian (issue 4, verification)."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp
from xcski.engines.simulation import codegen
from xcski.engines.simulation import constraints as cs
from xcski.engines.simulation import dynamics as dyn
from xcski.engines.simulation.kinematics import (
    euler_zxy_from_matrix,
    g_bar,
    g_bar_dot,
    rotation_zxy,
    rotation_zxy_many,
)
from xcski.engines.simulation.laws import eval_law, eval_laws, law_fit

RNG = np.random.default_rng(42)


def _skew_inv(w: np.ndarray) -> np.ndarray:
    return np.array([w[2, 1], w[0, 2], w[1, 0]])


def test_rotation_is_rz_rx_ry_and_inverts() -> None:
    from scipy.spatial.transform import Rotation

    for _ in range(20):
        ang = RNG.uniform(-1.2, 1.2, 3)
        # intrinsic z-x'-y'' (scipy upper-case = intrinsic)
        ref = Rotation.from_euler("ZXY", ang).as_matrix()
        np.testing.assert_allclose(rotation_zxy(*ang), ref, atol=1e-14)
        np.testing.assert_allclose(euler_zxy_from_matrix(ref), ang, atol=1e-12)
    np.testing.assert_allclose(rotation_zxy_many(np.array([[0.3, 0.2, 0.1]]))[0], rotation_zxy(0.3, 0.2, 0.1))


def test_g_bar_against_finite_differences_of_a() -> None:
    # ω̃̄ = Aᵀ Ȧ along a smooth angle path; Ḡ̇ against differences of Ḡ
    h = 1e-6
    for _ in range(10):
        a0 = RNG.uniform(-1.0, 1.0, 3)
        rate = RNG.uniform(-2.0, 2.0, 3)
        A = rotation_zxy(*a0)
        Ad = (rotation_zxy(*(a0 + h * rate)) - rotation_zxy(*(a0 - h * rate))) / (2 * h)
        w_bar = _skew_inv(A.T @ Ad)
        np.testing.assert_allclose(g_bar(a0[1], a0[2]) @ rate, w_bar, atol=1e-8)
        Gd = (g_bar(*(a0[1:] + h * rate[1:])) - g_bar(*(a0[1:] - h * rate[1:]))) / (2 * h)
        np.testing.assert_allclose(g_bar_dot(a0[1], a0[2], rate[1], rate[2]), Gd, atol=1e-8)
        assert np.linalg.det(g_bar(a0[1], a0[2])) == pytest.approx(np.cos(a0[1]), abs=1e-12)


def test_mass_matrix_and_qv_against_symbolic_lagrangian() -> None:
    # T = ½ m Ṙ·Ṙ + ½ ω̄ᵀ Ī ω̄ with ω̄ from Aᵀ Ȧ (no use of Ḡ); M = ∂²T/∂q̇², Qv = ∂T/∂q − (∂²T/∂q̇∂q) q̇
    q = sp.symbols("x y z f t p", real=True)
    u = sp.symbols("ux uy uz uf ut up", real=True)
    m = sp.Rational(7, 2)
    Ib = sp.Matrix([[0.3, 0.02, -0.01], [0.02, 0.25, 0.03], [-0.01, 0.03, 0.05]])
    A = cs.rotation_zxy(q[3], q[4], q[5])
    Adot = sum((A.diff(q[k]) * u[k] for k in range(3, 6)), sp.zeros(3, 3))
    W = A.T * Adot
    w = sp.Matrix([W[2, 1], W[0, 2], W[1, 0]])
    T = sp.Rational(1, 2) * m * (u[0] ** 2 + u[1] ** 2 + u[2] ** 2) + (sp.Rational(1, 2) * w.T * Ib * w)[0]
    qv, uv = sp.Matrix(q), sp.Matrix(u)
    M_sym = sp.hessian(T, u)
    Qv_sym = sp.Matrix([T]).jacobian(qv).T - sp.Matrix([T]).jacobian(uv).jacobian(qv) * uv
    f = sp.lambdify([q, u], [M_sym, Qv_sym], "numpy")
    Inert = np.array(Ib.tolist(), dtype=float)
    for _ in range(5):
        qn = RNG.uniform(-1, 1, 6)
        un = RNG.uniform(-3, 3, 6)
        M_ref, Qv_ref = f(qn, un)
        Q = np.zeros(18)
        U = np.zeros(18)
        Q[12:18], U[12:18] = qn, un
        M, Qv = dyn.mass_matrix_qv(
            Q, U, np.array([1.0, 1.0, float(m)]), np.stack([np.eye(3), np.eye(3), Inert])
        )
        np.testing.assert_allclose(M[12:, 12:], np.array(M_ref, dtype=float), atol=1e-12)
        np.testing.assert_allclose(Qv[12:], np.array(Qv_ref, dtype=float).ravel(), atol=1e-11)


def _laws_for(model: int) -> np.ndarray:
    from xcski.engines.simulation import build_setup
    from xcski.engines.simulation.engine import _with_start

    setup = build_setup(model=model, preset="field", strokes=1, overrides={"slope_deg": 4.0})
    return _with_start(setup.strokes[0], 0.3, 0.1, setup.params).laws, setup.points


@pytest.mark.parametrize("model", [1, 2])
def test_cq_ct_qd_against_finite_differences(model: int) -> None:
    laws, p = _laws_for(model)
    h = 1e-6
    for _ in range(4):
        q = RNG.uniform(-0.5, 0.5, 18)
        u = RNG.uniform(-2, 2, 18)
        t = float(RNG.uniform(0.0, 0.5))
        d, dd, ddd = (x[0] for x in eval_laws(laws, t))
        C, Cq, Ct, Qd = dyn.eval_constraints(model, q, u, d, dd, ddd, p)
        z = np.zeros(9)
        # Cq against central differences of C
        fd = np.empty((17, 18))
        for j in range(18):
            e = np.zeros(18)
            e[j] = h
            fd[:, j] = (
                dyn.eval_constraints(model, q + e, u, d, z, z, p)[0]
                - dyn.eval_constraints(model, q - e, u, d, z, z, p)[0]
            ) / (2 * h)
        np.testing.assert_allclose(Cq, fd, atol=1e-8)
        # Ct against the time difference of C at fixed q
        dp, _, _ = (x[0] for x in eval_laws(laws, t + h))
        dm, _, _ = (x[0] for x in eval_laws(laws, t - h))
        ct_fd = (
            dyn.eval_constraints(model, q, u, dp, z, z, p)[0]
            - dyn.eval_constraints(model, q, u, dm, z, z, p)[0]
        )
        np.testing.assert_allclose(Ct, ct_fd / (2 * h), atol=1e-7)

        # Qd = −d/dt(Cq q̇ + Ct) along q(t) = q + u t with q̈ = 0
        def cdot(tt: float, q: np.ndarray = q, u: np.ndarray = u, t: float = t) -> np.ndarray:
            dv, ddv, dddv = (x[0] for x in eval_laws(laws, tt))
            _, Cq_, Ct_, _ = dyn.eval_constraints(model, q + u * (tt - t), u, dv, ddv, dddv, p)
            return Cq_ @ u + Ct_

        np.testing.assert_allclose(Qd, -(cdot(t + h) - cdot(t - h)) / (2 * h), atol=2e-6, rtol=1e-6)


def test_generated_kernels_are_current() -> None:
    for model in (cs.model1_symbolic(), cs.model2_symbolic()):
        assert codegen.target_path(model.name).read_text() == codegen.generate_source(model)


def test_law_derivatives_against_finite_differences() -> None:
    tau = np.linspace(0.0, 0.55, 551)
    y = np.sin(3 * tau) + 0.2 * tau**2 + 0.05 * np.cos(17 * tau)
    row, n = law_fit(tau, y, 0.55, max_harmonics=8, r2_target=0.99999)
    assert 1 <= n <= 8
    v, dv, ddv = eval_laws(row, tau)
    h = 1e-5
    vp, dvp, _ = eval_laws(row, tau + h)
    vm, dvm, _ = eval_laws(row, tau - h)
    np.testing.assert_allclose(dv[:, 0], (vp - vm)[:, 0] / (2 * h), atol=1e-6)
    np.testing.assert_allclose(ddv[:, 0], (dvp - dvm)[:, 0] / (2 * h), atol=1e-5)
    for k in (0, 100, 550):
        assert eval_law(row, tau[k]) == pytest.approx((v[k, 0], dv[k, 0], ddv[k, 0]), rel=1e-12, abs=1e-12)
    assert np.max(np.abs(v[:, 0] - y)) < 0.01


def test_rank_17_along_trajectories(model1_30, model2_30) -> None:  # noqa: ANN001
    z = np.zeros(9)
    for res in (model1_30, model2_30):
        model = int(res.params["model"])
        from xcski.engines.simulation.engine import build_segments, point_vector

        p, _ = point_vector(res.params, build_segments(res.params))
        for k in range(0, res.t.size, 97):
            Cq = dyn.eval_constraints(model, res.q[k], res.qd[k], z, z, z, p)[1]
            sv = np.linalg.svd(Cq, compute_uv=False)
            assert np.sum(sv > 1e-9 * sv[0]) == 17
            # Ḡ regular: |θ| well away from 90°
            assert np.all(np.abs(res.q[k, [4, 10, 16]]) < np.radians(80))
