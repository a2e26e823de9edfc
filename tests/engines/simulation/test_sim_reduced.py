"""The 18-coordinate solution against an independently written 1-DoF reduction (notes §0 point 1).

With every orientation prescribed each body moves as r_i = s·e + f_i(t), and
m_tot·σ̈ = û·ΣF_ext − Σ m_i û·f̈_i(t) along the unit glide direction û (σ = arc length).  Here f_i comes
from forward kinematics written directly with sympy from the time laws (no constraint equations), and the
ODE is integrated with scipy at tight tolerances.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp
from xcski.engines.simulation import build_setup
from xcski.engines.simulation import constraints as cs
from xcski.engines.simulation import dynamics as dyn
from xcski.engines.simulation.engine import _with_start, run
from xcski.engines.simulation.laws import C2, C3, N_HARMONICS_MAX
from xcski.engines.simulation.pipeline import sweep
from xcski.engines.simulation.reduced import full_rerun, what_if, what_if_context

t = sp.Symbol("t", real=True)


def law_expr(row: np.ndarray) -> sp.Expr:
    ex = row[0] + row[1] * t + row[C2] * t**2 + row[C3] * t**3
    for k in range(N_HARMONICS_MAX):
        a, b = row[3 + k], row[3 + N_HARMONICS_MAX + k]
        if a or b:
            ex += a * sp.cos((k + 1) * row[2] * t) + b * sp.sin((k + 1) * row[2] * t)
    return ex


def rot(f: sp.Expr, th: sp.Expr, ps: sp.Expr) -> sp.Matrix:
    rz = sp.Matrix([[sp.cos(f), -sp.sin(f), 0], [sp.sin(f), sp.cos(f), 0], [0, 0, 1]])
    rx = sp.Matrix([[1, 0, 0], [0, sp.cos(th), -sp.sin(th)], [0, sp.sin(th), sp.cos(th)]])
    ry = sp.Matrix([[sp.cos(ps), 0, sp.sin(ps)], [0, 1, 0], [-sp.sin(ps), 0, sp.cos(ps)]])
    return rz * rx * ry


@pytest.mark.parametrize("model", [1, 2])
def test_full_model_equals_independent_reduced_ode(model: int) -> None:
    overrides = {"slope_deg": 3.0, "rtol": 1e-11, "atol": 1e-12, "mu": 0.05}
    setup = build_setup(model=model, preset="field", strokes=1, overrides=overrides)
    res = run(setup)
    st = _with_start(setup.strokes[0], 0.0, 0.0, setup.params)
    L = [law_expr(r) for r in st.laws]
    P = [law_expr(r) for r in st.push_laws]
    m = setup.segments.masses
    p = setup.points
    u_ankle_shank = sp.Matrix(p[3:6])
    u_knee_shank = sp.Matrix(p[6:9])
    u_knee_thigh = sp.Matrix(p[9:12])
    heading = float(st.laws[cs.D_SKI_HEADING, 0])
    grade = np.tan(np.radians(3.0))
    e = np.array([np.cos(heading), np.sin(heading), grade * np.cos(heading)])
    # forward kinematics of the prescribed motion at s = 0 (the ankle sits at the ski origin)
    A2 = rot(L[cs.D_LEG_HEADING], L[cs.D_LEG_ROLL], L[cs.D_LEG_PITCH])
    r1 = sp.Matrix([0, 0, 0])
    r2 = r1 - A2 * u_ankle_shank
    if model == 1:
        r3 = r1 + L[cs.D_LAST] * A2[:, 2]  # on the leg axis at the prescribed distance l(t) (eq. 2.21)
    else:
        A3 = rot(L[cs.D_LEG_HEADING], L[cs.D_LEG_ROLL], L[cs.D_LAST])
        r3 = r2 + A2 * u_knee_shank - A3 * u_knee_thigh
    f = [r1, r2, r3]
    fd = [ri.diff(t) for ri in f]
    fdd = [ri.diff(t, 2) for ri in f]
    num = sp.lambdify(t, [*fd, *fdd, *P], "numpy")
    mu_n = 0.05 * m.sum() * 9.81
    k_drag = setup.scal[dyn.S_HALF_RHO_CDA]
    ph = st.push_heading
    Rp = np.array([[np.cos(ph), -np.sin(ph), 0], [np.sin(ph), np.cos(ph), 0], [0, 0, 1]])
    en = np.linalg.norm(e)
    uhat = e / en

    def forces(tt: float, sdot: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[np.ndarray]]:
        vals = num(tt)
        fd_ = [np.array(v, dtype=float).ravel() for v in vals[:3]]
        fdd_ = [np.array(v, dtype=float).ravel() for v in vals[3:6]]
        push = Rp @ np.array([float(v) for v in vals[6:9]])
        v1 = sdot * e + fd_[0]
        v3 = sdot * e + fd_[2]
        fric = -mu_n * np.tanh(np.linalg.norm(v1) / 0.01) * v1 / np.linalg.norm(v1)
        drag = -k_drag * np.linalg.norm(v3) * v3
        return fric, drag, push, fdd_

    def rhs(tt: float, y: np.ndarray) -> list[float]:
        fric, drag, push, fdd_ = forces(tt, y[1] / en)
        total = fric + drag + push - m.sum() * 9.81 * np.array([0, 0, 1.0])
        acc = (uhat @ total - sum(m[i] * uhat @ fdd_[i] for i in range(3))) / m.sum()
        return [y[1], acc]

    v0 = setup.params["v0"] * en
    sol = solve_ivp(rhs, (0, res.t[-1]), [0.0, v0], t_eval=res.t, rtol=1e-12, atol=1e-13, method="DOP853")
    sigma = res.q[:, 0:3] @ uhat  # arc length of the ski along û
    np.testing.assert_allclose(sigma, sol.y[0], atol=1e-8)
    # ankle reaction = Σ_{2,3} m_i r̈_i − F_ext(2,3) + (m2 + m3) g ẑ
    ankle = np.empty((res.t.size, 3))
    for j, tt in enumerate(res.t):
        sddot = rhs(tt, sol.y[:, j])[1] / en
        _, drag, push, fdd_ = forces(tt, sol.y[1, j] / en)
        acc2 = sddot * e + fdd_[1]
        acc3 = sddot * e + fdd_[2]
        ankle[j] = m[1] * acc2 + m[2] * acc3 - (drag + push) + (m[1] + m[2]) * 9.81 * np.array([0, 0, 1.0])
    np.testing.assert_allclose(res.ankle_force, ankle, atol=1e-4)


@pytest.mark.parametrize("model", [1, 2])
def test_what_if_matches_full_model(model: int) -> None:
    base = build_setup(model=model, preset="field", strokes=4, overrides={"rtol": 1e-11, "atol": 1e-12})
    ctx = what_if_context(base)
    for changes in (
        {"mu": 0.05},
        {"cd_a": 0.6},
        {"mass": 68.0},
        {"slope_deg": 2.5},
        {"skating_angle_deg": 19.0},
    ):
        quick = what_if(ctx, **changes)
        full = full_rerun(base, **changes)
        assert quick.extra["path"] == "reduced" and full.extra["path"] == "full"
        np.testing.assert_allclose(quick.t, full.t, atol=1e-12)
        np.testing.assert_allclose(quick.com, full.com, atol=1e-8)
        np.testing.assert_allclose(quick.ankle_force, full.ankle_force, atol=1e-4)
        assert quick.mean_speed == pytest.approx(full.mean_speed, abs=1e-8)
        assert quick.params[next(iter(changes)) if "cd_a" not in changes else "frontal_area"] is not None


def test_what_if_directions_are_physical() -> None:
    ctx = what_if_context(build_setup(model=2, preset="field", strokes=6))
    base = what_if(ctx, full_outputs=False).mean_speed
    assert what_if(ctx, full_outputs=False, mu=0.06).mean_speed < base
    assert what_if(ctx, full_outputs=False, cd_a=0.6).mean_speed < base
    assert what_if(ctx, full_outputs=False, slope_deg=2.0).mean_speed < base
    assert what_if(ctx, full_outputs=False, slope_deg=-2.0).mean_speed > base
    with pytest.raises(ValueError, match="can change only"):
        what_if(ctx, rho=1.2)


def test_sweep_maps_over_an_executor() -> None:
    ctx = what_if_context(build_setup(model=1, preset="field", strokes=4))
    variants = [{"mu": mu} for mu in (0.02, 0.03, 0.04, 0.05)]
    serial = sweep(variants, base=ctx)
    with ThreadPoolExecutor(max_workers=2) as ex:
        parallel = sweep(variants, executor=ex, base=ctx)
    assert [r["changes"] for r in parallel] == variants
    np.testing.assert_allclose([r["mean_speed"] for r in parallel], [r["mean_speed"] for r in serial], rtol=0)
    speeds = [r["mean_speed"] for r in serial]
    assert all(a > b for a, b in zip(speeds, speeds[1:], strict=False))
    with pytest.raises(ValueError, match="unsupported keys"):
        sweep([{"alpha": 3.0}], base=ctx)


def test_speed_only_what_if_still_gives_the_leg_force() -> None:
    ctx = what_if_context(build_setup(model=2, preset="field", strokes=3))
    light = what_if(ctx, full_outputs=False, mu=0.05)
    full = what_if(ctx, mu=0.05)
    np.testing.assert_allclose(light.ankle_force, full.ankle_force, atol=1e-6)
    np.testing.assert_allclose(light.com_speed, full.com_speed, atol=1e-12)
    assert np.all(np.isnan(light.lam))
