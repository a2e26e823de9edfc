"""Batches on all cores: one query against many references, xcski's ``dtw_many`` against dtaidistance.

Two batch shapes: a session's stroke cycles against a template (one 300-sample query, 200 references
of 250-350 samples) and long trials (one 10 000-sample query, 8 references of 10 000).  Exact L1
(Manhattan) cost, symmetric1, univariate random walks.  For each implementation the wall time on one
worker, on a thread per core and with ``dtw_many``'s default (threads, or the caller's thread for
batches too small to gain from threads) is the minimum of ``--reps`` runs in this process; speed-ups
are against one worker (this machine has 2 cores, shared: compare minima).  dtaidistance runs
``distance_matrix_fast`` on the query's row only (``block``), with OpenMP on (``parallel=True``) and
off; it has no batch paths.

    python benchmarks/dtw_batch_bench.py --quick --json out.json
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from xcski.engines.dtw import dtw_many


def _walks(n: int, lengths: list[int], seed: int) -> tuple[np.ndarray, list[np.ndarray]]:
    rng = np.random.default_rng(seed)
    return np.cumsum(rng.normal(size=n)), [np.cumsum(rng.normal(size=k)) for k in lengths]


def _best(fn: Callable[[], Any], reps: int) -> tuple[float, Any]:
    best, out = float("inf"), None
    for _ in range(reps):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def _runs(query: np.ndarray, refs: list[np.ndarray]) -> dict[str, Callable[[int], Callable[[], Any]]]:
    """For each implementation: workers -> a batch run returning the distances in reference order."""

    # w = 0: dtw_many's default (a thread per core, or the caller's thread for small batches).
    def distances(w: int) -> Callable[[], Any]:
        return lambda: [r.distance for r in dtw_many(query, refs, return_path=False, max_workers=w or None)]

    def paths(w: int) -> Callable[[], Any]:
        return lambda: [r.distance for r in dtw_many(query, refs, max_workers=w or None)]

    runs: dict[str, Callable[[int], Callable[[], Any]]] = {"xcski distance": distances,
                                                           "xcski distance+path": paths}
    try:
        from dtaidistance import dtw as dtai
    except ImportError:
        return runs
    series = [query, *refs]

    def dtaidistance(w: int) -> Callable[[], Any]:
        # inner_dist="euclidean" is |a - b| in 1-D: the same L1 cost.
        return lambda: list(dtai.distance_matrix_fast(series, block=((0, 1), (1, len(series))),
                                                      parallel=w != 1, inner_dist="euclidean", compact=True))

    runs["dtaidistance distance"] = dtaidistance
    return runs


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="the cycle batch only, fewer repetitions")
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--json", default=None, help="write the rows here")
    args = ap.parse_args(argv)
    cores = os.cpu_count() or 1
    rng = np.random.default_rng(1)
    shapes = {"cycles 300 x 200": (300, [int(k) for k in rng.integers(250, 351, 200)])}
    if not args.quick:
        shapes["trials 10k x 8"] = (10_000, [10_000] * 8)
    reps = 2 if args.quick else args.reps
    rows: list[dict[str, Any]] = []
    for name, (n, lengths) in shapes.items():
        query, refs = _walks(n, lengths, seed=n)
        cells = sum(n * k for k in lengths)
        dtw_many(query, refs[:2])  # compile / load the kernels outside the timing
        runs = _runs(query, refs)
        reference: list[float] | None = None
        for impl, make in runs.items():
            one, d1 = _best(make(1), reps)
            threads, dt = _best(make(cores), reps)
            every, dn = _best(make(0), reps)
            if reference is None:
                reference = d1
            err = max(abs(a - b) / max(abs(b), 1e-300)
                      for d in (dn, dt) for a, b in zip(d, reference, strict=True))
            row = {"batch": name, "impl": impl, "cells": cells, "one_worker_s": one, "threads_s": threads,
                   "default_s": every, "cores": cores, "speedup_threads": one / threads,
                   "speedup_default": one / every, "ns_per_cell_default": every / cells * 1e9,
                   "max_rel_distance_error": err, "load": os.getloadavg()[0]}
            rows.append(row)
            print(f"{name:>17} {impl:>21}  1 worker {one * 1e3:8.2f} ms"
                  f"  {cores} threads {threads * 1e3:8.2f} ms ({one / threads:4.2f}x)"
                  f"  default {every * 1e3:8.2f} ms ({one / every:4.2f}x)"
                  f"  dist err {err:.1e}  load {row['load']:.1f}", flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
