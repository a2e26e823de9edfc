"""Simulation engine benchmark: wall time and right-hand-side evaluations (issue 4, "Speed").

    python benchmarks/simulation_bench.py [--quick] [--json OUT]

Rows: model 1 (30 strokes) and model 2 (one stroke) with the compiled Dormand–Prince integrator, with
scipy's solve_ivp on the same compiled right-hand side, and with a peer implementation written here the
plain way (sympy-lambdified C, Cq, Ct, Qd + numpy mass matrix + solve_ivp RK45), all measured in this
run; a what-if re-run (one parameter); a 100-variant sweep serial and over a 2-process pool; the
per-step floor (one right-hand side = one dense 35×35 solve, and a bare numpy 35×35 solve); and a
profile of the model-1 run.  Not a test: numbers depend on the machine and its load.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import json
import os
import pstats
import sys
import time
import tracemalloc
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import numpy as np
import sympy as sp
from scipy.integrate import solve_ivp
from xcski.engines.simulation import build_setup
from xcski.engines.simulation import constraints as cs
from xcski.engines.simulation import dynamics as dyn
from xcski.engines.simulation.codegen import _derive
from xcski.engines.simulation.engine import ModelSetup, run, start_state
from xcski.engines.simulation.laws import eval_laws
from xcski.engines.simulation.pipeline import sweep
from xcski.engines.simulation.reduced import what_if, what_if_context


def measure(fn: Callable[[], Any], repeat: int = 3, trace: bool = True) -> tuple[float, float, Any]:
    """Best wall time of ``repeat`` calls, peak traced memory of one extra call [MB], last result.

    ``trace=False`` skips the memory run (tracemalloc slows allocation-heavy pure-Python code ~10×);
    the peak is then reported as NaN.
    """
    best = float("inf")
    out = None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    if not trace:
        return best, float("nan"), out
    tracemalloc.start()
    fn()
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return best, peak / 1e6, out


# --- the peer: plain numpy + sympy.lambdify ---------------------------------------------------------------


class LambdifyPeer:
    """Textbook implementation: lambdified constraint functions, numpy M/Qv, solve_ivp."""

    def __init__(self, model: int) -> None:
        sym = cs.model1_symbolic() if model == 1 else cs.model2_symbolic()
        C, Cq, Ct, Qd, u, dd, ddd = _derive(sym)
        args = [sym.q, u, sym.d, dd, ddd, sym.p]
        self.f = sp.lambdify(args, [C, Cq, Ct, Qd], "numpy", cse=True)

    @staticmethod
    def _gbar(th: float, ps: float) -> np.ndarray:
        return np.array(
            [
                [-np.sin(ps) * np.cos(th), np.cos(ps), 0],
                [np.sin(th), 0, 1],
                [np.cos(ps) * np.cos(th), np.sin(ps), 0],
            ]
        )

    def rhs(
        self, t: float, y: np.ndarray, setup: ModelSetup, laws: np.ndarray, push: np.ndarray, scal: np.ndarray
    ) -> np.ndarray:
        q, u = y[:18], y[18:]
        d, dd, ddd = (x[0] for x in eval_laws(laws, t - scal[dyn.S_T0]))
        C, Cq, Ct, Qd = (
            np.asarray(x, dtype=float).reshape(-1) if i != 1 else np.asarray(x, dtype=float)
            for i, x in enumerate(self.f(q, u, d, dd, ddd, setup.points))
        )
        M = np.zeros((18, 18))
        Q = np.zeros(18)
        seg = setup.segments
        for i in range(3):
            o = 6 * i
            M[o : o + 3, o : o + 3] = seg.masses[i] * np.eye(3)
            th, ps = q[o + 4], q[o + 5]
            G = self._gbar(th, ps)
            h = 1e-7  # the peer differentiates Ḡ numerically, as quick implementations do
            Gd = (self._gbar(th + h * u[o + 4], ps + h * u[o + 5]) - self._gbar(th, ps)) / h
            w = G @ u[o + 3 : o + 6]
            I = seg.inertias[i]
            M[o + 3 : o + 6, o + 3 : o + 6] = G.T @ I @ G
            Q[o + 3 : o + 6] = -G.T @ (np.cross(w, I @ w) + I @ (Gd @ u[o + 3 : o + 6]))
            Q[o + 2] -= seg.masses[i] * scal[dyn.S_G]
        F = dyn.applied_forces(t, u, seg.masses, push, scal)
        Q[0:3] += F[0]
        Q[12:15] += F[2]
        K = np.block([[M, Cq.T], [Cq, np.zeros((17, 17))]])
        rhs = np.concatenate([Q, Qd - 2 * scal[dyn.S_ALPHA] * (Cq @ u + Ct) - scal[dyn.S_BETA] ** 2 * C])
        acc = np.linalg.solve(K, rhs)[:18]
        return np.concatenate([u, acc])

    def run(self, setup: ModelSetup, rtol: float, atol: float) -> tuple[int, float]:
        """Integrate every stroke (same hand-over as the engine); returns (nfev, max ‖C‖)."""
        prev = None
        z_prev = 0.0
        nfev = 0
        cmax = 0.0
        for stroke in setup.strokes:
            st, q0, u0 = start_state(setup, stroke, prev, z_prev)
            scal = setup.scal.copy()
            scal[dyn.S_T0] = st.t0
            scal[dyn.S_PUSH_HEADING] = st.push_heading
            sol = solve_ivp(
                self.rhs,
                (st.t0, st.t0 + st.duration),
                np.concatenate([q0, u0]),
                method="RK45",
                rtol=rtol,
                atol=atol,
                args=(setup, st.laws, st.push_laws, scal),
            )
            nfev += sol.nfev
            yend = sol.y[:, -1]
            prev = (yend[:18], yend[18:])
            z_prev = float(eval_laws(st.laws[cs.D_HEIGHT], st.duration)[0][0, 0])
            d = eval_laws(st.laws, st.duration)[0][0]
            C = np.asarray(self.f(yend[:18], yend[18:], d, d * 0, d * 0, setup.points)[0], dtype=float)
            cmax = max(cmax, float(np.linalg.norm(C)))
        return nfev, cmax


def _sweep_variants(n: int) -> list[dict[str, float]]:
    mus = np.linspace(0.02, 0.06, n)
    return [{"mu": float(mu), "cd_a": 0.2 + 0.1 * (k % 4)} for k, mu in enumerate(mus)]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="fewer strokes and repeats (< 1 minute)")
    ap.add_argument("--json", metavar="OUT", help="write the rows as JSON")
    args = ap.parse_args(argv)
    quick = args.quick
    rep = 1 if quick else 3
    n1 = 6 if quick else 30
    rows: list[dict[str, Any]] = []

    def row(impl: str, task: str, n: int, seconds: float, peak_mb: float, **extra: Any) -> None:
        rows.append({"impl": impl, "task": task, "n": n, "seconds": seconds, "peak_mb": peak_mb, **extra})

    print(f"load average {os.getloadavg()}, cpus {os.cpu_count()}", flush=True)
    run(build_setup(model=1, strokes=1))  # compile / load caches outside the timings
    run(build_setup(model=2, strokes=1))

    for model, strokes, label in ((1, n1, f"model1_{n1}strokes"), (2, 1, "model2_1stroke")):
        setups = {
            rt: build_setup(model=model, strokes=strokes, overrides={"rtol": rt, "atol": rt * 1e-2})
            for rt in (1e-3, 1e-6)
        }
        t_setup, mb_setup, _ = measure(lambda m=model, s=strokes: build_setup(model=m, strokes=s), rep)
        row("xcski", f"{label}_setup", strokes, t_setup, mb_setup)
        ref = run(build_setup(model=model, strokes=strokes, overrides={"rtol": 1e-11, "atol": 1e-13}))
        for rt, setup in setups.items():
            t, mb, res = measure(lambda s=setup: run(s), rep)
            row(
                "xcski-dopri5",
                f"{label}_rtol{rt:g}",
                strokes,
                t,
                mb,
                nfev=res.extra["nfev"],
                max_constraint=float(res.constraint_violation.max()),
                com_error_m=float(np.abs(res.com - ref.com).max()),
            )
            sci = ModelSetup(**{**setup.__dict__, "params": {**setup.params, "method": "RK45"}})
            t, mb, res = measure(lambda s=sci: run(s), rep)
            row(
                "xcski-scipy-RK45",
                f"{label}_rtol{rt:g}",
                strokes,
                t,
                mb,
                nfev=res.extra["nfev"],
                max_constraint=float(res.constraint_violation.max()),
                com_error_m=float(np.abs(res.com - ref.com).max()),
            )
        peer = LambdifyPeer(model)
        peer_strokes = min(strokes, 1 if quick else 6)
        for rt in (1e-3, 1e-6):
            ps = build_setup(model=model, strokes=peer_strokes, overrides={"rtol": rt, "atol": rt * 1e-2})
            t, mb, (nfev, cmax) = measure(
                lambda s=ps, r=rt, pr=peer: pr.run(s, r, 1e-6 if r >= 1e-3 else r * 1e-3), 1, trace=False
            )
            row(
                "numpy-sympy-lambdify",
                f"{label}_rtol{rt:g}",
                peer_strokes,
                t * strokes / peer_strokes,
                mb,
                nfev=int(nfev * strokes / peer_strokes),
                max_constraint=cmax,
                note="extrapolated from fewer strokes" if peer_strokes != strokes else "",
            )

    # what-if (one parameter) and sweeps
    base = build_setup(model=1, strokes=n1)
    t_ctx, mb_ctx, ctx = measure(lambda: what_if_context(base), 1)
    row("xcski", f"what_if_context_model1_{n1}strokes", n1, t_ctx, mb_ctx)
    what_if(ctx, mu=0.04)
    t, mb, _ = measure(lambda: what_if(ctx, full_outputs=False, mu=0.04), rep)
    row("xcski-reduced", f"what_if_speed_only_model1_{n1}strokes", n1, t, mb)
    t, mb, _ = measure(lambda: what_if(ctx, mu=0.04), rep)
    row("xcski-reduced", f"what_if_full_outputs_model1_{n1}strokes", n1, t, mb)
    nv = 20 if quick else 100
    variants = _sweep_variants(nv)
    t, mb, _ = measure(lambda: sweep(variants, base=ctx), 1)
    row("xcski-reduced-serial", f"sweep_{nv}_model1_{n1}strokes", nv, t, mb)
    with ProcessPoolExecutor(max_workers=2) as ex:
        sweep(variants[:2], executor=ex, base=ctx)  # start workers and load compiled kernels
        t, mb, _ = measure(lambda: sweep(variants, executor=ex, base=ctx), 1)
    row("xcski-reduced-2proc", f"sweep_{nv}_model1_{n1}strokes", nv, t, mb)

    # cyclic steady state (issue 21): shooting against the brute-force alternative, a long plain run of
    # the same reduced equation until the start speed has settled (10 min of skiing, ~5 time constants)
    from xcski.engines.simulation.reduced import _apply_changes
    from xcski.engines.simulation.steady import build_cycle, run_cycle, steady_state

    for model in (1, 2):
        sctx = what_if_context(build_setup(model=model, preset="field", strokes=n1))
        steady_state(sctx)  # compile and cache the base orbit
        t, mb, ans = measure(lambda c=sctx: steady_state(c, mu=0.036), rep)
        row(
            "xcski-shooting",
            f"steady_state_both_efforts_model{model}",
            n1,
            t,
            mb,
            steady_force=ans["same_force_profile"]["mean_speed"],
            steady_power=ans["same_power"]["mean_speed"],
        )
        params, masses, scal = _apply_changes(sctx.setup, {"mu": 0.036})
        cyc = build_cycle(sctx, params, masses, scal)
        n_long = 2 * int(600 / (2 * params["stroke_time"]))
        v_rec = float(params["v0"])
        t, mb, starts = measure(lambda c=cyc, n=n_long, v=v_rec: run_cycle(c, v, n)[0], rep)
        row(
            "long-run",
            f"steady_state_both_efforts_model{model}",
            n_long,
            t,
            mb,
            note="same force only; start speed after 10 min",
            start_error=abs(float(starts[-1]) - float(ans["same_force_profile"]["start_speed"])),
        )

    # the what-if answer as the API computes it (job module function: re-run + both steady states + figure)
    from types import SimpleNamespace

    from xcski.jobs.kinds import simulation as sim_job

    job = SimpleNamespace(id=-1, team_id=0, params={"model": 1, "strokes": n1}, result_summary={"params": {}})
    base_res = sim_job.sim.simulate(model=1, strokes=n1)
    arrays = base_res.to_arrays()
    sim_job.what_if(job, [], {"mu": 0.2}, arrays)  # first call builds the context (not timed)
    t, mb, _ = measure(lambda: sim_job.what_if(job, [], {"mu": 0.18}, arrays), rep)
    row("xcski-api-what-if", f"what_if_call_after_first_model1_{n1}strokes", n1, t, mb, target_s=0.15)

    # per-step floor
    s = build_setup(model=1, strokes=1)
    st, q, u = start_state(s, s.strokes[0], None, 0.0)
    y = np.concatenate([q, u])
    seg = s.segments
    k = 2000 if not quick else 500
    t0 = time.perf_counter()
    for _ in range(k):
        dyn.rhs(1, 0.1, y, seg.masses, seg.inertias, st.laws, st.push_laws, s.points, s.scal)
    row("xcski", "one_rhs_35x35_solve", k, (time.perf_counter() - t0) / k, 0.0)
    K = np.random.default_rng(0).random((35, 35)) + 35 * np.eye(35)
    b = np.ones(35)
    t0 = time.perf_counter()
    for _ in range(k):
        np.linalg.solve(K, b)
    row("numpy", "bare_35x35_solve", k, (time.perf_counter() - t0) / k, 0.0)

    # profile of the model-1 run
    prof = cProfile.Profile()
    setup = build_setup(model=1, strokes=n1, overrides={"rtol": 1e-6, "atol": 1e-8})
    prof.enable()
    run(setup)
    prof.disable()
    buf = io.StringIO()
    pstats.Stats(prof, stream=buf).sort_stats("tottime").print_stats(6)

    print(f"\n{'impl':24s} {'task':44s} {'n':>5s} {'seconds':>10s} {'peak MB':>8s}  extra")
    for r in rows:
        extra = {
            k: v for k, v in r.items() if k not in ("impl", "task", "n", "seconds", "peak_mb") and v != ""
        }
        ex = " ".join(f"{k}={v:.3g}" if isinstance(v, float) else f"{k}={v}" for k, v in extra.items())
        print(f"{r['impl']:24s} {r['task']:44s} {r['n']:5d} {r['seconds']:10.3g} {r['peak_mb']:8.2f}  {ex}")
    by = {(r["impl"], r["task"]): r["seconds"] for r in rows}
    print("\nratios (peer time / xcski time, same task, same run):")
    for r in rows:
        if r["impl"] == "numpy-sympy-lambdify" and ("xcski-dopri5", r["task"]) in by:
            ours = by[("xcski-dopri5", r["task"])]
            sci = by[("xcski-scipy-RK45", r["task"])]
            print(
                f"  {r['task']:44s} lambdify/dopri5 = {r['seconds'] / ours:.1f}x, "
                f"scipy-RK45/dopri5 = {sci / ours:.1f}x"
            )
    ser = by[("xcski-reduced-serial", f"sweep_{nv}_model1_{n1}strokes")]
    par = by[("xcski-reduced-2proc", f"sweep_{nv}_model1_{n1}strokes")]
    print(f"  sweep serial/2-process = {ser / par:.2f}x")
    for model in (1, 2):
        task = f"steady_state_both_efforts_model{model}"
        ratio = by[("long-run", task)] / by[("xcski-shooting", task)]
        print(f"  {task:44s} long-run/shooting = {ratio:.1f}x")
    print("\nprofile of model 1 (top by own time):")
    print("\n".join(buf.getvalue().splitlines()[:20]))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
