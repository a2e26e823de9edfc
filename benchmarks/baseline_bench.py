"""Technique baselines: xcski's DTW barycenter averaging (DBA) against tslearn's, in one run.

A baseline's template is the DBA of an athlete's reference cycles (``xcski.engines.technique.dba``; thesis
ch. 4).  tslearn's ``dtw_barycenter_averaging`` is the peer: squared-Euclidean DTW and the mean update
(Petitjean et al. 2011), so xcski runs with ``metric="sqeuclidean"`` (whose update is the same mean)
from the same initial template (the medoid, as xcski picks it), the same number of iterations, and no
early stop.  Both templates are then scored the same way: the summed squared-Euclidean DTW distance
of the members to it (xcski's ``dtw``).  A coach's default baseline (Manhattan cost, weighted-median
update) is timed too, and a comparison of a session's cycles against the finished baseline.

The cycles are synthetic knee-flexion curves (``xcski.demo.gait.knee_flexion_cycle``, the demo's
model) at 100 Hz with random cycle times (±10 %), peak timing and height, and 0.6° noise.  Times are
the minimum of ``--reps`` runs (wall clock, this process; the machine is shared, see the load column).

    python benchmarks/baseline_bench.py --json out.json
    python benchmarks/baseline_bench.py --quick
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
from xcski.demo.gait import knee_flexion_cycle
from xcski.engines.dtw import dtw
from xcski.engines.technique import build_baseline, compare_to_baseline, dba


def cycles(count: int, seed: int, rate: float = 100.0) -> list[np.ndarray]:
    """``count`` knee-flexion cycles (deg) of about 1.1 s with the variability of a real session."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(count):
        n = int(round(1.1 * rate * (1.0 + 0.1 * rng.uniform(-1, 1))))
        phase = np.arange(n) / n
        out.append(knee_flexion_cycle(phase, 62.0 + rng.normal(0, 2.0), 0.72 + rng.normal(0, 0.02))
                   + 0.6 * rng.standard_normal(n))
    return out


def _best(fn: Callable[[], Any], reps: int) -> tuple[float, Any]:
    best, out = float("inf"), None
    for _ in range(reps):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def _cost(template: np.ndarray, members: list[np.ndarray]) -> float:
    return float(sum(dtw(template, m, metric="sqeuclidean", return_path=False).distance for m in members))


def run(count: int, iterations: int, reps: int) -> list[dict[str, Any]]:
    from tslearn.barycenters import dtw_barycenter_averaging
    from tslearn.utils import to_time_series_dataset

    members = cycles(count, seed=count)
    # The medoid under squared-Euclidean DTW, as xcski's dba picks it, is both methods' start.
    init = members[int(np.argmin([_cost(a, members) for a in members]))]
    dataset = to_time_series_dataset(members)  # NaN-padded: tslearn's form for unequal lengths
    rows = []

    t_ours, (ours, _) = _best(lambda: dba(members, metric="sqeuclidean", max_iter=iterations, tol=-np.inf,
                                          init=init), reps)
    t_peer, peer = _best(lambda: dtw_barycenter_averaging(dataset, init_barycenter=init[:, None],
                                                          max_iter=iterations, tol=-np.inf), reps)
    peer = np.asarray(peer)[:, 0]
    for impl, seconds, template in (("xcski dba sqeuclidean", t_ours, ours),
                                    ("tslearn dtw_barycenter_averaging", t_peer, peer)):
        rows.append({"task": f"DBA {count} cycles x {iterations} iterations", "impl": impl,
                     "seconds": seconds, "per_iteration_ms": seconds / iterations * 1e3,
                     "template_cost": _cost(template, members)})
    rows[0]["speedup_vs_tslearn"] = t_peer / t_ours

    t_base, baseline = _best(lambda: build_baseline(members, 100.0, max_iter=iterations), reps)
    rows.append({"task": f"baseline (Manhattan, median) {count} cycles", "impl": "xcski build_baseline",
                 "seconds": t_base, "dba_iterations": len(baseline.dba_cost) - 1})
    session = cycles(200, seed=count + 1)
    t_cmp, _ = _best(lambda: compare_to_baseline(session, baseline), reps)
    rows.append({"task": "compare 200 cycles to the baseline", "impl": "xcski compare_to_baseline",
                 "seconds": t_cmp})
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cycles", type=int, nargs="*", default=[20, 60], help="reference cycles per baseline")
    ap.add_argument("--iterations", type=int, default=10)
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--quick", action="store_true",
                    help="20 cycles, 5 iterations, 2 runs (the first compiles)")
    ap.add_argument("--json", help="write the rows here")
    args = ap.parse_args(argv)
    counts, iterations, reps = ([20], 5, 2) if args.quick else (args.cycles, args.iterations, args.reps)
    rows: list[dict[str, Any]] = []
    for count in counts:
        for row in run(count, iterations, reps):
            row["load"] = os.getloadavg()[0]
            rows.append(row)
            extra = "".join(f"  {k} {v:.4g}" for k, v in row.items()
                            if k not in ("task", "impl", "seconds", "load"))
            print(f"{row['task']:>42} {row['impl']:>34} {row['seconds'] * 1e3:9.1f} ms{extra}  "
                  f"load {row['load']:.1f}", flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
