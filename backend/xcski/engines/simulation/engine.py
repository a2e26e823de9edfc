"""Stroke-by-stroke integration of the 18-coordinate models and assembly of the result.

Each stroke is its own initial-value problem: the laws restart (thesis §2.4) and the modelled leg is the
other leg, mirrored (skating angle ±).  The hand-over between strokes (decided in docs/simulation.md):
the new ski is placed so that the upper-body point (body 3's CoM) keeps its horizontal position, the
new no-slip line offset c_k (eq. 2.6) follows from it, and the glide speed is chosen so that the
whole model's momentum along the travel direction X is conserved.  Initial conditions are made exactly
consistent (positions by Newton on C = 0, velocities by solving Cq q̇ = −Ct), so Baumgarte only has to
absorb integration drift.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import solve_ivp

from xcski.engines.simulation import _gen_model1, _gen_model2
from xcski.engines.simulation import dynamics as dyn
from xcski.engines.simulation import slots as cs
from xcski.engines.simulation.anthropometry import SegmentSet, frontal_area, segment_set
from xcski.engines.simulation.energy import energies, stroke_work
from xcski.engines.simulation.integrator import dopri5
from xcski.engines.simulation.kinematics import g_bar, rotation_zxy_many
from xcski.engines.simulation.laws import (
    LAW_WIDTH,
    eval_laws,
    law_constant,
    law_fit,
    law_linear,
    law_values,
    scale_law,
)
from xcski.engines.simulation.result import SimulationResult, plausibility_warnings
from xcski.engines.simulation.yeadon_inertia import yeadon_segment_set

FloatArray = NDArray[np.float64]
Progress = Callable[[float, str], None]


class SimulationError(ValueError):
    """Raised when a run cannot be set up or integrated (bad parameters, inconsistent kinematics)."""


def _joint_map(model: int) -> dict[str, tuple[int, int]]:
    return dict((_gen_model1 if model == 1 else _gen_model2).JOINTS)


@dataclass(frozen=True)
class Stroke:
    """Inputs of one stroke (time laws of the drivers and of the pushing-leg force)."""

    index: int
    side: int  # +1: left ski glides (heading +φ), −1: right ski (mirror)
    t0: float
    duration: float
    laws: FloatArray  # (9, LAW_WIDTH); line offset and height start are filled in at run time
    push_laws: FloatArray  # (3, LAW_WIDTH) in the pushing ski's axes
    push_heading: float


@dataclass(frozen=True)
class ModelSetup:
    """Everything a run needs; reused as the context of what-if re-runs."""

    model: int
    params: dict[str, Any]
    segments: SegmentSet
    points: FloatArray  # constraint parameter vector p (13)
    hip_on_thigh: FloatArray
    scal: FloatArray
    strokes: tuple[Stroke, ...]
    measured_force: FloatArray | None = None  # per output sample, aligned after the run
    measured_points: FloatArray | None = None
    measured_t: FloatArray | None = None
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def total_mass(self) -> float:
        return float(np.sum(self.segments.masses))


# --- set-up ------------------------------------------------------------------------------------------------


def build_segments(params: dict[str, Any]) -> SegmentSet:
    if params.get("yeadon_measurements") is not None:
        # Yeadon (1990) from the full measurement set; segment lengths come from the measurements
        seg = yeadon_segment_set(
            params["yeadon_measurements"], params["mass"], params["ski_mass"], params["ski_length"]
        )
    else:
        seg = segment_set(
            params["height"],
            params["mass"],
            params["sex"],
            params["ski_mass"],
            params["ski_length"],
            params["shank_length"],
            params["thigh_length"],
        )
    if params["inertia_scale"] != 1.0:
        seg = seg.scaled_inertia(float(params["inertia_scale"]))
    return seg


def point_vector(params: dict[str, Any], seg: SegmentSet) -> tuple[FloatArray, FloatArray]:
    p = np.zeros(cs.N_PARAMS)
    # ankle at the ski's origin ("lying directly on the ski", §2.4); joints on the segments' z axes
    p[cs.P_ANKLE_ON_SHANK : cs.P_ANKLE_ON_SHANK + 3] = [0.0, 0.0, -seg.shank_com_from_ankle]
    p[cs.P_KNEE_ON_SHANK : cs.P_KNEE_ON_SHANK + 3] = [0.0, 0.0, seg.shank_length - seg.shank_com_from_ankle]
    p[cs.P_KNEE_ON_THIGH : cs.P_KNEE_ON_THIGH + 3] = [0.0, 0.0, -seg.thigh_com_from_knee]
    if params["terrain"] == "slope":
        p[cs.P_GRADE] = np.tan(np.radians(params["slope_deg"]))
    hip = np.array([0.0, 0.0, seg.thigh_length - seg.thigh_com_from_knee])
    return p, hip


def scalars(params: dict[str, Any], seg: SegmentSet) -> FloatArray:
    s = np.zeros(dyn.N_SCALARS)
    g = float(params["g"])
    s[dyn.S_G] = g
    s[dyn.S_MU] = params["mu"]
    s[dyn.S_NORMAL] = (
        params["normal_force"] if params["normal_force"] is not None else float(np.sum(seg.masses)) * g
    )
    s[dyn.S_EPS] = params["friction_eps"]
    area = params["frontal_area"] if params["frontal_area"] is not None else frontal_area(params["height"])
    s[dyn.S_HALF_RHO_CDA] = 0.5 * params["rho"] * params["cd"] * area
    s[dyn.S_ALPHA] = params["alpha"]
    s[dyn.S_BETA] = params["beta"]
    return s


@dataclass(frozen=True)
class StrokeSignals:
    """Per-stroke input samples (left-leg convention; mirrored for right strokes by the set-up)."""

    tau: FloatArray
    push_force: FloatArray  # n×3, pushing ski axes
    shank_roll: FloatArray | None = None
    shank_pitch: FloatArray | None = None
    thigh_pitch: FloatArray | None = None


def build_strokes(
    params: dict[str, Any], signals: list[StrokeSignals], durations: list[float], sides: list[int]
) -> tuple[tuple[Stroke, ...], dict[str, Any]]:
    model = params["model"]
    phi = np.radians(params["skating_angle_deg"])
    t0 = 0.0
    out: list[Stroke] = []
    harmonics: list[list[int]] = []
    cache: dict[tuple[int, str, float], tuple[FloatArray, int]] = {}

    def fit(
        sig: StrokeSignals, name: str, y: FloatArray, T: float, r2: float, nh: int | None
    ) -> tuple[FloatArray, int]:
        # strokes that share one input signal object (the reference stroke) are fitted once; `signals`
        # keeps every sig alive, so id() is unique for the duration of this call
        key = (id(sig), name, T)
        if key not in cache:
            cache[key] = law_fit(
                sig.tau, y, T, max_harmonics=params["max_harmonics"], r2_target=r2, n_harmonics=nh
            )
        return cache[key]

    for k, (sig, T, side) in enumerate(zip(signals, durations, sides, strict=True)):
        laws = np.zeros((cs.N_DRIVERS, LAW_WIDTH))
        heading = side * phi
        laws[cs.D_SKI_HEADING] = law_constant(heading)
        laws[cs.D_SKI_ROLL] = law_constant(0.0)
        # on a grade the ski lies in the terrain plane: nose-up pitch along its heading (Ry: +ψ = nose down)
        grade = np.tan(np.radians(params["slope_deg"])) if params["terrain"] == "slope" else 0.0
        laws[cs.D_SKI_PITCH] = law_constant(-np.arctan(np.cos(heading) * grade))
        laws[cs.D_LEG_HEADING] = law_constant(heading + side * np.radians(params["leg_yaw_deg"]))
        used: list[int] = []
        if model == 1:
            r0, r1 = np.radians(params["roll_range_deg"])
            p0, p1 = np.radians(params["pitch_range_deg"])
            l0, l1 = params["extension_range"]
            laws[cs.D_LEG_ROLL] = law_linear(side * r0, side * r1, T)  # eq. 2.15
            laws[cs.D_LEG_PITCH] = law_linear(p0, p1, T)  # eq. 2.16
            laws[cs.D_LAST] = law_linear(l0, l1, T)  # eq. 2.20
        else:
            if sig.shank_roll is None or sig.shank_pitch is None or sig.thigh_pitch is None:
                raise SimulationError(f"model 2 needs leg angles for stroke {k}")
            for slot, name, y, sign in (
                (cs.D_LEG_ROLL, "roll", sig.shank_roll, side),
                (cs.D_LEG_PITCH, "pitch", sig.shank_pitch, 1.0),
                (cs.D_LAST, "thigh", sig.thigh_pitch, 1.0),
            ):
                row, n = fit(sig, name, y, T, params["angle_r2"], params["angle_harmonics"])
                laws[slot] = scale_law(
                    row, sign
                )  # eqs. 3.3–3.6 (the fit is linear, so mirroring commutes with it)
                used.append(n)
        push = np.zeros((3, LAW_WIDTH))
        for a, sign in enumerate((1.0, side, 1.0)):
            row, n = fit(
                sig, f"push{a}", sig.push_force[:, a], T, params["force_r2"], params["force_harmonics"]
            )
            push[a] = scale_law(row, sign)
            used.append(n)
        harmonics.append(used)
        out.append(
            Stroke(index=k, side=side, t0=t0, duration=T, laws=laws, push_laws=push, push_heading=-heading)
        )
        t0 += T
    return tuple(out), {"harmonics": harmonics}


# --- consistent initial conditions -------------------------------------------------------------------------


def _line_dirs(heading: float) -> tuple[FloatArray, FloatArray]:
    e = np.array([np.cos(heading), np.sin(heading)])
    n = np.array([np.sin(heading), -np.cos(heading)])
    return e, n


def _guess(model: int, d: FloatArray, p: FloatArray, s: float) -> FloatArray:
    q = np.zeros(cs.N_Q)
    heading = d[cs.D_SKI_HEADING]
    e, n = _line_dirs(heading)
    xy = s * e + d[cs.D_LINE_OFFSET] * n
    q[0:2] = xy
    q[2] = d[cs.D_HEIGHT] + p[cs.P_GRADE] * xy[0]
    q[3:6] = d[cs.D_SKI_HEADING : cs.D_SKI_PITCH + 1]
    A = rotation_zxy_many(np.array([d[cs.D_LEG_HEADING], d[cs.D_LEG_ROLL], d[cs.D_LEG_PITCH]]))
    q[9:12] = [d[cs.D_LEG_HEADING], d[cs.D_LEG_ROLL], d[cs.D_LEG_PITCH]]
    ankle = q[0:3] + rotation_zxy_many(q[3:6]) @ p[cs.P_ANKLE_ON_SKI : cs.P_ANKLE_ON_SKI + 3]
    q[6:9] = ankle - A @ p[cs.P_ANKLE_ON_SHANK : cs.P_ANKLE_ON_SHANK + 3]
    if model == 1:
        q[15:18] = q[9:12]
        q[12:15] = q[0:3] + d[cs.D_LAST] * A[:, 2]
    else:
        q[15:18] = [q[9], q[10], d[cs.D_LAST]]
        A3 = rotation_zxy_many(q[15:18])
        knee = q[6:9] + A @ p[cs.P_KNEE_ON_SHANK : cs.P_KNEE_ON_SHANK + 3]
        q[12:15] = knee - A3 @ p[cs.P_KNEE_ON_THIGH : cs.P_KNEE_ON_THIGH + 3]
    return q


def consistent_position(model: int, d: FloatArray, p: FloatArray, s: float) -> FloatArray:
    """q with C(q) = 0 and glide coordinate e·R¹_xy = s (Newton on the square system [C; s-row])."""
    q = _guess(model, d, p, s)
    e, _ = _line_dirs(d[cs.D_SKI_HEADING])
    z = np.zeros(cs.N_DRIVERS)
    zu = np.zeros(cs.N_Q)
    for _ in range(30):
        C, Cq, _, _ = dyn.eval_constraints(model, q, zu, d, z, z, p)
        res = np.append(C, e @ q[0:2] - s)
        if np.max(np.abs(res)) < 1e-13:
            return q
        J = np.vstack([Cq, np.concatenate([e, np.zeros(cs.N_Q - 2)])])
        q = q - np.linalg.solve(J, res)
    C, _, _, _ = dyn.eval_constraints(model, q, zu, d, z, z, p)
    if np.max(np.abs(C)) > 1e-10:
        raise SimulationError(f"could not assemble the initial configuration (|C| = {np.max(np.abs(C)):.2e})")
    return q


def velocity_basis(
    model: int, q: FloatArray, d: FloatArray, dd: FloatArray, p: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """q̇ = V0 + ṡ V1 with Cq q̇ + Ct = 0 and e·Ṙ¹_xy = ṡ."""
    z = np.zeros(cs.N_DRIVERS)
    _, Cq, Ct, _ = dyn.eval_constraints(model, q, np.zeros(cs.N_Q), d, dd, z, p)
    e, _ = _line_dirs(d[cs.D_SKI_HEADING])
    J = np.vstack([Cq, np.concatenate([e, np.zeros(cs.N_Q - 2)])])
    rhs = np.stack([np.append(-Ct, 0.0), np.append(np.zeros(cs.N_C), 1.0)], axis=1)
    sol = np.linalg.solve(J, rhs)
    return sol[:, 0], sol[:, 1]


def _with_start(stroke: Stroke, offset: float, z0: float, params: dict[str, Any]) -> Stroke:
    laws = stroke.laws.copy()
    laws[cs.D_LINE_OFFSET] = law_constant(offset)
    if params["terrain"] == "thesis":
        laws[cs.D_HEIGHT] = law_linear(z0, z0 + params["height_rise"], stroke.duration)  # eq. 2.13
    else:
        laws[cs.D_HEIGHT] = law_constant(0.0)
    return replace(stroke, laws=laws)


def start_state(
    setup: ModelSetup, stroke: Stroke, prev: tuple[FloatArray, FloatArray] | None, z_prev: float
) -> tuple[Stroke, FloatArray, FloatArray]:
    """Fill the stroke's line offset/height laws and return (stroke, q0, q̇0)."""
    model, p, m = setup.model, setup.points, setup.segments.masses
    st = _with_start(stroke, 0.0, z_prev, setup.params)
    d, dd, _ = eval_laws(st.laws, 0.0)
    d, dd = d[0], dd[0]
    q = consistent_position(model, d, p, 0.0)
    if prev is None:
        V0, V1 = velocity_basis(model, q, d, dd, p)
        return st, q, V0 + setup.params["v0"] * V1
    q_prev, u_prev = prev
    # keep body 3's horizontal position: translate the whole configuration in the XY plane
    shift = q_prev[12:14] - q[12:14]
    e, n = _line_dirs(d[cs.D_SKI_HEADING])
    offset = float((q[0:2] + shift) @ n)
    st = _with_start(stroke, offset, z_prev, setup.params)
    d, dd, _ = eval_laws(st.laws, 0.0)
    d, dd = d[0], dd[0]
    q = consistent_position(model, d, p, float((q[0:2] + shift) @ e))
    V0, V1 = velocity_basis(model, q, d, dd, p)
    # conserve the model's momentum along X across the hand-over
    px_prev = float(np.sum(m * u_prev[[0, 6, 12]]))
    px0 = float(np.sum(m * V0[[0, 6, 12]]))
    px1 = float(np.sum(m * V1[[0, 6, 12]]))
    return st, q, V0 + (px_prev - px0) / px1 * V1


# --- run ---------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class StrokeSolution:
    stroke: Stroke
    t: FloatArray
    Y: FloatArray
    nfev: int


def integrate_stroke(setup: ModelSetup, stroke: Stroke, q0: FloatArray, u0: FloatArray) -> StrokeSolution:
    pr = setup.params
    scal = setup.scal.copy()
    scal[dyn.S_T0] = stroke.t0
    scal[dyn.S_PUSH_HEADING] = stroke.push_heading
    seg = setup.segments
    model = setup.model
    t_end = stroke.t0 + stroke.duration
    n_out = max(2, int(round(stroke.duration * pr["output_rate"])))
    t_eval = stroke.t0 + np.arange(n_out + 1, dtype=np.float64) * (stroke.duration / n_out)
    t_eval[-1] = t_end

    y0 = np.concatenate([q0, u0])
    if pr["method"] == "DOPRI5":
        Y, nfev, status = dopri5(
            model,
            stroke.t0,
            t_end,
            y0,
            t_eval,
            pr["rtol"],
            pr["atol"],
            pr["max_step"],
            seg.masses,
            seg.inertias,
            stroke.laws,
            stroke.push_laws,
            setup.points,
            scal,
        )
        if status != 0:
            raise SimulationError(f"integration failed in stroke {stroke.index} (step size underflow or NaN)")
        return StrokeSolution(stroke=stroke, t=t_eval, Y=Y, nfev=int(nfev))

    def fun(t: float, y: FloatArray) -> FloatArray:
        return dyn.rhs(
            model, t, y, seg.masses, seg.inertias, stroke.laws, stroke.push_laws, setup.points, scal
        )

    sol = solve_ivp(
        fun,
        (stroke.t0, t_end),
        y0,
        method=pr["method"],
        t_eval=t_eval,
        rtol=pr["rtol"],
        atol=pr["atol"],
        max_step=pr["max_step"],
    )
    if not sol.success:
        raise SimulationError(f"integration failed in stroke {stroke.index}: {sol.message}")
    return StrokeSolution(stroke=stroke, t=sol.t, Y=sol.y.T.copy(), nfev=int(sol.nfev))


def run(setup: ModelSetup, progress: Progress | None = None) -> SimulationResult:
    """Integrate all strokes of ``setup`` and assemble the result."""
    sols: list[StrokeSolution] = []
    prev: tuple[FloatArray, FloatArray] | None = None
    z_prev = 0.0
    n = len(setup.strokes)
    for k, stroke in enumerate(setup.strokes):
        st, q0, u0 = start_state(setup, stroke, prev, z_prev)
        sol = integrate_stroke(setup, st, q0, u0)
        sols.append(sol)
        prev = (sol.Y[-1, :18], sol.Y[-1, 18:])
        z_prev = float(eval_laws(st.laws[cs.D_HEIGHT], st.duration)[0][0, 0])
        if progress is not None:
            progress((k + 1) / n, f"stroke {k + 1}/{n}")
    res = assemble(setup, sols, extra={"path": "full"})
    res.extra["_setup"] = setup  # lets what_if() reuse the set-up; not part of summary()/to_arrays()
    return res


def assemble(
    setup: ModelSetup, sols: list[StrokeSolution], extra: dict[str, Any] | None = None
) -> SimulationResult:
    seg = setup.segments
    parts: dict[str, list[FloatArray]] = {
        k: [] for k in ("t", "Y", "qdd", "lam", "F", "cn", "cdn", "k", "side", "push")
    }
    nfev = 0
    g = float(setup.params["g"])
    k_drag = float(setup.scal[dyn.S_HALF_RHO_CDA])
    work: dict[str, float] = {}
    dT_strokes = 0.0
    for j, sol in enumerate(sols):
        n_keep = sol.t.size if j == len(sols) - 1 else sol.t.size - 1
        scal = setup.scal.copy()
        scal[dyn.S_T0] = sol.stroke.t0
        scal[dyn.S_PUSH_HEADING] = sol.stroke.push_heading
        qdd, lam, F, cn, cdn = dyn.outputs(
            setup.model,
            sol.t,
            sol.Y,
            seg.masses,
            seg.inertias,
            sol.stroke.laws,
            sol.stroke.push_laws,
            setup.points,
            scal,
        )
        if not np.all(np.isnan(lam)):
            # energy budget (energy.py, eq. E1) over the whole stroke, its end sample included
            w = stroke_work(
                setup.model,
                sol.t,
                sol.Y[:, :18],
                sol.Y[:, 18:],
                lam,
                F,
                seg.masses,
                seg.inertias,
                setup.points,
                g,
                k_drag,
            )
            dT_strokes += w.pop("kinetic_change")
            for name, val in w.items():
                work[name] = work.get(name, 0.0) + val
        t, Y = sol.t[:n_keep], sol.Y[:n_keep]
        qdd, lam, F, cn, cdn = qdd[:n_keep], lam[:n_keep], F[:n_keep], cn[:n_keep], cdn[:n_keep]
        for key, part in (("t", t), ("Y", Y), ("qdd", qdd), ("lam", lam), ("F", F), ("cn", cn), ("cdn", cdn)):
            parts[key].append(part)
        tau = t - sol.stroke.t0
        local = law_values(sol.stroke.push_laws, tau)
        c, s_ = np.cos(sol.stroke.push_heading), np.sin(sol.stroke.push_heading)
        parts["push"].append(local @ np.array([[c, -s_, 0.0], [s_, c, 0.0], [0.0, 0.0, 1.0]]).T)
        parts["k"].append(np.full(t.size, sol.stroke.index))
        parts["side"].append(np.full(t.size, sol.stroke.side))
        nfev += sol.nfev
    t = np.concatenate(parts["t"])
    Y = np.concatenate(parts["Y"])
    q, qd = Y[:, :18], Y[:, 18:]
    m = seg.masses
    R = q[:, :18].reshape(-1, 3, 6)[:, :, :3]
    V = qd.reshape(-1, 3, 6)[:, :, :3]
    com = np.einsum("i,nij->nj", m, R) / m.sum()
    vcom = np.einsum("i,nij->nj", m, V) / m.sum()
    lam = np.concatenate(parts["lam"])
    joints = _joint_map(setup.model)
    a0, a1 = joints["ankle"]
    # force of the ski on the leg: the ankle joint's +λ (eq. 2.7 sign), and in model 1 also the reaction
    # of the leg-extension constraint C17 = ‖R³ − R¹‖ − l(t) on body 3, which acts between ski and hip
    # (−∂C17/∂R³ λ17), so that the sum is what a binding force plate under the foot would carry
    ankle_force = lam[:, a0:a1].copy()
    if setup.model == 1:
        r = q[:, 12:15] - q[:, 0:3]
        e0, _ = joints["extension"]
        ankle_force -= r / np.linalg.norm(r, axis=1)[:, None] * lam[:, e0 : e0 + 1]
    A2 = rotation_zxy_many(q[:, 9:12])
    A3 = rotation_zxy_many(q[:, 15:18])
    p = setup.points
    ankle = q[:, 6:9] + A2 @ p[cs.P_ANKLE_ON_SHANK : cs.P_ANKLE_ON_SHANK + 3]
    knee = q[:, 6:9] + A2 @ p[cs.P_KNEE_ON_SHANK : cs.P_KNEE_ON_SHANK + 3]
    hip = q[:, 12:15] + A3 @ setup.hip_on_thigh
    duration = float(t[-1] - t[0])
    # travel speed: time average of the CoM velocity along X (the hand-over re-places ski and lower leg,
    # so CoM positions jump between strokes while its velocity is integrated continuously)
    mean_speed = float(np.trapezoid(vcom[:, 0], t) / duration) if duration > 0 else float("nan")
    measured_force = measured_points = None
    if setup.measured_force is not None and setup.measured_t is not None:
        measured_force = np.stack(
            [np.interp(t, setup.measured_t, setup.measured_force[:, i]) for i in range(3)], 1
        )
    if setup.measured_points is not None and setup.measured_t is not None:
        mp = setup.measured_points
        measured_points = np.stack(
            [np.stack([np.interp(t, setup.measured_t, mp[:, j, i]) for i in range(3)], 1) for j in range(3)],
            1,
        )
    ex = dict(setup.info)
    ex["nfev"] = nfev
    ex.update(extra or {})
    ex.update(_handover_balance(setup, sols, t, ankle_force, np.concatenate(parts["F"]), work, dT_strokes))
    ex["warnings"] = plausibility_warnings(
        mean_speed, ankle_force[:, 2], np.concatenate(parts["push"]), float(m.sum()) * setup.params["g"]
    )
    return SimulationResult(
        t=t,
        q=q,
        qd=qd,
        qdd=np.concatenate(parts["qdd"]),
        lam=lam,
        masses=m.copy(),
        applied_forces=np.concatenate(parts["F"]),
        gravity=np.array([0.0, 0.0, -setup.params["g"]]),
        ankle_force=ankle_force,
        com=com,
        com_speed=np.linalg.norm(vcom, axis=1),
        constraint_violation=np.concatenate(parts["cn"]),
        velocity_violation=np.concatenate(parts["cdn"]),
        joint_points=np.stack([ankle, knee, hip], axis=1),
        stroke_index=np.concatenate(parts["k"]).astype(np.int64),
        side=np.concatenate(parts["side"]).astype(np.int64),
        stroke_start=np.array([s.stroke.t0 for s in sols]),
        mean_speed=mean_speed,
        params=dict(setup.params),
        joints=joints,
        measured_force=measured_force,
        measured_points=measured_points,
        extra=ex,
    )


def _handover_balance(
    setup: ModelSetup,
    sols: list[StrokeSolution],
    t: FloatArray,
    ankle_force: FloatArray,
    applied: FloatArray,
    work: dict[str, float],
    dT_strokes: float,
) -> dict[str, Any]:
    """Hand-over impulses, the vertical support balance (eq. E2) and the energy budget (eq. E1)."""
    m, g = setup.segments.masses, float(setup.params["g"])
    # hand-over k: from the end of stroke k − 1 to the start of stroke k; the first stroke's touchdown
    # comes from the run's last state (the cycle closed), so that the balance covers whole strokes
    pairs = [(sols[k - 1].Y[-1], sols[k].Y[0]) for k in range(1, len(sols))]
    pairs.insert(0, (sols[-1].Y[-1], sols[0].Y[0]))
    impulses = []
    for y_minus, y_plus in pairs:
        dv = (y_plus[18:] - y_minus[18:]).reshape(3, 6)[:, :3]
        impulses.append(m[1] * dv[1] + m[2] * dv[2])  # leg = bodies 2 + 3
    J = np.array(impulses)
    duration = float(t[-1] - t[0])
    out: dict[str, Any] = {
        "handover_impulse": [[float(x) for x in row] for row in J],  # N·s, leg, per stroke start
    }
    if duration > 0 and np.all(np.isfinite(applied)):
        weight = float((m[1] + m[2]) * g)
        carried = float(np.trapezoid(applied[:, 2, 2] + applied[:, 1, 2], t))  # push + drag on the leg
        support = float(np.trapezoid(ankle_force[:, 2], t))
        out["support_balance"] = {
            "mean_vertical_support": float((support + J[:, 2].sum()) / duration),
            "mean_vertical_support_without_handovers": support / duration,
            "supported_weight": (weight * duration - carried) / duration,
            "leg_weight": weight,
            "body_weight": float(m.sum()) * g,
        }
    if work:
        kin = np.empty(len(pairs[1:]) * 2)
        pot = np.empty_like(kin)
        if pairs[1:]:
            states = np.array([y for pair in pairs[1:] for y in pair])
            kin, pot = energies(
                setup.model, states[:, :18], states[:, 18:], m, setup.segments.inertias, setup.points, g
            )
        first, last = sols[0].Y[0], sols[-1].Y[-1]
        ends = np.array([first, last])
        k_ends, p_ends = energies(
            setup.model, ends[:, :18], ends[:, 18:], m, setup.segments.inertias, setup.points, g
        )
        push = work.get("push", 0.0)
        residual = dT_strokes - sum(work.values())
        out["energy_budget"] = {
            "work": dict(work),
            "handover_kinetic": float(np.sum(kin[1::2] - kin[0::2])),
            "handover_potential": float(np.sum(pot[1::2] - pot[0::2])),
            "kinetic_change": float(k_ends[1] - k_ends[0]),
            "potential_change": float(p_ends[1] - p_ends[0]),
            "residual": float(residual),
            "relative_residual": float(residual / push) if push else None,
        }
    return out


def joint_reactions(result: SimulationResult, joint: str) -> dict[str, FloatArray]:
    """Reaction of ``joint`` on each body it touches: generalised force −Cqᵀλ split per body (Shabana).

    Returns per body index ``"force_<i>"`` (global, n×3), ``"moment_<i>"`` (global, about the CoM, n×3),
    ``"force_body_<i>"`` and ``"moment_body_<i>"`` (in body axes).  The moment follows from the
    rotational generalised force Q_θ = Ḡᵀ M̄, so M̄ = Ḡ⁻ᵀ Q_θ.  Drivers enter C additively, so Cq needs
    no time law.
    """
    if joint not in result.joints:
        raise ValueError(f"unknown joint {joint!r}; joints: {sorted(result.joints)}")
    r0, r1 = result.joints[joint]
    model = int(result.params["model"])
    seg = build_segments(result.params)
    p, _ = point_vector(result.params, seg)
    z = np.zeros(cs.N_DRIVERS)
    n = result.t.size
    Q = np.empty((n, cs.N_Q))
    for k in range(n):
        _, Cq, _, _ = dyn.eval_constraints(model, result.q[k], result.qd[k], z, z, z, p)
        Q[k] = -Cq[r0:r1].T @ result.lam[k, r0:r1]
    out: dict[str, FloatArray] = {}
    for i in range(3):
        blk = Q[:, 6 * i : 6 * i + 6]
        if not np.any(blk):
            continue
        A = rotation_zxy_many(result.q[:, 6 * i + 3 : 6 * i + 6])
        mb = np.empty((n, 3))
        for k in range(n):
            G = g_bar(result.q[k, 6 * i + 4], result.q[k, 6 * i + 5])
            mb[k] = np.linalg.solve(G.T, blk[k, 3:])
        out[f"force_{i}"] = blk[:, :3]
        out[f"force_body_{i}"] = np.einsum("nji,nj->ni", A, blk[:, :3])
        out[f"moment_body_{i}"] = mb
        out[f"moment_{i}"] = np.einsum("nij,nj->ni", A, mb)
    return out
