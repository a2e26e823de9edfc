"""Time xcski's DTW against dtaidistance, dtw-python, tslearn and fastdtw in one run.

Exact L1 (Manhattan) cost, symmetric1, float64 random walks, single core.  Every measurement runs in a
forked child so that its peak memory (``peak_mb``: max RSS above the RSS at fork) is its own; the time
is the minimum of ``--reps`` repetitions, wall clock and CPU time of the child (the machine is shared:
compare minima and CPU times, see the load column; ratios are CPU-time ratios).

Peers are skipped where they would need more memory than ``--max-gb`` (dtw-python allocates 24 B per
cell even for distances, tslearn 17 B, dtaidistance's L1 path 8 B).  fastdtw is approximate: its rows
carry the relative distance error against the exact distance.

    python benchmarks/dtw_bench.py --quick --json out.json
    python benchmarks/dtw_bench.py --n 1000 10000 20000 100000 --json out.json
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import resource
import sys
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from xcski.engines.dtw import dtw as xdtw

Row = dict[str, Any]


def _rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def _series(n: int, channels: int = 1, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed + n)
    x = np.cumsum(rng.normal(size=(n, channels)), axis=0)
    y = np.cumsum(rng.normal(size=(n, channels)), axis=0)
    return (x[:, 0].copy(), y[:, 0].copy()) if channels == 1 else (x, y)


def _impls(task: str, n: int, window: int | None, channels: int, radii: tuple[int, ...] = (1, 10)
           ) -> dict[str, Callable[[], tuple[float, Any]]]:
    x, y = _series(n, channels)
    path = task.endswith("path")
    out: dict[str, Callable[[], tuple[float, Any]]] = {}

    def ours() -> tuple[float, Any]:
        r = xdtw(x, y, window=window, return_path=path)
        return r.distance, r.path

    out["xcski"] = ours

    try:
        import dtw as dtwpy

        def dtw_python() -> tuple[float, Any]:
            kw = {} if window is None else {"window_type": "sakoechiba",
                                            "window_args": {"window_size": window}}
            r = dtwpy.dtw(x, y, dist_method="cityblock", step_pattern=dtwpy.symmetric1,
                          distance_only=not path, **kw)
            return float(r.distance), (np.column_stack((r.index1, r.index2)) if path else None)

        out["dtw-python"] = dtw_python
    except ImportError:
        pass
    try:
        from dtaidistance import dtw as dtai

        if channels == 1:
            # inner_dist="euclidean" is |a - b| in 1-D; window=w+1 gives |i - j| <= w (dtaidistance #227).
            kw: dict[str, Any] = {} if window is None else {"window": window + 1}

            def dtaidistance() -> tuple[float, Any]:
                if not path:
                    d = dtai.distance_fast(x, y, inner_dist="euclidean", use_pruning=False, **kw)
                    return float(d), None
                # warping_path_fast ignores inner_dist (notes §4.3): the full matrix + best_path is the
                # only exact L1 path.
                d, paths = dtai.warping_paths_fast(x, y, inner_dist="euclidean", **kw)
                return float(d), np.array(dtai.best_path(paths))

            out["dtaidistance"] = dtaidistance
    except ImportError:
        pass
    try:
        from tslearn.metrics import dtw_path_from_metric

        def tslearn() -> tuple[float, Any]:
            # No L1 distance-only entry point in tslearn: the path is always computed.
            kw = {} if window is None else {"global_constraint": "sakoe_chiba",
                                            "sakoe_chiba_radius": window}
            xx = x[:, None] if channels == 1 else x
            yy = y[:, None] if channels == 1 else y
            p, d = dtw_path_from_metric(xx, yy, metric="cityblock", **kw)
            return float(d), np.array(p)

        out["tslearn"] = tslearn
    except ImportError:
        pass
    if window is None:
        try:
            from fastdtw import fastdtw

            for radius in radii:
                def fast(radius: int = radius) -> tuple[float, Any]:
                    d, p = fastdtw(x, y, radius=radius, dist=None if channels == 1 else 1)
                    return float(d), np.array(p)

                out[f"fastdtw r={radius}"] = fast
        except ImportError:
            pass
    return out


def _too_big(impl: str, task: str, n: int, window: int | None, max_gb: float) -> bool:
    cells = n * n if window is None else n * (2 * window + 1)
    if impl == "dtw-python":
        return 24 * n * n > max_gb * 2**30  # dense N×M even with a window (notes §6)
    if impl == "tslearn":
        return 17 * n * n > max_gb * 2**30
    if impl == "dtaidistance" and task.endswith("path"):
        return 8 * cells > max_gb * 2**30
    if impl == "dtaidistance":
        return n > 20000 and os.environ.get("DTW_BENCH_SLOW") != "1"  # 51 s at 100k; opt in
    if impl.startswith("fastdtw"):
        return n > 20000 and os.environ.get("DTW_BENCH_SLOW") != "1"
    return False


def _child(conn: Any, impl: str, task: str, n: int, window: int | None, channels: int, reps: int,
           radii: tuple[int, ...]) -> None:
    try:
        f = _impls(task, n, window, channels, radii)[impl]
        base = _rss_mb()
        best = float("inf")
        best_cpu = float("inf")
        result: tuple[float, Any] = (float("nan"), None)
        for _ in range(reps):
            t = time.perf_counter()
            c = time.process_time()
            result = f()
            best_cpu = min(best_cpu, time.process_time() - c)
            best = min(best, time.perf_counter() - t)
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0 - base
        p = result[1]
        conn.send({"seconds": best, "cpu_seconds": best_cpu, "peak_mb": max(peak, 0.0), "distance": result[0],
                   "path_len": None if p is None else len(p),
                   "path": None if p is None or len(p) > 300_000 else np.asarray(p)})
    except Exception as exc:  # report, do not kill the run
        conn.send({"error": f"{type(exc).__name__}: {exc}"})
    finally:
        conn.close()


def measure(impl: str, task: str, n: int, window: int | None, channels: int, reps: int,
            timeout: float, radii: tuple[int, ...]) -> dict[str, Any]:
    ctx = mp.get_context("fork")
    parent, child = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_child, args=(child, impl, task, n, window, channels, reps, radii))
    proc.start()
    child.close()
    if not parent.poll(timeout):
        proc.kill()
        proc.join()
        return {"error": f"timeout after {timeout:.0f} s"}
    out = parent.recv()
    proc.join()
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="small N only (under a minute)")
    ap.add_argument("--n", type=int, nargs="*", default=None, help="series lengths (default 1k 10k 20k 100k)")
    ap.add_argument("--reps", type=int, default=2)
    ap.add_argument("--max-gb", type=float, default=6.0, help="skip peers that would need more memory")
    ap.add_argument("--timeout", type=float, default=300.0)
    ap.add_argument("--json", default=None, help="write the rows here")
    ap.add_argument("--impl", nargs="*", default=None, help="only these implementations (xcski always runs)")
    ap.add_argument("--task", nargs="*", default=None, help="only these tasks")
    args = ap.parse_args(argv)
    ns = args.n or ([1000, 2000] if args.quick else [1000, 10000, 20000, 100000])
    # The pip fastdtw is pure Python (0.3-3 s per 1000² pair): in --quick only r=1 at the smallest N.
    radii = (1,) if args.quick else (1, 10)
    reps = 1 if args.quick else args.reps
    # Compile / load the numba cache once in the parent so children (forked) do not: the distance and
    # step-code strips, univariate L1 and the generic cost (three channels), with and without a band.
    wx, wy = _series(300)
    for xx, yy in ((wx, wy), (np.column_stack((wx, wx, wx)), np.column_stack((wy, wy, wy)))):
        for window in (None, 30):
            xdtw(xx, yy, window=window, return_path=False)
            xdtw(xx, yy, window=window)
    rows: list[Row] = []
    for n in ns:
        w10 = max(1, n // 10)
        tasks = [("distance", None, 1), ("distance+path", None, 1), ("band10%_distance", w10, 1),
                 ("band10%_distance+path", w10, 1), ("3ch_distance", None, 3), ("3ch_distance+path", None, 3)]
        for task, window, ch in tasks:
            if args.task and task not in args.task:
                continue
            impls = [i for i in _impls(task, 50, window, ch, radii)
                     if i == "xcski" or args.impl is None or i in args.impl]
            ours: dict[str, Any] | None = None
            for impl in impls:
                if impl != "xcski" and ch == 3 and impl.startswith("fastdtw"):
                    continue
                if _too_big(impl, task, n, window, args.max_gb):
                    continue
                if args.quick and impl.startswith("fastdtw") and n > ns[0]:
                    continue
                res = measure(impl, task, n, window, ch, reps if n <= 20000 else 1, args.timeout, radii)
                row: Row = {"impl": impl, "task": task, "n": n, "window": window, "channels": ch,
                            "load": os.getloadavg()[0]}
                if "error" in res:
                    row.update({"seconds": None, "peak_mb": None, "error": res["error"]})
                    rows.append(row)
                    continue
                i = np.arange(n)
                cells = n * n if window is None else int(
                    (np.minimum(n - 1, i + window) - np.maximum(0, i - window) + 1).sum())
                row.update({"seconds": res["seconds"], "cpu_seconds": res["cpu_seconds"],
                            "peak_mb": res["peak_mb"], "ns_per_cell": res["seconds"] / cells * 1e9,
                            "cpu_ns_per_cell": res["cpu_seconds"] / cells * 1e9, "distance": res["distance"],
                            "path_len": res["path_len"]})
                if impl == "xcski":
                    ours = res
                elif ours is not None:
                    row["speed_ratio_vs_xcski"] = res["seconds"] / ours["seconds"]
                    row["cpu_ratio_vs_xcski"] = res["cpu_seconds"] / ours["cpu_seconds"]
                    row["rel_distance_error"] = abs(res["distance"] - ours["distance"]) / max(
                        ours["distance"], 1e-300)
                    if ours.get("path") is not None and res.get("path") is not None:
                        row["same_path"] = bool(np.array_equal(np.asarray(ours["path"]),
                                                               np.asarray(res["path"])))
                rows.append(row)
                _print_row(row)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1)
    return 0


def _print_row(r: Row) -> None:
    if r.get("seconds") is None:
        print(f"{r['impl']:>14} {r['task']:>22} {r['n']:>7}  error: {r.get('error')}", flush=True)
        return
    ratio = r.get("cpu_ratio_vs_xcski")
    err = r.get("rel_distance_error")
    if ratio is None:
        extra = ""
    else:
        extra = f"  {ratio:8.1f}x slower" if ratio >= 1 else f"  {1 / ratio:8.1f}x faster"
    if err is not None:
        extra += f"  dist err {err:.1e}"
    if r.get("same_path") is not None:
        extra += f"  same path: {r['same_path']}"
    print(f"{r['impl']:>14} {r['task']:>22} {r['n']:>7} {r['seconds']:9.4f} s wall "
          f"{r['cpu_seconds']:9.4f} s cpu {r['cpu_ns_per_cell']:7.2f} ns/cell {r['peak_mb']:8.1f} MB  "
          f"load {r['load']:.1f}{extra}", flush=True)


if __name__ == "__main__":
    sys.exit(main())
