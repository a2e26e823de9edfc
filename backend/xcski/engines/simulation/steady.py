"""The cyclic steady state of a stroke sequence: the speed a skier settles at, found by shooting.

The inputs are fixed force and kinematic profiles, friction is Coulomb (speed-independent, eq. 2.23) and
drag is small (eq. 2.25), so a run's speed relaxes to its steady value with time constants of a minute
or more: the mean speed of a 10- or 30-stroke run is a transient that depends on the stroke count.
The answer a coach asks for is the speed at which one pass through the stroke cycle returns the skier to
the same state.  With prescribed kinematics the only free state is the glide speed ṡ (reduced.py, eq. 1),
so the periodic orbit is the root of the shooting function

    F(v) = ṡ after one cycle started at ṡ = v  −  v                                                  (S1)

found with :func:`scipy.optimize.brentq` on a bracket (F decreases with v: drag grows with speed).  The
cycle is the shortest repeating block of the run's strokes (a left + right pair for the bundled
reference stroke, the whole run for measured strokes, which all differ), repeated periodically; the
hand-over between strokes is the one of :func:`reduced.what_if` (momentum along X kept).

Two effort assumptions answer "at the same effort":

* **same force profile** - the pushing-leg force samples are the base run's, unchanged;
* **same mean propulsive power** - the force profile is scaled by a factor k until the cycle-averaged
  power of the pushing-leg force, ⟨F_push·v₃⟩ (v₃: velocity of body 3 where the force acts, §2.4), equals
  the base run's steady value; k is found with brentq on P(k) − P_base, each P(k) on its own periodic
  orbit (S1).

``time_to_95`` is the skiing time from the recorded start (the run's v0) until the speed at a stroke start
has closed 95 % of the gap to the periodic orbit (from rest: 95 % of the steady speed).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numba as nb
import numpy as np
from numpy.typing import NDArray
from scipy.optimize import brentq, root

from xcski.engines.simulation import dynamics as dyn
from xcski.engines.simulation.reduced import (
    WhatIfContext,
    _accel,
    _apply_changes,
    glide_inputs,
    what_if_context,
)

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

SAME_FORCE = "same_force_profile"
SAME_POWER = "same_power"
MEANINGS = {
    SAME_FORCE: "the pushing leg applies exactly the recorded force curve; what changes is how fast that "
    "force carries the skier",
    SAME_POWER: "the force curve is scaled until the pushing leg delivers the same mean propulsive power "
    "as in the recorded run, as an athlete holding the same effort would",
}
MAX_SETTLE_TIME = 1800.0  # s of skiing searched for the 95 % time (30 min)
V_MAX = 100.0  # m/s: above this there is no skiing steady state to speak of
CREEP = 5.0  # a periodic speed below CREEP·friction_eps is the regularised friction's creep, i.e. at rest


@dataclass(frozen=True)
class Cycle:
    """Packed inputs of eq. (1) for the strokes of one cycle (arrays padded to the longest stroke)."""

    n_steps: IntArray  # full RK4 steps per stroke
    h: FloatArray  # step per stroke
    e: FloatArray  # (p, 3)
    efdd: FloatArray  # (p, L) half-step grid
    fd1: FloatArray  # (p, L, 3)
    fd3: FloatArray
    push: FloatArray  # (p, L, 3) global axes
    com_x: FloatArray  # (p, L) Σ m_i ḟ_i,x / m_tot
    ho_a: FloatArray  # ṡ at the next stroke's start = ho_a ṡ_end + ho_b (momentum along X kept)
    ho_b: FloatArray
    m_tot: float
    mu_n: float
    eps: float
    k_drag: float
    f_grav: FloatArray  # (p,) −m g e_z

    @property
    def durations(self) -> FloatArray:
        return self.n_steps * self.h


@nb.njit(cache=True)
def _loss(
    v: float,
    j: int,
    e: FloatArray,
    mu_n: float,
    eps: float,
    k_drag: float,
    f_grav: float,
    fd1: FloatArray,
    fd3: FloatArray,
) -> float:
    """Power taken by friction on the ski (eq. 2.23), drag on body 3 (eq. 2.25) and gravity along e."""
    s1 = 0.0
    s3 = 0.0
    for a in range(3):
        s1 += (v * e[a] + fd1[j, a]) ** 2
        s3 += (v * e[a] + fd3[j, a]) ** 2
    s1 = np.sqrt(s1)
    s3 = np.sqrt(s3)
    return dyn.coulomb_friction(s1, mu_n, eps) * s1 + k_drag * s3 * s3 * s3 - f_grav * v


@nb.njit(cache=True)
def _run(
    v_start: float,
    n_run: int,
    n_steps: IntArray,
    h: FloatArray,
    e: FloatArray,
    m_tot: float,
    mu_n: float,
    eps: float,
    k_drag: float,
    f_grav: FloatArray,
    efdd: FloatArray,
    fd1: FloatArray,
    fd3: FloatArray,
    push: FloatArray,
    com_x: FloatArray,
    ho_a: FloatArray,
    ho_b: FloatArray,
    scale: float,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """``n_run`` strokes taken cyclically from the cycle's first: start speeds (n_run + 1), and per stroke
    the distance along X (∫ v_com,x dt), the work of the scaled pushing-leg force (∫ k F·v₃ dt) and the
    energy taken by friction, drag and the climb (∫ μN|v₁| + ½ρcdA|v₃|³ + m g e_z ṡ dt)."""
    p = n_steps.size
    starts = np.empty(n_run + 1)
    dist = np.empty(n_run)
    work = np.empty(n_run)
    loss = np.empty(n_run)
    v = v_start
    starts[0] = v
    for r in range(n_run):
        j = r % p
        ej = e[j]
        ee = ej[0] * ej[0] + ej[1] * ej[1] + ej[2] * ej[2]
        pj = push[j] * scale
        ef, f1, f3, fg, cx = efdd[j], fd1[j], fd3[j], f_grav[j], com_x[j]
        hh = h[j]
        d_acc = 0.0
        w_acc = 0.0
        l_acc = 0.0
        for k in range(n_steps[j]):
            g = 2 * k
            k1 = _accel(v, g, ej, ee, m_tot, mu_n, eps, k_drag, fg, ef, f1, f3, pj)
            k2 = _accel(v + 0.5 * hh * k1, g + 1, ej, ee, m_tot, mu_n, eps, k_drag, fg, ef, f1, f3, pj)
            k3 = _accel(v + 0.5 * hh * k2, g + 1, ej, ee, m_tot, mu_n, eps, k_drag, fg, ef, f1, f3, pj)
            k4 = _accel(v + hh * k3, g + 2, ej, ee, m_tot, mu_n, eps, k_drag, fg, ef, f1, f3, pj)
            v_new = v + hh / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
            # trapezoid of the CoM speed along X and of the push power over the step
            d_acc += 0.5 * hh * (v * ej[0] + cx[g] + v_new * ej[0] + cx[g + 2])
            p0 = 0.0
            p1 = 0.0
            for a in range(3):
                p0 += pj[g, a] * (v * ej[a] + f3[g, a])
                p1 += pj[g + 2, a] * (v_new * ej[a] + f3[g + 2, a])
            w_acc += 0.5 * hh * (p0 + p1)
            l_acc += (
                0.5
                * hh
                * (
                    _loss(v, g, ej, mu_n, eps, k_drag, fg, f1, f3)
                    + _loss(v_new, g + 2, ej, mu_n, eps, k_drag, fg, f1, f3)
                )
            )
            v = v_new
        dist[r] = d_acc
        work[r] = w_acc
        loss[r] = l_acc
        v = ho_a[j] * v + ho_b[j]
        starts[r + 1] = v
    return starts, dist, work, loss


def cycle_period(ctx: WhatIfContext) -> int:
    """Shortest p dividing the stroke count such that stroke k repeats stroke k mod p (same tables, side)."""
    strokes, grids = ctx.setup.strokes, ctx.grids
    n = len(strokes)
    for p in range(1, n + 1):
        if n % p:
            continue
        if all(
            grids[k] is grids[k % p]
            and strokes[k].side == strokes[k % p].side
            and strokes[k].duration == strokes[k % p].duration
            for k in range(n)
        ):
            return p
    return n


def build_cycle(ctx: WhatIfContext, params: Mapping[str, Any], masses: FloatArray, scal: FloatArray) -> Cycle:
    """Pack eq. (1)'s inputs of the cycle's strokes for ``params`` (see :func:`reduced.glide_inputs`)."""
    p = cycle_period(ctx)
    gl = glide_inputs(ctx, params, masses, limit=p)
    m_tot = float(masses.sum())
    n_half = max(g.efdd.size for g in gl)
    pad = np.zeros((p, n_half))
    efdd, com_x = pad.copy(), pad.copy()
    fd1, fd3, push = (np.zeros((p, n_half, 3)) for _ in range(3))
    n_steps = np.array([(g.efdd.size - 1) // 2 for g in gl], dtype=np.int64)
    for j, g in enumerate(gl):
        L = g.efdd.size
        efdd[j, :L] = g.efdd
        fd1[j, :L] = g.fd[0]
        fd3[j, :L] = g.fd[2]
        push[j, :L] = g.push
        com_x[j, :L] = sum(masses[i] * g.fd[i][:, 0] for i in range(3)) / m_tot
    ho_a, ho_b = np.empty(p), np.empty(p)
    for j, g in enumerate(gl):
        nxt = gl[(j + 1) % p]
        L = g.efdd.size
        px_end = sum(masses[i] * g.fd[i][L - 1, 0] for i in range(3))
        px_next = sum(masses[i] * nxt.fd[i][0, 0] for i in range(3))
        ho_a[j] = g.e[0] / nxt.e[0]
        ho_b[j] = (px_end - px_next) / (m_tot * nxt.e[0])
    return Cycle(
        n_steps=n_steps,
        h=np.array([g.h for g in gl]),
        e=np.stack([g.e for g in gl]),
        efdd=efdd,
        fd1=fd1,
        fd3=fd3,
        push=push,
        com_x=com_x,
        ho_a=ho_a,
        ho_b=ho_b,
        m_tot=m_tot,
        mu_n=float(scal[dyn.S_MU] * scal[dyn.S_NORMAL]),
        eps=float(scal[dyn.S_EPS]),
        k_drag=float(scal[dyn.S_HALF_RHO_CDA]),
        f_grav=np.array([-m_tot * float(params["g"]) * g.e[2] for g in gl]),
    )


def run_cycle(
    c: Cycle, v_start: float, n_run: int, scale: float = 1.0
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    return _run(
        float(v_start),
        int(n_run),
        c.n_steps,
        c.h,
        c.e,
        c.m_tot,
        c.mu_n,
        c.eps,
        c.k_drag,
        c.f_grav,
        c.efdd,
        c.fd1,
        c.fd3,
        c.push,
        c.com_x,
        c.ho_a,
        c.ho_b,
        float(scale),
    )


@dataclass(frozen=True)
class Orbit:
    """The periodic orbit of one cycle: start speed, mean speed along X, mean push power."""

    start_speed: float
    mean_speed: float
    mean_push_power: float  # ⟨F_push·v₃⟩
    mean_power: float  # ⟨friction + drag + climb⟩ = ⟨push + prescribed leg motion⟩ over the closed cycle
    starts: FloatArray  # ṡ at each stroke start of the cycle
    end_speed: float = float("nan")  # ṡ after the cycle (equals start_speed on the orbit)


def _orbit_at(c: Cycle, v: float, scale: float) -> Orbit:
    p = c.n_steps.size
    starts, dist, work, loss = run_cycle(c, v, p, scale)
    T = float(np.sum(c.durations))
    return Orbit(
        start_speed=float(v),
        mean_speed=float(np.sum(dist) / T),
        mean_push_power=float(np.sum(work) / T),
        mean_power=float(np.sum(loss) / T),
        starts=starts[:p],
        end_speed=float(starts[p]),
    )


def periodic_orbit(c: Cycle, scale: float = 1.0, guess: float | None = None) -> Orbit | None:
    """Root of (S1), or None when no forward periodic motion exists (the push cannot beat friction).

    F decreases with v, so the root is bracketed: around ``guess`` first (the map is nearly affine, so a
    ±2 % bracket usually holds it and brentq needs few cycles), else on [0, 10·2ⁿ] m/s."""
    p = c.n_steps.size

    def shoot(v: float) -> float:
        return float(run_cycle(c, v, p, scale)[0][-1] - v)

    if guess is not None and guess > 0:
        lo, hi = 0.98 * guess, 1.02 * guess
        f_lo, f_hi = shoot(lo), shoot(hi)
        if f_lo > 0.0 > f_hi:
            return _orbit_at(c, brentq(shoot, lo, hi, xtol=1e-10, rtol=1e-12), scale)
    lo, hi = 0.0, 10.0
    if not shoot(lo) > 0.0:
        return None  # from rest the cycle does not even end moving forward
    f_hi = shoot(hi)
    while f_hi > 0.0:
        lo, hi = hi, 2.0 * hi
        if hi > V_MAX:
            return None
        f_hi = shoot(hi)
    orbit = _orbit_at(c, brentq(shoot, lo, hi, xtol=1e-10, rtol=1e-12), scale)
    # the tanh-regularised Coulomb law (friction_eps) lets a stuck skier creep at a few ε: that is rest
    return orbit if orbit.mean_speed > CREEP * c.eps else None


def settling_time(c: Cycle, orbit: Orbit, v_rec: float, scale: float = 1.0) -> float | None:
    """Skiing time from ṡ = v_rec at the cycle's first stroke until the speed at the cycle start has
    closed 95 % of the gap to the periodic orbit; None when that takes longer than MAX_SETTLE_TIME.

    The cycle map v ↦ P(v) (one pass of (S1)) is smooth and nearly affine, so it is sampled at 9
    Chebyshev nodes between v_rec and the orbit and iterated as that interpolant (numpy's Chebyshev
    class); the crossing is placed between cycle starts by log-linear interpolation of the gap."""
    gap0 = v_rec - orbit.start_speed
    if abs(gap0) < 1e-9:
        return 0.0
    p = c.n_steps.size
    lo, hi = sorted((v_rec, orbit.start_speed))
    lo, hi = lo - 1e-3 * (hi - lo), hi + 1e-3 * (hi - lo)
    nodes = np.polynomial.chebyshev.chebpts2(9) * 0.5 * (hi - lo) + 0.5 * (hi + lo)
    images = np.array([run_cycle(c, v, p, scale)[0][-1] for v in nodes])
    cmap = np.polynomial.Chebyshev.fit(nodes, images - nodes, 8, domain=[lo, hi])
    T = float(np.sum(c.durations))
    v, gap = float(v_rec), abs(gap0)
    n_max = int(MAX_SETTLE_TIME / T) + 1
    for n in range(1, n_max + 1):
        v_next = v + float(cmap(v))
        g_next = abs(v_next - orbit.start_speed)
        if g_next <= 0.05 * abs(gap0):
            if g_next <= 0.0 or gap <= g_next:
                return n * T
            frac = np.log(gap / (0.05 * abs(gap0))) / np.log(gap / g_next)
            return float((n - 1 + frac) * T)
        v, gap = v_next, g_next
    return None


_BASE: dict[int, tuple[WhatIfContext, Cycle, Orbit | None]] = {}


def _base_orbit(ctx: WhatIfContext) -> tuple[Cycle, Orbit | None]:
    hit = _BASE.get(id(ctx))
    if hit is not None and hit[0] is ctx:
        return hit[1], hit[2]
    params, masses, scal = _apply_changes(ctx.setup, {})
    c = build_cycle(ctx, params, masses, scal)
    orbit = periodic_orbit(c)
    if len(_BASE) > 32:
        _BASE.pop(next(iter(_BASE)))
    _BASE[id(ctx)] = (ctx, c, orbit)
    return c, orbit


NO_STEADY = "no forward steady state: with this push the skier does not keep moving against ski–snow friction"


def _answer(c: Cycle, orbit: Orbit | None, scale: float, v_rec: float, meaning: str) -> dict[str, Any]:
    if orbit is None:
        return {"mean_speed": None, "push_scale": scale, "meaning": meaning, "note": NO_STEADY}
    t95 = settling_time(c, orbit, v_rec, scale)
    out: dict[str, Any] = {
        "mean_speed": orbit.mean_speed,
        "start_speed": orbit.start_speed,
        "time_to_95": t95,
        "push_scale": scale,
        "mean_propulsive_power": orbit.mean_power,
        "mean_push_power": orbit.mean_push_power,
        "meaning": meaning,
    }
    if t95 is None:
        out["note"] = f"the speed has not settled within {MAX_SETTLE_TIME / 60:.0f} min of skiing"
    return out


def steady_state(base: Any, **changes: Any) -> dict[str, Any]:
    """Periodic steady state of ``base`` (a result, set-up or :class:`WhatIfContext`) with what-if
    ``changes``, under both effort assumptions; JSON-serialisable.

    ``{"same_force_profile": {...}, "same_power": {...}, "cycle_strokes", "recorded_start_speed"}``, each
    assumption with ``mean_speed`` (m/s), ``start_speed``, ``time_to_95`` (s from the recorded start),
    ``push_scale`` (k), ``mean_propulsive_power`` (W) and ``meaning``.
    """
    ctx = what_if_context(base)
    params, masses, scal = _apply_changes(ctx.setup, changes)
    v_rec = float(params["v0"])
    c_base, o_base = _base_orbit(ctx)
    c = build_cycle(ctx, params, masses, scal) if changes else c_base
    force = periodic_orbit(c, 1.0, None if o_base is None else o_base.start_speed) if changes else o_base
    out: dict[str, Any] = {
        "cycle_strokes": int(c.n_steps.size),
        "recorded_start_speed": v_rec,
        SAME_FORCE: _answer(c, force, 1.0, v_rec, MEANINGS[SAME_FORCE]),
    }
    if o_base is None:
        out[SAME_POWER] = {
            "mean_speed": None,
            "push_scale": None,
            "meaning": MEANINGS[SAME_POWER],
            "note": NO_STEADY,
        }
        return out
    if not changes:  # the base run's own power: the same orbit and settling time, in other words
        out[SAME_POWER] = {**out[SAME_FORCE], "meaning": MEANINGS[SAME_POWER]}
        return out
    target = o_base.mean_power
    v_start = force.start_speed if force is not None else o_base.start_speed

    def residual(x: FloatArray) -> FloatArray:
        # (S1) and the power condition together, on one cycle started at x[0] with the push scaled by x[1]
        o = _orbit_at(c, float(x[0]), float(x[1]))
        return np.array(
            [(o.end_speed - x[0]) / max(o_base.start_speed, 1e-6), (o.mean_power - target) / target]
        )

    sol = root(residual, np.array([v_start, 1.0]), method="hybr", options={"xtol": 1e-10})
    k = float(sol.x[1])
    if not (sol.success and k > 0 and sol.x[0] > 0):
        out[SAME_POWER] = {
            "mean_speed": None,
            "push_scale": None,
            "meaning": MEANINGS[SAME_POWER],
            "note": "no forward steady state with the recorded propulsive power was found",
        }
        return out
    out[SAME_POWER] = _answer(c, periodic_orbit(c, k, float(sol.x[0])), k, v_rec, MEANINGS[SAME_POWER])
    return out
