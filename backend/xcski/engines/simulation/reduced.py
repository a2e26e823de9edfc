"""Reduced 1-DoF path for prescribed kinematics, what-if re-runs and parameter sweeps.

With every orientation, the track height and the leg law prescribed, each body moves as
``r_i(t) = s(t)·e + c·n + f_i(τ)`` (notes §0 point 1): ``e`` is the ski's gliding direction
(cos φ, sin φ, grade·cos φ), ``f_i`` depends only on the time laws.  Projecting eq. 2.29 on the admissible
direction E (Cq E = 0, so constraint forces do no work along it) gives exactly

    (Σ m_i)(e·e) s̈ = e·Σ F_i(t, s, ṡ) − Σ m_i e·f̈_i(τ)                                 (1)

(Eᵀ Qv = 0 because R sits at each CoM).  f_i, ḟ_i, f̈_i are computed once per distinct stroke by exact
kinematic solves (Newton on C = 0, then Cq q̇ = −Ct and Cq q̈ = Qd), so a what-if that changes μ, cd·A,
mass, slope or skating angle only re-integrates (1): mass scales all segments (de Leva fractions keep the
geometry), the slope tilts e (the ankle sits at the ski origin, so f_i does not change), and the skating
angle rotates every f_i about Z.  The ankle reaction then follows from Newton's law on bodies 2+3:
``F_ankle = Σ_{2,3} m_i r̈_i − F_ext(2,3) + (m₂+m₃) g ẑ``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

import numba as nb
import numpy as np
from numpy.typing import NDArray

from xcski.engines.simulation import dynamics as dyn
from xcski.engines.simulation import slots as cs
from xcski.engines.simulation.engine import (
    ModelSetup,
    StrokeSolution,
    _joint_map,
    _with_start,
    assemble,
    build_segments,
    consistent_position,
    point_vector,
    run,
    scalars,
)
from xcski.engines.simulation.laws import eval_law, eval_laws, law_values
from xcski.engines.simulation.parameters import WHAT_IF_KEYS
from xcski.engines.simulation.presets import resolve_params
from xcski.engines.simulation.result import SimulationResult, plausibility_warnings

FloatArray = NDArray[np.float64]


@nb.njit(cache=True)
def kinematics_grid(
    model: int, laws: FloatArray, p: FloatArray, taus: FloatArray, q_start: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Exact q, q̇, q̈ of the prescribed motion with s = ṡ = s̈ = 0 on a grid of τ.

    Per point: Newton on [C; e·R¹_xy] = 0, then Cq q̇ = −Ct and Cq q̈ = Qd (eq. 2.29's kinematic rows)
    with the same square matrix.  Newton starts from the Taylor step q + δq̇ + δ²q̈/2 of the previous
    point, so it usually needs one step, and the converged point's Cq and Ct are used as they are."""
    n = taus.size
    Q = np.empty((n, cs.N_Q))
    U = np.empty((n, cs.N_Q))
    A = np.empty((n, cs.N_Q))
    q = q_start.copy()
    zero_u = np.zeros(cs.N_Q)
    heading = eval_law(laws[cs.D_SKI_HEADING], 0.0)[0]
    J = np.zeros((cs.N_Q, cs.N_Q))
    J[cs.N_C, 0] = np.cos(heading)
    J[cs.N_C, 1] = np.sin(heading)
    res = np.zeros(cs.N_Q)
    rhs = np.zeros(cs.N_Q)
    for k in range(n):
        if k > 0:
            dt = taus[k] - taus[k - 1]
            q = Q[k - 1] + dt * U[k - 1] + 0.5 * dt * dt * A[k - 1]
        d, dd, ddd = dyn.drivers_at(laws, taus[k])
        for it in range(31):
            C, Cq, Ct, _ = dyn.eval_constraints(model, q, zero_u, d, dd, ddd, p)
            J[: cs.N_C] = Cq
            res[: cs.N_C] = C
            res[cs.N_C] = J[cs.N_C, 0] * q[0] + J[cs.N_C, 1] * q[1]
            if it == 30 or np.max(np.abs(res)) < 1e-14:
                break
            q = q - np.linalg.solve(J, res)
        rhs[: cs.N_C] = -Ct
        u = np.linalg.solve(J, rhs)
        _, _, _, Qd = dyn.eval_constraints(model, q, u, d, dd, ddd, p)
        rhs[: cs.N_C] = Qd
        a = np.linalg.solve(J, rhs)
        Q[k] = q
        U[k] = u
        A[k] = a
    return Q, U, A


@nb.njit(cache=True)
def _accel(
    v: float,
    j: int,
    e: FloatArray,
    ee: float,
    m_tot: float,
    mu_n: float,
    eps: float,
    k_drag: float,
    f_grav: float,
    efdd: FloatArray,
    fd1: FloatArray,
    fd3: FloatArray,
    push: FloatArray,
) -> float:
    f = f_grav + push[j, 0] * e[0] + push[j, 1] * e[1] + push[j, 2] * e[2]
    v1x, v1y, v1z = v * e[0] + fd1[j, 0], v * e[1] + fd1[j, 1], v * e[2] + fd1[j, 2]
    sp1 = np.sqrt(v1x * v1x + v1y * v1y + v1z * v1z)
    if sp1 > 0.0:
        f -= dyn.coulomb_friction(sp1, mu_n, eps) * (v1x * e[0] + v1y * e[1] + v1z * e[2]) / sp1  # eq. 2.23
    v3x, v3y, v3z = v * e[0] + fd3[j, 0], v * e[1] + fd3[j, 1], v * e[2] + fd3[j, 2]
    sp3 = np.sqrt(v3x * v3x + v3y * v3y + v3z * v3z)
    f -= k_drag * sp3 * (v3x * e[0] + v3y * e[1] + v3z * e[2])  # eq. 2.25
    return (f - efdd[j]) / (m_tot * ee)


@nb.njit(cache=True)
def integrate_reduced(
    s0: float,
    v0: float,
    h: float,
    e: FloatArray,
    m_tot: float,
    mu_n: float,
    eps: float,
    k_drag: float,
    f_grav: float,
    efdd: FloatArray,
    fd1: FloatArray,
    fd3: FloatArray,
    push: FloatArray,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Classical RK4 of eq. (1); inputs sampled every h/2; returns s, ṡ, s̈ at the full steps."""
    n = (efdd.size - 1) // 2
    s = np.empty(n + 1)
    v = np.empty(n + 1)
    a = np.empty(n + 1)
    s[0], v[0] = s0, v0
    ee = e[0] * e[0] + e[1] * e[1] + e[2] * e[2]
    for k in range(n):
        j = 2 * k
        k1v = _accel(v[k], j, e, ee, m_tot, mu_n, eps, k_drag, f_grav, efdd, fd1, fd3, push)
        k1s = v[k]
        k2v = _accel(
            v[k] + 0.5 * h * k1v, j + 1, e, ee, m_tot, mu_n, eps, k_drag, f_grav, efdd, fd1, fd3, push
        )
        k2s = v[k] + 0.5 * h * k1v
        k3v = _accel(
            v[k] + 0.5 * h * k2v, j + 1, e, ee, m_tot, mu_n, eps, k_drag, f_grav, efdd, fd1, fd3, push
        )
        k3s = v[k] + 0.5 * h * k2v
        k4v = _accel(v[k] + h * k3v, j + 2, e, ee, m_tot, mu_n, eps, k_drag, f_grav, efdd, fd1, fd3, push)
        k4s = v[k] + h * k3v
        s[k + 1] = s[k] + h / 6.0 * (k1s + 2 * k2s + 2 * k3s + k4s)
        v[k + 1] = v[k] + h / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v)
        a[k] = k1v
    a[n] = _accel(v[n], 2 * n, e, ee, m_tot, mu_n, eps, k_drag, f_grav, efdd, fd1, fd3, push)
    return s, v, a


@dataclass(frozen=True)
class StrokeGrid:
    taus: FloatArray  # half-step grid, 2N+1
    Q: FloatArray
    U: FloatArray
    A: FloatArray
    h: float
    out_every: int  # output sample every out_every full steps
    push_local: FloatArray  # pushing-leg force on the half-step grid, pushing-ski axes (2N+1, 3)


@dataclass(frozen=True)
class WhatIfContext:
    """Everything computed once for a base run; what-if re-runs only integrate eq. (1)."""

    setup: ModelSetup
    grids: tuple[StrokeGrid, ...]


def _push_table(push_laws: FloatArray, taus: FloatArray) -> FloatArray:
    """The pushing-leg force laws (3 rows, pushing-ski axes) on the grid τ → (τ.size, 3)."""
    return law_values(push_laws, taus)


def what_if_context(
    base: SimulationResult | ModelSetup | WhatIfContext, max_step: float = 1e-3
) -> WhatIfContext:
    """Prepare (once) the kinematic tables of every distinct stroke of ``base``.

    The tables depend only on the drivers' laws and the stroke's duration, not on the pushing-leg
    force, so strokes that differ only in their force share one kinematic solve (in a measured run
    every left stroke of one duration does); strokes equal in both share one StrokeGrid object, which
    steady.cycle_period reads as "the same stroke"."""
    if isinstance(base, WhatIfContext):
        return base
    setup = base if isinstance(base, ModelSetup) else base.extra.get("_setup")
    if not isinstance(setup, ModelSetup):
        raise ValueError(
            "what_if needs a SimulationResult from simulate(), its ModelSetup or a WhatIfContext"
        )
    tables: dict[bytes, StrokeGrid] = {}  # by kinematics
    cache: dict[bytes, StrokeGrid] = {}  # by kinematics and push force
    grids: list[StrokeGrid] = []
    for stroke in setup.strokes:
        st = _with_start(stroke, 0.0, 0.0, setup.params)
        kin = st.laws.tobytes() + np.float64(st.duration).tobytes()
        key = kin + st.push_laws.tobytes()
        if key not in cache:
            table = tables.get(kin)
            if table is None:
                n_out = max(2, int(round(st.duration * setup.params["output_rate"])))
                sub = max(1, int(np.ceil(st.duration / n_out / max_step)))
                n = n_out * sub
                h = st.duration / n
                taus = np.arange(2 * n + 1, dtype=np.float64) * (h / 2)
                d0 = eval_laws(st.laws, 0.0)[0][0]
                q0 = consistent_position(setup.model, d0, setup.points, 0.0)
                Q, U, A = kinematics_grid(setup.model, st.laws, setup.points, taus, q0)
                push = _push_table(st.push_laws, taus)
                table = tables[kin] = StrokeGrid(
                    taus=taus, Q=Q, U=U, A=A, h=h, out_every=sub, push_local=push
                )
                cache[key] = table
            else:
                cache[key] = replace(table, push_local=_push_table(st.push_laws, table.taus))
        grids.append(cache[key])
    return WhatIfContext(setup=setup, grids=tuple(grids))


def with_inputs(ctx: WhatIfContext, setup: ModelSetup) -> WhatIfContext:
    """Context for ``setup`` that keeps ``ctx``'s kinematic tables (same laws) but re-tabulates the
    pushing-leg force of ``setup`` (used when only the force input changes)."""
    if len(setup.strokes) != len(ctx.grids):
        raise ValueError("with_inputs: the set-up must have as many strokes as the context")
    grids = [
        replace(g, push_local=_push_table(st.push_laws, g.taus))
        for g, st in zip(ctx.grids, setup.strokes, strict=True)
    ]
    return WhatIfContext(setup=setup, grids=tuple(grids))


def _rot(phi: float) -> FloatArray:
    c, s = np.cos(phi), np.sin(phi)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class GlideStroke:
    """One stroke of eq. (1) for a parameter set: the glide direction and the tabulated drivers."""

    side: int
    rot: FloatArray  # rotation of the tables about Z for a changed skating angle
    heading: float
    e: FloatArray  # glide direction (cos φ, sin φ, grade·cos φ)
    n3: FloatArray  # across the ski, in the terrain plane
    fd: list[FloatArray]  # ḟ_i on the half-step grid
    fdd: list[FloatArray]
    efdd: FloatArray  # Σ m_i e·f̈_i
    push: FloatArray  # pushing-leg force, global axes, half-step grid
    push_heading: float
    h: float


def glide_inputs(
    ctx: WhatIfContext, params: Mapping[str, Any], masses: FloatArray, limit: int | None = None
) -> list[GlideStroke]:
    """The per-stroke inputs of eq. (1) for ``params`` (skating angle and slope may differ from the base);
    the first ``limit`` strokes only when given."""
    setup = ctx.setup
    phi_new = np.radians(params["skating_angle_deg"])
    dphi = phi_new - np.radians(setup.params["skating_angle_deg"])
    grade = np.tan(np.radians(params["slope_deg"])) if params["terrain"] == "slope" else 0.0
    out = []
    n = len(setup.strokes) if limit is None else limit
    for stroke, grid in zip(setup.strokes[:n], ctx.grids[:n], strict=True):
        side = stroke.side
        R = _rot(side * dphi)
        heading = side * phi_new
        e = np.array([np.cos(heading), np.sin(heading), grade * np.cos(heading)])
        n3 = np.array([np.sin(heading), -np.cos(heading), grade * np.sin(heading)])
        fd = [grid.U[:, 6 * i : 6 * i + 3] @ R.T for i in range(3)]
        fdd = [grid.A[:, 6 * i : 6 * i + 3] @ R.T for i in range(3)]
        efdd = sum(masses[i] * (fdd[i] @ e) for i in range(3))
        ph = stroke.push_heading - side * dphi
        out.append(
            GlideStroke(
                side=side,
                rot=R,
                heading=float(heading),
                e=e,
                n3=n3,
                fd=fd,
                fdd=fdd,
                efdd=np.asarray(efdd, dtype=float),
                push=grid.push_local @ _rot(ph).T,
                push_heading=float(ph),
                h=grid.h,
            )
        )
    return out


def _apply_changes(
    setup: ModelSetup, changes: Mapping[str, Any]
) -> tuple[dict[str, Any], FloatArray, FloatArray]:
    bad = sorted(set(changes) - set(WHAT_IF_KEYS))
    if bad:
        raise ValueError(
            f"what_if can change only {WHAT_IF_KEYS}; got {bad} (use simulate() for others: they change the "
            "prescribed kinematics or the inputs)"
        )
    params = dict(setup.params)
    # every change goes through the one parameter table (parameters.py): same ranges and refusals as simulate
    base_over = {k: v for k, v in params.items() if k not in ("model", "preset", "strokes")}
    base_over.update(changes)
    new = resolve_params(params["model"], params["preset"], params["strokes"], base_over)
    seg = build_segments(new)
    return new, seg.masses, scalars(new, seg)


def what_if(
    base: SimulationResult | ModelSetup | WhatIfContext, full_outputs: bool = True, **changes: Any
) -> SimulationResult:
    """Re-run ``base`` with changed μ, cd·A (``cd_a``), ``mass``, ``slope_deg`` or ``skating_angle_deg``.

    Uses the reduced 1-DoF equation with the base's prescribed kinematics and measured/reference inputs;
    pass a :class:`WhatIfContext` (``what_if_context(result)``) to reuse the kinematic tables across calls.
    With ``full_outputs`` the 18-coordinate state is rebuilt and λ, q̈ follow from eq. 2.29 at each sample.
    """
    ctx = what_if_context(base)
    setup = ctx.setup
    params, masses, scal = _apply_changes(setup, changes)
    dphi = np.radians(params["skating_angle_deg"]) - np.radians(setup.params["skating_angle_deg"])
    grade = np.tan(np.radians(params["slope_deg"])) if params["terrain"] == "slope" else 0.0
    m_tot = float(masses.sum())
    sols: list[StrokeSolution] = []
    light_forces: list[FloatArray] = []
    light_push: list[FloatArray] = []
    new_strokes = []
    prev_state: tuple[FloatArray, float] | None = None  # (body-3 XY, X momentum)
    z_base = 0.0
    for stroke, grid, gl in zip(setup.strokes, ctx.grids, glide_inputs(ctx, params, masses), strict=True):
        side, R, heading, e, n3, fd, fdd, efdd, push, ph = (
            gl.side,
            gl.rot,
            gl.heading,
            gl.e,
            gl.n3,
            gl.fd,
            gl.fdd,
            gl.efdd,
            gl.push,
            gl.push_heading,
        )
        z_start = z_base  # thesis z(t): each stroke's height law starts where the last one ended (eq. 2.13)
        f = [grid.Q[:, 6 * i : 6 * i + 3] @ R.T + np.array([0.0, 0.0, z_start]) for i in range(3)]
        if prev_state is None:
            s0, c0, v0 = 0.0, 0.0, float(params["v0"])
        else:
            xy3, px = prev_state
            M2 = np.array([[e[0], n3[0]], [e[1], n3[1]]])
            s0, c0 = np.linalg.solve(M2, xy3 - f[2][0, :2])
            px0 = float(sum(masses[i] * fd[i][0, 0] for i in range(3)))
            v0 = (px - px0) / (m_tot * e[0])
        s, v, a = integrate_reduced(
            float(s0),
            float(v0),
            grid.h,
            e,
            m_tot,
            scal[dyn.S_MU] * scal[dyn.S_NORMAL],
            scal[dyn.S_EPS],
            scal[dyn.S_HALF_RHO_CDA],
            -m_tot * params["g"] * e[2],
            efdd,
            fd[0],
            fd[2],
            push,
        )
        idx = np.arange(0, s.size, grid.out_every)
        gi = 2 * idx
        q = np.empty((idx.size, 18))
        u = np.empty((idx.size, 18))
        for i in range(3):
            q[:, 6 * i : 6 * i + 3] = s[idx, None] * e + c0 * n3 + f[i][gi]
            u[:, 6 * i : 6 * i + 3] = v[idx, None] * e + fd[i][gi]
            q[:, 6 * i + 3 : 6 * i + 6] = grid.Q[gi, 6 * i + 3 : 6 * i + 6]
            u[:, 6 * i + 3 : 6 * i + 6] = grid.U[gi, 6 * i + 3 : 6 * i + 6]
            q[:, 6 * i + 3] += side * dphi
        q[:, 5] = -np.arctan(np.cos(heading) * grade)  # ski lies in the terrain plane
        end = s.size - 1
        xy3 = (s[end] * e + c0 * n3 + f[2][2 * end])[:2]
        px = float(sum(masses[i] * (v[end] * e[0] + fd[i][2 * end, 0]) for i in range(3)))
        prev_state = (xy3, px)
        if params["terrain"] == "thesis":
            z_base += params["height_rise"]
        laws = _with_start(stroke, float(c0), z_start, params).laws
        laws[cs.D_SKI_HEADING, 0] = heading
        laws[cs.D_LEG_HEADING, 0] += side * dphi
        laws[cs.D_SKI_PITCH, 0] = -np.arctan(np.cos(heading) * grade)
        st = replace(stroke, laws=laws, push_heading=ph)
        new_strokes.append(st)
        sols.append(StrokeSolution(stroke=st, t=stroke.t0 + idx * grid.h, Y=np.hstack([q, u]), nfev=0))
        # ski-on-leg force from Newton's law on bodies 2+3 (exact for prescribed kinematics):
        # F = Σ_{2,3} m_i r̈_i − F_ext(2,3) + (m2 + m3) g ẑ, with F_ext(2,3) = drag + pushing-leg force
        v3 = v[idx, None] * e + fd[2][gi]
        drag = -scal[dyn.S_HALF_RHO_CDA] * np.linalg.norm(v3, axis=1)[:, None] * v3
        acc = [a[idx, None] * e + fdd[i][gi] for i in range(3)]
        ankle = masses[1] * acc[1] + masses[2] * acc[2] - drag - push[gi]
        ankle[:, 2] += (masses[1] + masses[2]) * params["g"]
        light_forces.append(ankle)
        light_push.append(push[gi])
    seg = build_segments(params)
    points, hip = point_vector(params, seg)
    new_setup = replace(
        setup,
        params=params,
        segments=seg,
        points=points,
        hip_on_thigh=hip,
        scal=scal,
        strokes=tuple(new_strokes),
    )
    if not full_outputs:
        return _light_result(new_setup, sols, light_forces, light_push)
    res = assemble(new_setup, sols, extra={"path": "reduced"})
    res.extra["_setup"] = new_setup
    return res


def _light_result(
    setup: ModelSetup, sols: list[StrokeSolution], ankle: list[FloatArray], push: list[FloatArray]
) -> SimulationResult:
    """States, speeds and the ski-on-leg force, without λ and q̈ (NaN): for sliders and sweeps."""
    t = np.concatenate([s.t[:-1] if j < len(sols) - 1 else s.t for j, s in enumerate(sols)])
    Y = np.concatenate([s.Y[:-1] if j < len(sols) - 1 else s.Y for j, s in enumerate(sols)])
    m = setup.segments.masses
    R = Y[:, :18].reshape(-1, 3, 6)[:, :, :3]
    V = Y[:, 18:].reshape(-1, 3, 6)[:, :, :3]
    com = np.einsum("i,nij->nj", m, R) / m.sum()
    vcom = np.einsum("i,nij->nj", m, V) / m.sum()
    n = t.size
    nan = np.full((n, 17), np.nan)
    k = np.concatenate(
        [np.full(s.t.size - (1 if j < len(sols) - 1 else 0), s.stroke.index) for j, s in enumerate(sols)]
    )
    side = np.concatenate(
        [np.full(s.t.size - (1 if j < len(sols) - 1 else 0), s.stroke.side) for j, s in enumerate(sols)]
    )
    ankle_force = np.concatenate([f[:-1] if j < len(ankle) - 1 else f for j, f in enumerate(ankle)])
    mean_speed = float(np.trapezoid(vcom[:, 0], t) / (t[-1] - t[0]))
    warnings = plausibility_warnings(
        mean_speed, ankle_force[:, 2], np.concatenate(push), float(m.sum()) * float(setup.params["g"])
    )
    return SimulationResult(
        t=t,
        q=Y[:, :18],
        qd=Y[:, 18:],
        qdd=np.full((n, 18), np.nan),
        lam=nan,
        masses=m.copy(),
        applied_forces=np.full((n, 3, 3), np.nan),
        gravity=np.array([0.0, 0.0, -setup.params["g"]]),
        ankle_force=ankle_force,
        com=com,
        com_speed=np.linalg.norm(vcom, axis=1),
        constraint_violation=np.zeros(n),
        velocity_violation=np.zeros(n),
        joint_points=np.full((n, 3, 3), np.nan),
        stroke_index=k.astype(np.int64),
        side=side.astype(np.int64),
        stroke_start=np.array([s.stroke.t0 for s in sols]),
        mean_speed=mean_speed,
        params=dict(setup.params),
        joints=_joint_map(setup.model),
        extra={"path": "reduced", "outputs": "light", "warnings": warnings},
    )


FLAT_MAX_SPEED = 12.0  # m/s: faster than elite skating on the flat (V2 race speeds 5–9 m/s, notes §7)


def plausibility_flags(res: SimulationResult, steady_speed: float | None) -> list[str]:
    """What puts a what-if result outside plausible skiing: the result's warnings, no forward steady
    state, and on near-flat ground (|grade| < 1°) a run or steady speed above FLAT_MAX_SPEED."""
    flags = list(res.extra.get("warnings", []))
    if steady_speed is None:
        flags.append(
            "no forward steady state (the push cannot hold a speed against friction, or nothing stops it)"
        )
    flat = res.params.get("terrain") != "slope" or abs(float(res.params.get("slope_deg", 0.0))) < 1.0
    fastest = max(res.mean_speed, steady_speed or 0.0)
    if flat and fastest > FLAT_MAX_SPEED:
        flags.append(f"speed {fastest:.1f} m/s is above {FLAT_MAX_SPEED:g} m/s on the flat")
    return flags


def changed_setup(base: SimulationResult | ModelSetup | WhatIfContext, **changes: Any) -> ModelSetup:
    """The base set-up with what-if ``changes`` applied and the same inputs (no re-calibration)."""
    setup = what_if_context(base).setup if not isinstance(base, ModelSetup) else base
    params, _, scal = _apply_changes(setup, changes)
    seg = build_segments(params)
    points, hip = point_vector(params, seg)
    dphi = np.radians(params["skating_angle_deg"]) - np.radians(setup.params["skating_angle_deg"])
    grade = np.tan(np.radians(params["slope_deg"])) if params["terrain"] == "slope" else 0.0
    strokes = []
    for st in setup.strokes:
        laws = st.laws.copy()
        heading = laws[cs.D_SKI_HEADING, 0] + st.side * dphi
        laws[cs.D_SKI_HEADING, 0] = heading
        laws[cs.D_LEG_HEADING, 0] += st.side * dphi
        laws[cs.D_SKI_PITCH, 0] = -np.arctan(np.cos(heading) * grade)
        strokes.append(replace(st, laws=laws, push_heading=st.push_heading - st.side * dphi))
    return replace(
        setup, params=params, segments=seg, points=points, hip_on_thigh=hip, scal=scal, strokes=tuple(strokes)
    )


def full_rerun(base: SimulationResult | ModelSetup | WhatIfContext, **changes: Any) -> SimulationResult:
    """The same what-if through the full 18-coordinate model (slower; the reference for what_if)."""
    return run(changed_setup(base, **changes))
