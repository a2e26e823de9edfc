"""Model-level verification of issue 4: closed form, constraints, symmetry, energy, invariances."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import cumulative_simpson
from xcski.engines.simulation import SimulationResult, build_setup, simulate
from xcski.engines.simulation import constraints as cs
from xcski.engines.simulation import dynamics as dyn
from xcski.engines.simulation.engine import build_segments, point_vector, run
from xcski.engines.simulation.kinematics import g_bar
from xcski.engines.simulation.laws import LAW_WIDTH, eval_laws, law_constant


def _frozen(setup, push: bool = False):  # noqa: ANN001, ANN202
    """Same set-up with every driver frozen at its τ = 0 value (and, unless push, no leg force)."""
    strokes = []
    for st in setup.strokes:
        laws = st.laws.copy()
        for slot in (cs.D_LEG_ROLL, cs.D_LEG_PITCH, cs.D_LAST):
            laws[slot] = law_constant(float(eval_laws(st.laws[slot], 0.0)[0][0, 0]))
        strokes.append(replace(st, laws=laws, push_laws=st.push_laws if push else np.zeros((3, LAW_WIDTH))))
    return replace(setup, strokes=tuple(strokes))


@pytest.mark.parametrize("model", [1, 2])
def test_rigid_skier_on_incline_matches_closed_form(model: int) -> None:
    # frozen legs: the skier is one rigid body on a 5° incline with Coulomb friction (|N| fixed, eq. 2.23)
    # and quadratic drag (2.25).  Along the slope m v̇ = −(m g sinβ + μN) − k v², so
    # v(t) = √(a/b) tan(atan(v0 √(b/a)) − √(ab) t), a = g sinβ + μN/m, b = k/m.
    setup = _frozen(
        build_setup(
            model=model,
            preset="field",
            strokes=1,
            overrides={
                "slope_deg": 5.0,
                "mu": 0.04,
                "stroke_time": 1.0,
                "v0": 5.0,
                "rtol": 1e-11,
                "atol": 1e-12,
            },
        )
    )
    res = run(setup)
    m = res.masses.sum()
    phi = np.radians(res.params["skating_angle_deg"])
    e = np.array([np.cos(phi), np.sin(phi), np.tan(np.radians(5.0)) * np.cos(phi)])
    sin_beta = e[2] / np.linalg.norm(e)
    mu_n = 0.04 * m * 9.81
    k = setup.scal[dyn.S_HALF_RHO_CDA]
    a, b = 9.81 * sin_beta + mu_n / m, k / m
    v0 = 5.0 * np.linalg.norm(e)  # ṡ = v0 is the horizontal glide rate
    t = res.t
    v_exact = np.sqrt(a / b) * np.tan(np.arctan(v0 * np.sqrt(b / a)) - np.sqrt(a * b) * t)
    np.testing.assert_allclose(np.linalg.norm(res.qd[:, 0:3], axis=1), v_exact, rtol=1e-6)
    np.testing.assert_allclose(res.com_speed, v_exact, rtol=1e-6)


@pytest.mark.parametrize("fixture", ["model1_30", "model2_30"])
def test_constraints_hold_over_30_strokes(fixture: str, request: pytest.FixtureRequest) -> None:
    res: SimulationResult = request.getfixturevalue(fixture)
    assert res.stroke_start.size == 30
    assert res.t[-1] == pytest.approx(30 * res.params["stroke_time"])
    assert np.max(res.constraint_violation) < 1e-6
    assert np.max(res.velocity_violation) < 1e-5
    assert np.all(np.isfinite(res.lam))


@pytest.mark.parametrize("fixture", ["model1_30", "model2_30"])
def test_left_and_right_strokes_mirror(fixture: str, request: pytest.FixtureRequest) -> None:
    res: SimulationResult = request.getfixturevalue(fixture)
    left, right = res.stroke(10), res.stroke(11)
    assert res.side[left][0] == 1 and res.side[right][0] == -1
    fl, fr = res.ankle_force[left], res.ankle_force[right]
    n = min(len(fl), len(fr))
    scale = np.max(np.abs(fl))
    np.testing.assert_allclose(fr[:n, 0], fl[:n, 0], atol=1e-6 * scale)
    np.testing.assert_allclose(fr[:n, 1], -fl[:n, 1], atol=1e-6 * scale)
    np.testing.assert_allclose(fr[:n, 2], fl[:n, 2], atol=1e-6 * scale)
    # headings ±skating angle, leg roll mirrored
    np.testing.assert_allclose(res.q[right][:n, 3], -res.q[left][:n, 3], atol=1e-9)
    np.testing.assert_allclose(res.q[right][:n, 10], -res.q[left][:n, 10], atol=1e-7)


@pytest.mark.parametrize("model", [1, 2])
def test_work_energy_balance(model: int) -> None:
    # friction and drag off: E(t) − E(0) = ∫ (F_leg·Ṙ³ − λᵀ Cq q̇) dt (driving constraints do work)
    res = simulate(
        model=model,
        preset="field",
        strokes=2,
        overrides={
            "mu": 0.0,
            "cd": 1e-12,
            "output_rate": 4000.0,
            "rtol": 1e-11,
            "atol": 1e-12,
            "slope_deg": 2.0,
        },
    )
    seg = build_segments(res.params)
    p, _ = point_vector(res.params, seg)
    z = np.zeros(9)
    for k in range(2):
        m = res.stroke(k)
        q, u, lam, t = res.q[m], res.qd[m], res.lam[m], res.t[m]
        kin = np.zeros(t.size)
        pot = np.zeros(t.size)
        for i in range(3):
            v = u[:, 6 * i : 6 * i + 3]
            kin += 0.5 * seg.masses[i] * np.sum(v * v, axis=1)
            pot += seg.masses[i] * 9.81 * q[:, 6 * i + 2]
            for j in range(t.size):
                w = g_bar(q[j, 6 * i + 4], q[j, 6 * i + 5]) @ u[j, 6 * i + 3 : 6 * i + 6]
                kin[j] += 0.5 * w @ seg.inertias[i] @ w
        power = np.sum(res.applied_forces[m][:, 2] * u[:, 12:15], axis=1)
        for j in range(t.size):
            Cq = dyn.eval_constraints(model, q[j], u[j], z, z, z, p)[1]
            power[j] -= lam[j] @ (Cq @ u[j])
        work = cumulative_simpson(power, x=t, initial=0.0)
        energy = kin + pot
        assert np.max(np.abs(energy - energy[0] - work)) < 1e-6 * np.max(kin)


@pytest.mark.parametrize("model", [1, 2])
def test_inertia_scaling_leaves_com_and_ankle_force(model: int) -> None:
    base = simulate(model=model, preset="field", strokes=3, overrides={"rtol": 1e-10, "atol": 1e-12})
    big = simulate(
        model=model,
        preset="field",
        strokes=3,
        overrides={"rtol": 1e-10, "atol": 1e-12, "inertia_scale": 10.0},
    )
    np.testing.assert_allclose(big.com, base.com, atol=1e-8)
    np.testing.assert_allclose(big.com_speed, base.com_speed, atol=1e-8)
    np.testing.assert_allclose(big.ankle_force, base.ankle_force, atol=1e-4)
    # …while the driving-constraint multipliers (joint torques) do change
    r0, r1 = base.joints["leg_angles"]
    assert np.max(np.abs(big.lam[:, r0:r1] - base.lam[:, r0:r1])) > 1.0


def test_force_harmonics_n_vs_n_plus_2() -> None:
    a = simulate(model=2, preset="field", strokes=2, overrides={"force_harmonics": 6})
    b = simulate(model=2, preset="field", strokes=2, overrides={"force_harmonics": 8})
    peak = np.max(np.linalg.norm(a.ankle_force, axis=1))
    assert np.max(np.abs(a.ankle_force - b.ankle_force)) < 0.02 * peak
    assert abs(a.mean_speed - b.mean_speed) < 0.01 * a.mean_speed


@pytest.mark.parametrize("model", [1, 2])
def test_converges_as_tolerances_tighten(model: int) -> None:
    ref = simulate(model=model, preset="field", strokes=2, overrides={"rtol": 1e-12, "atol": 1e-13})
    errs = []
    for rtol in (1e-5, 1e-7, 1e-9):
        r = simulate(model=model, preset="field", strokes=2, overrides={"rtol": rtol, "atol": rtol * 1e-2})
        errs.append(np.max(np.abs(r.com - ref.com)))
    assert errs[0] > errs[1] > errs[2] or errs[2] < 1e-10
    assert errs[2] < 1e-7


@pytest.mark.parametrize("model", [1, 2])
def test_baumgarte_values_do_not_change_the_solution(model: int) -> None:
    runs = [
        simulate(
            model=model,
            preset="field",
            strokes=2,
            overrides={"alpha": ab, "beta": ab, "rtol": 1e-10, "atol": 1e-12},
        )
        for ab in (0.0, 5.0, 20.0)
    ]
    for r in runs[1:]:
        np.testing.assert_allclose(r.com, runs[0].com, atol=1e-8)
        np.testing.assert_allclose(r.ankle_force, runs[0].ankle_force, atol=1e-3)


def test_baumgarte_damps_an_inconsistent_start() -> None:
    # raise body 3 by 1 cm off the constraint manifold: with α = β the error obeys C̈ + 2αĊ + α²C = 0
    setup = build_setup(
        model=2, preset="field", strokes=1, overrides={"alpha": 10.0, "beta": 10.0, "stroke_time": 0.5}
    )
    from xcski.engines.simulation.engine import integrate_stroke, start_state

    st, q0, u0 = start_state(setup, setup.strokes[0], None, 0.0)
    q0 = q0.copy()
    q0[14] += 0.01
    sol = integrate_stroke(setup, st, q0, u0)
    seg = setup.segments
    scal = setup.scal.copy()
    _, _, _, cn, _ = dyn.outputs(
        2, sol.t, sol.Y, seg.masses, seg.inertias, st.laws, st.push_laws, setup.points, scal
    )
    # critically damped: C(t) = C0 (1 + αt) e^{−αt}
    expected = 0.01 * (1 + 10 * sol.t) * np.exp(-10 * sol.t)
    np.testing.assert_allclose(cn[::10], expected[::10], rtol=0.02, atol=1e-6)


def test_height_over_distance_slows_the_skier_but_thesis_z_of_t_does_not() -> None:
    # thesis preset: z(t) rises 0.14 m per stroke (eq. 2.13) yet costs no glide speed (notes §0 point 3)
    flat = simulate(model=1, preset="thesis", strokes=6, overrides={"height_rise": 0.0})
    rising = simulate(model=1, preset="thesis", strokes=6)
    assert rising.com[-1, 2] - flat.com[-1, 2] == pytest.approx(6 * 0.14, abs=1e-6)
    assert abs(rising.mean_speed - flat.mean_speed) < 0.01
    # the same climb as terrain z(s): 0.14 m per stroke over the distance travelled per stroke
    base = simulate(model=1, preset="field", strokes=6)
    run_per_stroke = base.mean_speed * base.params["stroke_time"]
    slope = float(np.degrees(np.arctan(0.14 / run_per_stroke)))
    hill = simulate(model=1, preset="field", strokes=6, overrides={"slope_deg": slope})
    assert base.mean_speed - hill.mean_speed > 0.3
    # the lost kinetic energy is of the order of the potential energy gained (m g Δz)
    assert hill.com[-1, 2] > 0.5 * 6 * 0.14


def test_thesis_presets_are_the_tables() -> None:
    r1 = build_setup(model=1, preset="thesis", strokes=30).params
    assert (r1["mass"], r1["height"], r1["mu"], r1["cd"], r1["rho"]) == (80.0, 1.83, 0.15, 0.5, 1.316)
    assert (r1["skating_angle_deg"], r1["stroke_time"], r1["thigh_length"], r1["shank_length"]) == (
        14.3,
        0.59,
        0.4288,
        0.4489,
    )
    assert r1["ski_mass"] * r1["g"] == pytest.approx(12.0)
    r2 = build_setup(model=2, preset="thesis", strokes=1).params
    assert (r2["cd"], r2["skating_angle_deg"], r2["stroke_time"]) == (1.0, 16.5, 0.55)
    f = build_setup(model=1, preset="field", strokes=1).params
    assert f["mu"] == 0.03 and f["cd"] * f["frontal_area"] == pytest.approx(0.27)


def test_bad_input_is_a_clear_error() -> None:
    with pytest.raises(ValueError, match="model must be 1 or 2"):
        simulate(model=3)
    with pytest.raises(ValueError, match="preset"):
        simulate(preset="olympic")
    with pytest.raises(ValueError, match="strokes"):
        simulate(strokes=0)
    with pytest.raises(ValueError, match="unknown override 'mue'"):
        simulate(overrides={"mue": 0.1})
    with pytest.raises(ValueError, match="'mu' must be a non-negative"):
        simulate(overrides={"mu": -0.1})
    with pytest.raises(ValueError, match="height"):
        simulate(overrides={"height": 183.0})


def test_progress_is_reported_per_stroke() -> None:
    seen: list[tuple[float, str]] = []
    simulate(model=2, preset="field", strokes=3, progress=lambda f, s: seen.append((f, s)))
    assert [f for f, _ in seen] == pytest.approx([0.0, 1 / 3, 2 / 3, 1.0])
    assert seen[-1][1] == "stroke 3/3"


@pytest.mark.parametrize("model", [1, 2])
def test_compiled_dopri5_matches_scipy(model: int) -> None:
    # the compiled Dormand–Prince integrator (dense output at the 200 Hz samples) against scipy's DOP853
    ov = {"rtol": 1e-10, "atol": 1e-12}
    ours = simulate(model=model, preset="field", strokes=2, overrides={**ov, "method": "DOPRI5"})
    ref = simulate(model=model, preset="field", strokes=2, overrides={**ov, "method": "DOP853"})
    np.testing.assert_allclose(ours.q, ref.q, atol=1e-8)
    np.testing.assert_allclose(ours.ankle_force, ref.ankle_force, atol=1e-4)
    loose = simulate(model=model, preset="field", strokes=2, overrides={"rtol": 1e-6, "atol": 1e-8})
    assert 1e-9 < np.max(np.abs(loose.com - ref.com)) < 1e-3


@pytest.mark.parametrize("model", [1, 2])
def test_reference_stroke_is_steady_at_the_start_speed(model: int) -> None:
    # the synthetic push is calibrated so that a left + right stroke pair returns to the start speed
    res = simulate(model=model, preset="field", strokes=5)
    starts = [np.linalg.norm(res.qd[np.flatnonzero(res.stroke_index == k)[0], 0:3]) for k in range(5)]
    np.testing.assert_allclose(starts[2::2], starts[0], rtol=1e-6)
    assert res.extra["reference_lateral_scale"] != 1.0
