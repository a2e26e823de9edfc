"""Dynamic time warping (thesis §4.1): distance, warping path, Sakoe–Chiba band, open begin/end, batches.

Conventions follow Giorgino's ``dtw`` package (R / dtw-python) so results can be checked against it:

* ``x`` is the query (rows, index ``i``), ``y`` the reference (columns, index ``j``).
* Step patterns ``symmetric1`` and ``symmetric2`` (diagonal weight 2), ``g(0, 0) = d(0, 0)``.
* ``window=w`` is dtw-python's ``sakoechiba`` ``window_size``: cells with ``|i - j| <= w``.
* Ties: diagonal, then the step that advances ``y`` (from ``(i, j-1)``), then the one that advances
  ``x`` (from ``(i-1, j)``) — dtw-python's first-minimum rule, so paths match it as well.
* open_end: the path may end at any ``(N-1, j)``; open_begin: it may start at any ``(0, j)``.  Together
  they find the best match of the whole of ``x`` inside ``y`` (a cycle inside a longer recording).
  For symmetric2 the open end is chosen, as in dtw-python, by the normalised distance ``g/(N + j + 1)``;
  for symmetric1 by the raw accumulated cost.

Local costs (thesis §4.4: Manhattan "worked in 100 % of the cases"): ``manhattan`` Σₖ|xₖ − yₖ| (default),
``euclidean`` √Σₖ(xₖ − yₖ)², ``sqeuclidean`` Σₖ(xₖ − yₖ)².

Algorithm — three routes over one kernel family, the anti-diagonal strips of ``_kernels``:

1. **Distance**: strips of ``_STRIP_ROWS`` rows chained through their last rows.  Memory O(M).
2. **Exact path, linear memory** (checkpointing; cf. the checkpointed back-propagation of Griewank 1992
   and dtaidistance's ``use_lowmem``): while the step codes of the whole matrix (one byte per cell)
   fit in ``_DIRECT_CELLS`` bytes they are kept and followed back directly.  Beyond that a forward sweep
   in strips of H rows keeps each strip's last row (band only); the last strip is computed with its step
   codes, which gives the end cell, and each earlier strip is recomputed from its checkpoint with step
   codes and the path followed back through it.  A strip is recomputed only on the columns the path
   can cross (``_first_cheap_column``): left of them every cell is dearer than the path's exit, and
   cells read as +inf there change no comparison made on the path, so the path is the one a full
   matrix gives.  Memory ≈ (N/H)·W·8 + H·(H + W) bytes for band width W: ≈ 0.2 GB at N = M = 100 000.
3. **Batch** (``dtw_many``): the same ``dtw`` over a thread pool (the kernels release the GIL).

``return_cost_matrix=True`` (the only N×M allocation) keeps every row of route 1 by running it with
strips of one row.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from concurrent.futures import Executor, ThreadPoolExecutor
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _kernels as kern

__all__ = ["DTWResult", "dtw", "dtw_many", "as_series", "METRICS", "STEP_PATTERNS"]

Metric = Literal["manhattan", "euclidean", "sqeuclidean"]
StepPattern = Literal["symmetric1", "symmetric2"]
Progress = Callable[[float, str], None]
Strip = Callable[..., int]

METRICS: dict[str, int] = {
    "manhattan": kern.METRIC_MANHATTAN,
    "cityblock": kern.METRIC_MANHATTAN,
    "l1": kern.METRIC_MANHATTAN,
    "euclidean": kern.METRIC_EUCLIDEAN,
    "sqeuclidean": kern.METRIC_SQEUCLIDEAN,
    "squared_euclidean": kern.METRIC_SQEUCLIDEAN,
}
STEP_PATTERNS: dict[str, float] = {"symmetric1": 1.0, "symmetric2": 2.0}  # diagonal weight

# Distances: strip height.  Its three diagonal buffers (48 KB) and x slice stay in L2 at any N (measured
# before issue 17: 256 rows 1.0, 1024 rows 0.75, 2048 rows 0.70 ns/cell at N = 8000).
_STRIP_ROWS = 2048
# Paths: one strip of step codes (no checkpoints, no recomputation) while they take at most this many
# bytes (one per cell): N = M = 10 000 is one strip, 100 000 needs checkpoints.
_DIRECT_CELLS = 128 * 2**20
# Paths: rows per checkpointed strip (fewer if their step codes would exceed _DIRECT_CELLS).  Tall strips
# vectorise better (longer anti-diagonals); ≈ √(8N) would minimise memory.
_PATH_ROWS = 1024
# dtw_many: batches of fewer cells run in the caller's thread (a pool costs about 0.8 ms to start).
_THREADED_CELLS = {False: 8_000_000, True: 1_000_000}


@dataclass(frozen=True)
class DTWResult:
    """Result of one alignment.

    ``distance`` is the accumulated cost at the path end.  ``normalized_distance`` is
    ``distance / (N + span)`` for symmetric2 (``span`` = number of ``y`` samples covered; ``N + M`` for a
    closed alignment, as dtw-python's ``normalizedDistance``) and ``distance / len(path)`` for symmetric1
    (dtw-python gives NaN there); it is NaN when it would need a path that was not computed
    (symmetric1, or symmetric2 with open_begin, with ``return_path=False``).
    ``path`` is a k×2 int64 array of ``(i, j)`` pairs from start to end (``None`` if not requested).
    ``cost_matrix`` is the N×M accumulated cost (+inf outside the window) only on request.
    """

    distance: float
    normalized_distance: float
    path: NDArray[np.int64] | None
    n: int
    m: int
    metric: str
    step_pattern: str
    window: int | None
    open_begin: bool
    open_end: bool
    end_index: int
    cost_matrix: NDArray[np.float64] | None = None

    @property
    def index1(self) -> NDArray[np.int64]:
        """Query indices of the path (dtw-python's ``index1``)."""
        if self.path is None:
            raise ValueError("the path was not computed (return_path=False)")
        return self.path[:, 0]

    @property
    def index2(self) -> NDArray[np.int64]:
        """Reference indices of the path (dtw-python's ``index2``)."""
        if self.path is None:
            raise ValueError("the path was not computed (return_path=False)")
        return self.path[:, 1]


def as_series(name: str, a: ArrayLike, check_finite: bool = True) -> NDArray[np.float64]:
    """Validate a series and return it as a C-contiguous (samples × channels) float64 array."""
    arr = np.asarray(a, dtype=np.float64)
    if arr.ndim == 1:
        arr = arr[:, None]
    elif arr.ndim != 2:
        raise ValueError(
            f"{name}: expected a 1-D series or a 2-D (samples × channels) array, got shape {arr.shape}"
        )
    if arr.shape[0] < 1:
        raise ValueError(f"{name}: the series is empty")
    if arr.shape[1] < 1:
        raise ValueError(f"{name}: the series has no channels")
    arr = np.ascontiguousarray(arr)
    if check_finite:
        require_finite(name, arr)
    return arr


def require_finite(name: str, arr: NDArray[np.float64]) -> None:
    """Raise ``ValueError`` naming the first NaN or infinite sample of a (samples × channels) series."""
    # Compiled: np.isfinite(arr).all() builds a mask and costs 3 µs, a tenth of a short alignment.
    first = kern.first_non_finite(np.ascontiguousarray(arr).reshape(-1))
    if first < 0:
        return
    i, k = divmod(first, arr.shape[1])
    what = "NaN" if np.isnan(arr[i, k]) else "an infinite value"
    raise ValueError(
        f"{name}: {what} at sample {i}, channel {k} (DTW needs finite values; interpolate or trim gaps first)"
    )


def _check_options(metric: str, step_pattern: str, window: int | None) -> tuple[int, float, int | None]:
    if metric not in METRICS:
        raise ValueError(f"metric must be one of {sorted(set(METRICS))}, got {metric!r}")
    if step_pattern not in STEP_PATTERNS:
        raise ValueError(f"step_pattern must be 'symmetric1' or 'symmetric2', got {step_pattern!r}")
    if window is not None:
        if isinstance(window, bool) or not isinstance(window, int | np.integer):
            raise ValueError(f"window must be a non-negative integer (samples) or None, got {window!r}")
        window = int(window)
        if window < 0:
            raise ValueError(f"window must be >= 0 samples, got {window}")
    return METRICS[metric], STEP_PATTERNS[step_pattern], window


def _check_window(n: int, m: int, window: int | None, open_end: bool) -> None:
    if window is None:
        return
    if n - 1 - window > m - 1:
        raise ValueError(f"window={window} leaves rows without any cell: N={n}, M={m} need window >= {n - m}")
    if not open_end and abs(n - m) > window:
        raise ValueError(
            f"window={window} excludes the end cell (N-1, M-1): N={n}, M={m} need "
            f"window >= |N - M| = {abs(n - m)} (or open_end=True)"
        )


_METRIC_NAMES = {
    kern.METRIC_MANHATTAN: "manhattan",
    kern.METRIC_EUCLIDEAN: "euclidean",
    kern.METRIC_SQEUCLIDEAN: "sqeuclidean",
}


def _band(n: int, m: int, window: int | None) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """First and last column of each row."""
    if window is None:
        return np.zeros(n, dtype=np.int64), np.full(n, m - 1, dtype=np.int64)
    i = np.arange(n, dtype=np.int64)
    return np.maximum(0, i - window), np.minimum(m - 1, i + window)


def _span(height: int, m: int, window: int | None) -> int:
    """Anti-diagonals a strip of ``height`` rows can touch (its step codes take ``height`` bytes each)."""
    return height + m - 1 if window is None else min(height + m - 1, 2 * height + 2 * window - 1)


def _normalized(
    distance: float, path: NDArray[np.int64] | None, n: int, jend: int, wdiag: float, open_begin: bool
) -> float:
    """dtw-python's ``normalizedDistance`` for symmetric2, ``distance / len(path)`` for symmetric1 (see
    ``DTWResult``); NaN where it needs a path that was not computed."""
    if wdiag == 2.0:
        if open_begin:
            return distance / (n + jend - int(path[0, 1]) + 1) if path is not None else math.nan
        return distance / (n + jend + 1)
    return distance / len(path) if path is not None else math.nan


def _end_cell(
    last_row: NDArray[np.float64],
    lo: int,
    hi: int,
    n: int,
    wdiag: float,
    open_end: bool,
    xs: NDArray[np.float64],
    ys: NDArray[np.float64],
) -> tuple[int, float]:
    """The path's last column and the distance there, from row N-1's accumulated costs (columns lo..hi)."""
    if open_end:
        vals = last_row[lo : hi + 1]
        score = vals / (n + np.arange(lo, hi + 1) + 1.0) if wdiag == 2.0 else vals
        jend = lo + int(np.argmin(score))  # the first minimum, as dtw-python
    else:
        jend = last_row.shape[0] - 1
    distance = float(last_row[jend])
    if not math.isfinite(distance):
        # Finite samples and a window that leaves a path (both checked by dtw): only float64 overflow of
        # the summed costs gets here, and then no path is better than another.
        span = max(float(np.abs(xs).max()), float(np.abs(ys).max()))
        raise ValueError(
            f"the accumulated DTW cost overflows float64 (samples up to {span:.3g} in magnitude): "
            "rescale the series, e.g. to SI units or z-scores"
        )
    return jend, distance


def _first_cheap_column(above: NDArray[np.float64], j: int, exit_cost: float) -> int:
    """The first of columns 0..j where the row above a strip costs at most the path's exit cost.

    Costs never decrease along a path (``fl(g + d) >= g`` for ``d >= 0``), so the path crosses that row
    at such a column, and every cell of the strip left of the first one is reached only through cells
    dearer than the exit: it is not on the path, and treating it as +inf changes no comparison the path
    makes (the pruning argument of PrunedDTW, Silva & Batista 2016)."""
    cheap = np.flatnonzero(above[: j + 1] <= exit_cost)
    if not cheap.size:
        raise RuntimeError("DTW back-tracking: no cell of the row above a strip reaches the exit cost")
    return int(cheap[0])


@dataclass(slots=True)  # not frozen: its __init__ is on the path of every short alignment
class _Sweep:
    """One alignment's inputs laid out for the strips (see ``_kernels``) and its options."""

    xt: NDArray[np.float64]  # channels × N
    yrt: NDArray[np.float64]  # channels × M, reversed
    n: int
    m: int
    window: int  # -1: none
    metric: int
    wdiag: float
    open_begin: bool
    strip: Strip
    strip_dirs: Strip

    def rows(
        self,
        r_end: int,
        height: int,
        keep: Callable[[int, NDArray[np.float64]], None] | None,
        progress: Progress | None,
        share: float,
    ) -> NDArray[np.float64]:
        """Route 1: rows 0..r_end-1 in strips of ``height``; returns row ``r_end - 1`` (+inf outside its
        band).  ``keep(r, row)`` sees the last row ``r`` of every strip."""
        a = np.empty(self.m)  # row -1: read by no strip (the first starts a path)
        b = np.empty(self.m)
        for r0 in range(0, r_end, height):
            r1 = min(r_end, r0 + height)
            b.fill(np.inf)
            self.strip(
                self.xt, self.yrt, r0, r1, self.m, self.window, a, b, self.metric, self.wdiag, self.open_begin
            )
            a, b = b, a
            if keep is not None:
                keep(r1 - 1, a)
            if progress is not None:
                progress(r1 / self.n * share, "distance")
        return a


def _path(
    sw: _Sweep,
    window: int | None,
    open_end: bool,
    xs: NDArray[np.float64],
    ys: NDArray[np.float64],
    progress: Progress | None,
) -> tuple[int, float, NDArray[np.int64]]:
    """Route 2: the end column, the distance and the exact path, in memory linear in N + M (see the
    module docstring)."""
    n, m = sw.n, sw.m
    lo, hi = _band(n, m, window)
    if n * _span(n, m, window) <= _DIRECT_CELLS:
        height = n
    else:
        height = min(n, _PATH_ROWS)
        while height > 16 and height * _span(height, m, window) > _DIRECT_CELLS:
            height //= 2
        height = max(height, min(n, _PATH_ROWS, math.ceil(math.sqrt(8.0 * n))))
    nblocks = -(-n // height)
    checkpoints: list[NDArray[np.float64]] = []  # band of row b·H + H - 1, for the strips b < nblocks - 1
    if nblocks > 1:
        sw.rows(
            (nblocks - 1) * height,
            height,
            lambda r, row: checkpoints.append(row[lo[r] : hi[r] + 1].copy()),
            progress,
            0.6,
        )
    # Step codes of the tallest, widest strip (a recomputed strip never needs more), allocated once.
    dirs = np.empty(height * max(_span(height, m, window), 1), dtype=np.uint8)
    bnd = np.full(m, np.inf)
    out_i = np.empty(n + m - 1, dtype=np.int64)
    out_j = np.empty(n + m - 1, dtype=np.int64)

    def above(b: int) -> NDArray[np.float64]:
        # Row b·H - 1 over all columns (+inf outside its band), the boundary of strip b.
        if b > 0:
            r = b * height - 1
            bnd.fill(np.inf)
            bnd[lo[r] : hi[r] + 1] = checkpoints[b - 1]
        return bnd

    # The last strip with its step codes: its last row gives the end cell.
    b = nblocks - 1
    r0 = b * height
    last_row = np.full(m, np.inf)
    s0 = sw.strip_dirs(
        sw.xt, sw.yrt, r0, n, m, sw.window, above(b), last_row, sw.metric, sw.wdiag, sw.open_begin, dirs, 0
    )
    jend, distance = _end_cell(last_row, int(lo[-1]), int(hi[-1]), n, sw.wdiag, open_end, xs, ys)
    if progress is not None:
        progress(0.6, "distance")
    i, j, k, done = kern.backtrack_strip(r0, n - r0, s0, dirs, n - 1, jend, out_i, out_j, n + m - 2, 0)
    scratch = np.empty(m)
    while not done:
        if progress is not None:
            progress(0.6 + 0.4 * (n - r0) / n, "path")
        b -= 1
        r0, r1 = b * height, (b + 1) * height
        bnd_b = above(b)
        # The path leaves this strip at (r1 - 1, j): columns > j never matter, and only those from the
        # first cell of row r0 - 1 no dearer than the exit are recomputed.
        coff = _first_cheap_column(bnd_b, j, float(checkpoints[b][j - lo[r1 - 1]])) if b > 0 else 0
        ys_part = np.ascontiguousarray(sw.yrt[:, m - 1 - j : m - coff])
        s0 = sw.strip_dirs(
            sw.xt,
            ys_part,
            r0,
            r1,
            j + 1 - coff,
            sw.window,
            bnd_b[coff:],
            scratch,
            sw.metric,
            sw.wdiag,
            sw.open_begin,
            dirs,
            coff,
        )
        i, j, k, done = kern.backtrack_strip(r0, r1 - r0, s0, dirs, i, j, out_i, out_j, k, coff)
    if progress is not None:
        progress(1.0, "path")
    return jend, distance, np.column_stack((out_i[k + 1 :], out_j[k + 1 :]))


def dtw(
    x: ArrayLike,
    y: ArrayLike,
    metric: Metric | str = "manhattan",
    step_pattern: StepPattern | str = "symmetric1",
    window: int | None = None,
    open_begin: bool = False,
    open_end: bool = False,
    return_path: bool = True,
    return_cost_matrix: bool = False,
    *,
    progress: Progress | None = None,
) -> DTWResult:
    """Align ``x`` (query, N samples) to ``y`` (reference, M samples); see the module docstring.

    ``x`` and ``y`` are 1-D or (samples × channels) with the same channel count.  Raises ``ValueError``
    for NaN/inf, mismatched channels, unknown options, or a window too narrow for any path
    (a closed alignment needs ``window >= |N - M|``).  ``progress(fraction, stage)`` is called after each
    strip of rows (stages ``"distance"`` and ``"path"``), useful for 100 000-sample series.
    """
    code, wdiag, window = _check_options(str(metric), str(step_pattern), window)
    xs = as_series("x", x)
    ys = as_series("y", y)
    if xs.shape[1] != ys.shape[1]:
        raise ValueError(f"x has {xs.shape[1]} channels but y has {ys.shape[1]}")
    n, m, c = xs.shape[0], ys.shape[0], xs.shape[1]
    _check_window(n, m, window, bool(open_end))
    # Univariate L1 has the cost inlined into the recurrence loop; everything else fills it per diagonal.
    uni = code == kern.METRIC_MANHATTAN and c == 1
    sw = _Sweep(
        xt=np.ascontiguousarray(xs.T),
        yrt=np.ascontiguousarray(ys[::-1].T),
        n=n,
        m=m,
        window=-1 if window is None else window,
        metric=code,
        wdiag=wdiag,
        open_begin=bool(open_begin),
        strip=kern.strip_uni if uni else kern.strip_gen,
        strip_dirs=kern.strip_uni_dirs if uni else kern.strip_gen_dirs,
    )
    cm: NDArray[np.float64] | None = None
    if return_cost_matrix:
        cm = np.full((n, m), np.inf)
        lo, hi = _band(n, m, window)

        def keep_row(r: int, row: NDArray[np.float64]) -> None:
            cm[r, lo[r] : hi[r] + 1] = row[lo[r] : hi[r] + 1]

        sw.rows(n, 1, keep_row, None, 1.0)
    path: NDArray[np.int64] | None = None
    if return_path:
        jend, distance, path = _path(sw, window, bool(open_end), xs, ys, progress)
    else:
        last_row = sw.rows(n, _STRIP_ROWS, None, progress, 1.0)
        end_lo = 0 if window is None else max(0, n - 1 - window)
        end_hi = m - 1 if window is None else min(m - 1, n - 1 + window)
        jend, distance = _end_cell(last_row, end_lo, end_hi, n, wdiag, bool(open_end), xs, ys)
    return DTWResult(
        distance=distance,
        normalized_distance=_normalized(distance, path, n, jend, wdiag, bool(open_begin)),
        path=path,
        n=n,
        m=m,
        metric=_METRIC_NAMES[code],
        step_pattern=str(step_pattern),
        window=window,
        open_begin=bool(open_begin),
        open_end=bool(open_end),
        end_index=jend,
        cost_matrix=cm,
    )


def dtw_many(
    query: ArrayLike,
    references: Sequence[ArrayLike],
    *,
    metric: Metric | str = "manhattan",
    step_pattern: StepPattern | str = "symmetric1",
    window: int | None | Sequence[int | None] = None,
    open_begin: bool = False,
    open_end: bool = False,
    return_path: bool = True,
    executor: Executor | None = None,
    max_workers: int | None = None,
    progress: Progress | None = None,
) -> list[DTWResult]:
    """Align one ``query`` against many ``references`` (e.g. a session's cycles against a template).

    Route 3: ``dtw`` over a thread pool of ``os.cpu_count()`` workers (the kernels release the GIL), or
    any ``concurrent.futures.Executor`` passed in (a process pool, a Dask client's executor).  Batches
    under 8 M cells of distances or 1 M of paths run in the caller's thread unless a pool or a worker
    count is given.  Results come back in input order.  ``window`` may be one value or one per reference
    (cycles of different lengths need ``window >= |N - M|`` each).
    """
    q = as_series("query", query)
    refs = [as_series(f"references[{k}]", r) for k, r in enumerate(references)]
    if not refs:
        return []
    if window is None or isinstance(window, int | np.integer):
        windows: list[int | None] = [window] * len(refs)
    else:
        windows = list(window)
        if len(windows) != len(refs):
            raise ValueError(f"dtw_many: {len(windows)} windows for {len(refs)} references")
    kw: dict[str, object] = dict(
        metric=metric,
        step_pattern=step_pattern,
        open_begin=open_begin,
        open_end=open_end,
        return_path=return_path,
    )
    for w in windows:  # fail early, in the caller's thread, on bad options
        _check_options(str(metric), str(step_pattern), w)
    cells = sum(q.shape[0] * r.shape[0] for r in refs)
    if executor is None and max_workers is None and cells < _THREADED_CELLS[bool(return_path)]:
        # A few milliseconds at most: progress once, at the end.
        results = [dtw(q, r, window=w, **kw) for r, w in zip(refs, windows, strict=True)]  # type: ignore[arg-type]
        if progress is not None:
            progress(1.0, "dtw")
        return results
    own = executor is None
    workers = max_workers or os.cpu_count() or 1  # not the pool's default, min(32, cores + 4) threads
    ex = executor if executor is not None else ThreadPoolExecutor(max_workers=workers)
    # A few contiguous chunks per worker, not one task per reference: a pool task costs tens of µs, as
    # much as a short alignment.
    n_chunks = min(len(refs), 4 * workers)
    bounds = np.linspace(0, len(refs), n_chunks + 1).round().astype(int)
    try:
        futures = [
            ex.submit(_align_chunk, q, refs[a:b], windows[a:b], kw)
            for a, b in zip(bounds[:-1], bounds[1:], strict=True)
        ]
        results = []
        for f in futures:
            results.extend(f.result())
            if progress is not None:
                progress(len(results) / len(refs), "dtw")
        return results
    finally:
        if own:
            ex.shutdown(wait=True)


def _align_chunk(
    q: NDArray[np.float64],
    refs: Sequence[NDArray[np.float64]],
    windows: Sequence[int | None],
    kw: dict[str, object],
) -> list[DTWResult]:
    # Module level, so that process pools and Dask can pickle it.
    return [dtw(q, r, window=w, **kw) for r, w in zip(refs, windows, strict=True)]  # type: ignore[arg-type]
