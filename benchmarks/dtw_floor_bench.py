"""How fast can an exact L1 DTW cell be on this machine?  The core's own limits, measured, beside our kernel.

An exact float64 Manhattan cell ``g = |x - y| + min(a, b, c)`` needs at least five floating-point
operations per lane: a subtract, an absolute value, two minima and an add (each channel beyond the first
adds a subtract, an absolute value and an add: eleven for three channels).  This script compiles small
loops with llvmlite (the same pipeline as ``xcski.engines.dtw._register_strips``) and times them:

* ``clock``: a chain of dependent ``addpd``, assumed 3 cycles each (Zen 1-3; Skylake-era Intel cores
  take 4, so there the printed clock is 3/4 of the real one), gives the clock the core actually runs
  at; a chain of dependent ``minpd`` gives its latency;
* ``throughput``: independent ``addpd``, ``minpd``, ``andpd`` (how many per cycle, i.e. how many pipes);
* ``cell mix``: independent chains doing exactly one cell vector's operations in the kernel's order
  (``y`` loaded from L1, the "upper" value taken from another chain), for 1 and 3 channels: the best a
  kernel with this arithmetic can expect, since it has no shuffles, stores, spills or loop-carried
  ring;

then times ``xcski.engines.dtw.dtw`` (distance only) on random walks in the same run and prints the
ratio to the cell-mix floor, and the floor of the 3-channel / univariate ratio.

    python benchmarks/dtw_floor_bench.py --json out.json
    python benchmarks/dtw_floor_bench.py --quick
"""

from __future__ import annotations

import argparse
import ctypes
import json
import sys
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from xcski.engines.dtw import dtw
from xcski.engines.dtw._register_strips import _jit, emit_min

_V = "<2 x double>"
_FLOOR = ctypes.CFUNCTYPE(ctypes.c_double, ctypes.c_int64, ctypes.c_double, ctypes.c_void_p)


def _compile(ir: str) -> Callable[[int, float, int], float]:
    """``double f(i64 iters, double a, ptr y)`` from IR, through the kernels' own compile step."""
    return _jit(ir, "f", _FLOOR)


def _loop(chains: int, body: Callable[[int, str, str], list[str]]) -> str:
    """A loop over ``chains`` vector chains ``%x{c}``; ``body(c, x, out)`` emits one iteration of chain c
    (reading ``%x{c}``, the loop constants ``%A``, ``%B``, ``%y`` and ``%im``) ending in ``out``."""
    lines = [f"declare {_V} @llvm.fabs.v2f64({_V})",
             "define double @f(i64 %n, double %a, ptr %y) nounwind {", "entry:",
             f"  %a0 = insertelement {_V} poison, double %a, i32 0",
             f"  %A = insertelement {_V} %a0, double %a, i32 1",
             f"  %B = fmul {_V} %A, <double 0.75, double 1.25>", "  br label %loop", "loop:",
             "  %i = phi i64 [0, %entry], [%in, %loop]"]
    for c in range(chains):
        lines.append(f"  %x{c} = phi {_V} [%A, %entry], [%o{c}, %loop]")
    lines.append("  %im = and i64 %i, 255")
    for c in range(chains):
        lines += body(c, f"%x{c}", f"%o{c}")
    lines += ["  %in = add i64 %i, 1", "  %more = icmp slt i64 %in, %n",
              "  br i1 %more, label %loop, label %done", "done:"]
    acc = "%o0"
    for c in range(1, chains):
        lines.append(f"  %s{c} = fadd {_V} {acc}, %o{c}")
        acc = f"%s{c}"
    lines += [f"  %r = extractelement {_V} {acc}, i32 0", "  ret double %r", "}"]
    return "\n".join(lines)


def _min(out: str, a: str, b: str) -> list[str]:
    lines: list[str] = []
    emit_min(lines.append, _V, out, a, b)  # the kernels' own minimum
    return lines


def _time(fn: Callable[[int, float, int], float], iters: int, reps: int, y: np.ndarray) -> float:
    fn(1000, 0.5, y.ctypes.data)
    best = float("inf")
    for _ in range(reps):
        t0 = time.process_time()
        fn(iters, 0.5, y.ctypes.data)
        best = min(best, time.process_time() - t0)
    return best


def clock_ghz(iters: int, reps: int, y: np.ndarray) -> tuple[float, float]:
    """(GHz from a dependent addpd chain of 3-cycle latency, minpd latency in cycles)."""
    def adds(c: int, x: str, out: str) -> list[str]:
        return [f"  {out}.1 = fadd {_V} {x}, %B", f"  {out}.2 = fadd {_V} {out}.1, %B",
                f"  {out}.3 = fadd {_V} {out}.2, %B", f"  {out} = fadd {_V} {out}.3, %B"]

    def mins(c: int, x: str, out: str) -> list[str]:
        # distinct operands, so that nothing folds: min(min(min(min(x, B), A), B + A), B * A)
        return ([f"  {out}.k1 = fadd {_V} %B, %A", f"  {out}.k2 = fmul {_V} %B, %A"]
                + _min(f"{out}.1", x, "%B") + _min(f"{out}.2", f"{out}.1", "%A")
                + _min(f"{out}.3", f"{out}.2", f"{out}.k1") + _min(out, f"{out}.3", f"{out}.k2"))

    t_add = _time(_compile(_loop(1, adds)), iters, reps, y) / (4 * iters)
    t_min = _time(_compile(_loop(1, mins)), iters, reps, y) / (4 * iters)
    return 3.0 / t_add / 1e9, 3.0 * t_min / t_add


def throughput(kind: str, iters: int, reps: int, y: np.ndarray, ghz: float) -> float:
    """Independent operations of one kind per cycle (12 chains)."""
    def body(c: int, x: str, out: str) -> list[str]:
        if kind == "addpd":
            return [f"  {out} = fadd {_V} {x}, %B"]
        if kind == "minpd":
            return _min(out, x, f"%x{(c + 1) % 12}")
        return [f"  {out} = call {_V} @llvm.fabs.v2f64({_V} {x})"]

    t = _time(_compile(_loop(12, body)), iters, reps, y)
    return 12 * iters / t / (ghz * 1e9)


def cell_mix_ns(channels: int, chains: int, iters: int, reps: int, y: np.ndarray) -> float:
    """ns per cell of independent chains doing one cell vector's arithmetic, as the kernel orders it."""
    def body(c: int, x: str, out: str) -> list[str]:
        lines = []
        acc = ""
        for ch in range(channels):
            p = f"{out}.p{ch}"
            lines += [f"  {p}i = add i64 %im, {c + 7 * ch}", f"  {p}s = shl i64 {p}i, 1",
                      f"  {p} = getelementptr double, ptr %y, i64 {p}s",
                      f"  {out}.y{ch} = load {_V}, ptr {p}, align 16",
                      f"  {out}.t{ch} = fsub {_V} %B, {out}.y{ch}",
                      f"  {out}.a{ch} = call {_V} @llvm.fabs.v2f64({_V} {out}.t{ch})"]
            if ch:
                lines.append(f"  {out}.s{ch} = fadd {_V} {acc}, {out}.a{ch}")
                acc = f"{out}.s{ch}"
            else:
                acc = f"{out}.a0"
        lines += _min(f"{out}.m1", x, "%A") + _min(f"{out}.m2", f"{out}.m1", f"%x{(c + 1) % chains}")
        lines.append(f"  {out} = fadd {_V} {out}.m2, {acc}")
        return lines

    t = _time(_compile(_loop(chains, body)), iters, reps, y)
    return t / (iters * chains * 2) * 1e9


def kernel_ns_per_cell(n: int, channels: int, reps: int) -> float:
    rng = np.random.default_rng(n + channels)
    x = np.cumsum(rng.normal(size=(n, channels)), axis=0)
    y = np.cumsum(rng.normal(size=(n, channels)), axis=0)
    if channels == 1:
        x, y = x[:, 0].copy(), y[:, 0].copy()
    dtw(x, y, return_path=False)  # compile
    best = float("inf")
    for _ in range(reps):
        t0 = time.process_time()
        dtw(x, y, return_path=False)
        best = min(best, time.process_time() - t0)
    return best / (n * n) * 1e9


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=10000, help="series length for our kernel (default 10000)")
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--quick", action="store_true", help="short runs (n=3000, 3 reps)")
    ap.add_argument("--json", help="write the results here")
    args = ap.parse_args(argv)
    n, reps = (3000, 3) if args.quick else (args.n, args.reps)
    iters = 2_000_000 if args.quick else 20_000_000
    yv = np.random.default_rng(0).random(2048)
    ghz, min_latency = clock_ghz(iters, reps, yv)
    print(f"clock {ghz:.2f} GHz (dependent addpd, 3 cycles each); minpd latency {min_latency:.2f} cycles")
    per_cycle = {k: throughput(k, iters, reps, yv, ghz) for k in ("addpd", "minpd", "andpd")}
    print("independent ops per cycle: " + ", ".join(f"{k} {v:.2f}" for k, v in per_cycle.items()))
    out: dict[str, Any] = {"clock_ghz": round(ghz, 3), "minpd_latency_cycles": round(min_latency, 2),
                           "ops_per_cycle": {k: round(v, 2) for k, v in per_cycle.items()}, "rows": []}
    # Pipes: the 5-op mix of a univariate cell vector (2 add-class, 2 min, 1 and) at 4 per cycle at best.
    peak = 5 / 4 / 2 / ghz
    print(f"peak for 5 ops per 2 cells at 4 ops per cycle: {peak:.4f} ns/cell")
    out["peak_ns_per_cell"] = round(peak, 4)
    for channels in (1, 3):
        floor = min(cell_mix_ns(channels, chains, iters, reps, yv) for chains in (8, 10))
        ours = kernel_ns_per_cell(n, channels, reps)
        ops = 5 + 3 * (channels - 1)
        out["rows"].append({"channels": channels, "fp_ops_per_cell_vector": ops,
                            "cell_mix_ns_per_cell": round(floor, 4),
                            "cell_mix_ops_per_cycle": round(ops / 2 / floor / ghz, 2),
                            "xcski_ns_per_cell": round(ours, 4),
                            "xcski_over_cell_mix": round(ours / floor, 3), "n": n})
        print(f"{channels} channel(s): cell mix {floor:.4f} ns/cell ({ops / 2 / floor / ghz:.2f} ops/cycle), "
              f"xcski {ours:.4f} ns/cell at {n} x {n} = {ours / floor:.2f} x the cell mix", flush=True)
    r = out["rows"]
    out["ratio_3ch_cell_mix"] = round(r[1]["cell_mix_ns_per_cell"] / r[0]["cell_mix_ns_per_cell"], 3)
    out["ratio_3ch_xcski"] = round(r[1]["xcski_ns_per_cell"] / r[0]["xcski_ns_per_cell"], 3)
    print(f"3 channels / 1 channel: cell mix {out['ratio_3ch_cell_mix']:.2f}x, "
          f"xcski {out['ratio_3ch_xcski']:.2f}x")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
