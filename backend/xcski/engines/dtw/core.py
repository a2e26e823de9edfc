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

Algorithm and memory.  Nothing of size N×M is allocated unless ``return_cost_matrix=True``.

* Distance (any metric, 1–4 channels): register strips (``_register_strips``), 10 rows held in vector
  registers and swept column by column; symmetric1 without a window takes strips of 4-lane vectors
  first (``_register_wide``; 16 rows, 12 or 8 with more channels): 0.29 ns/cell univariate L1 (the
  floating-point µop rate of this core is the bound; see both modules), 0.38 ns/cell with a ±10 %
  Sakoe–Chiba band, whose edges cost a masked loop over each strip's first and last steps.  Memory
  O(M).  Below 4 M cells the whole sweep is one compiled call (``_whole_rows``; wide strips from
  0.4 M cells without a window): per call 17 µs at 10 × 10, 49 µs at 300 × 300 (was 108); with a
  ±10 % band 40-60 µs at 300 × 300 (was 104).
* More than 4 channels: the rows are cut into strips of 2048; inside a strip the cells are swept by
  anti-diagonals, whose cells are independent, so the compiled inner loop vectorises and its three
  diagonal buffers stay in L2 cache at any N.  Cost proportional to the band, memory O(N + M).
* Path (exact, linear-ish memory): checkpointed strips.  A forward sweep in strips of ``H`` rows keeps
  each strip's last row (its band).  Then, from the last strip back, each strip is recomputed from
  its checkpoint and the path is followed back through it:

  - 1–4 channels (``_register_path``): the register kernel recomputes the strip, keeping the input
    row of each 10-row register strip and its register state every 64 steps; the path is followed by
    re-running the few steps before each path cell from a saved state and comparing its three
    predecessors.  Only columns right of the first cell of the strip's top row that is not dearer than
    the path's exit are recomputed (costs never decrease along a path).  ``H ≈ √(10 N)``, which
    minimises memory: measured peaks 7 MB at N = M = 10 000, 160 MB at 100 000, 47 MB at 100 000
    with a ±10 % band;
  - more channels: the anti-diagonal kernel recomputes the same columns (the same pruning), storing
    a one-byte step code per cell, and the path is back-tracked through the codes.  Memory ≈
    (N/H)·W·8 + H·(H + W) bytes for band width W.

  Cells left of the recomputed columns read +inf, which can only raise costs off the path, so every
  comparison on the path, and the path itself, is the one a full matrix would give.  Small problems
  (≤ 4 MB of step codes) use one strip of step codes and a single sweep; without a window, up to 1 M
  cells and 1-4 channels, the register strips keep every value instead (``_whole_rows``; 8 bytes per
  cell, 4 times faster).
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
from . import _register_strips as regs
from . import _register_wide as wide_strips
from . import _whole_rows as whole_rows
from ._register_path import RegisterBacktrack, first_cheap_column

__all__ = ["DTWResult", "dtw", "dtw_many", "as_series", "METRICS", "STEP_PATTERNS"]

Metric = Literal["manhattan", "euclidean", "sqeuclidean"]
StepPattern = Literal["symmetric1", "symmetric2"]
Progress = Callable[[float, str], None]
_BandRows = tuple[NDArray[np.int64] | None, NDArray[np.int64] | None]

METRICS: dict[str, int] = {
    "manhattan": kern.METRIC_MANHATTAN,
    "cityblock": kern.METRIC_MANHATTAN,
    "l1": kern.METRIC_MANHATTAN,
    "euclidean": kern.METRIC_EUCLIDEAN,
    "sqeuclidean": kern.METRIC_SQEUCLIDEAN,
    "squared_euclidean": kern.METRIC_SQEUCLIDEAN,
}
STEP_PATTERNS: dict[str, float] = {"symmetric1": 1.0, "symmetric2": 2.0}  # diagonal weight

# Paths: one strip (no checkpoints) while its step codes take at most this many bytes.
_DIRECT_CELLS = 4_000_000
# Paths over whole rows (1-4 channels): every value of the register strips kept up to this many cells
# (8 bytes each).
_VALUES_CELLS = 1_000_000
# Distances: strip height; its three diagonal buffers (48 KB) and x slice stay in L2 at any N
# (measured: 256 rows 1.0, 1024 rows 0.75, 2048 rows 0.70 ns/cell at N = 8000).
_STRIP_ROWS = 2048
# Distances of at least this many cells take the wide (4-lane) strips.
_WIDE_CELLS = 4_000_000
# Paths: rows per checkpointed strip (see the module docstring).
_PATH_ROWS = 1024
# dtw_many: batches of fewer cells in all run in the caller's thread, by return_path.  Measured, a 300-sample
# query against cycles of 250-350: 50 distances (4.4 M cells) 2.8 ms inline, 3.2 ms on 2 threads; 200
# distances 11.3 against 9.4 ms.  Paths do 5 times the work per cell, mostly without the GIL.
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
    """Validate a series and return it as a C-contiguous (samples × channels) float64 array.
    ``check_finite=False`` leaves NaN and infinite values to the caller (``_whole_rows`` checks them
    in its compiled sweep; ``require_finite`` names the first one)."""
    arr = np.asarray(a, dtype=np.float64)
    if arr.ndim == 1:
        arr = arr[:, None]
    elif arr.ndim != 2:
        raise ValueError(f"{name}: expected a 1-D series or a 2-D (samples × channels) array, "
                         f"got shape {arr.shape}")
    if arr.shape[0] < 1:
        raise ValueError(f"{name}: the series is empty")
    if arr.shape[1] < 1:
        raise ValueError(f"{name}: the series has no channels")
    if check_finite:
        require_finite(name, arr)
    return np.ascontiguousarray(arr)


def require_finite(name: str, arr: NDArray[np.float64]) -> None:
    """Raise ``ValueError`` naming the first NaN or infinite sample of a (samples × channels) series."""
    if np.isfinite(arr).all():  # the common case, without building the mask twice
        return
    i, k = np.argwhere(~np.isfinite(arr))[0]
    what = "NaN" if np.isnan(arr[i, k]) else "an infinite value"
    raise ValueError(f"{name}: {what} at sample {i}, channel {k} (DTW needs finite values; "
                     "interpolate or trim gaps first)")


def _band(n: int, m: int, window: int | None) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    if window is None:
        return np.zeros(n, dtype=np.int64), np.full(n, m - 1, dtype=np.int64)
    i = np.arange(n, dtype=np.int64)
    lo = np.maximum(0, i - window)
    hi = np.minimum(m - 1, i + window)
    return lo, hi


def _span(height: int, m: int, window: int | None) -> int:
    # Number of anti-diagonals a strip of `height` rows can touch (its step codes: height bytes each).
    return height + m - 1 if window is None else min(height + m - 1, 2 * height + 2 * window - 1)


def _check_options(
    metric: str, step_pattern: str, window: int | None
) -> tuple[int, float, int | None]:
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


def _start_corner(xs: NDArray[np.float64], ys: NDArray[np.float64], code: int, wdiag: float) -> float | None:
    """Column -1 of a virtual row -1 (+inf elsewhere) from which the register recurrence gives a closed
    alignment's row 0 exactly.  Symmetric1: 0, so ``g(0, 0) = d`` and ``g(0, j) = g(0, j-1) + d``.
    Symmetric2: ``-d(0, 0)``, since ``-d + (d + d) = d`` exactly, unless ``2d`` overflows; then None
    (row 0 is left to the anti-diagonal kernel)."""
    if wdiag == 1.0:
        return 0.0
    d = 0.0
    for c in range(xs.shape[1]):  # the kernel's local cost, in the same order
        t = float(xs[0, c]) - float(ys[0, c])
        d = d + (abs(t) if code == kern.METRIC_MANHATTAN else t * t)
    if code == kern.METRIC_EUCLIDEAN:
        d = math.sqrt(d)
    return -d if math.isfinite(d + d) else None


def _register_start(buf: NDArray[np.float64], xs: NDArray[np.float64], ys: NDArray[np.float64], code: int,
                    wdiag: float, open_begin: bool, last: int) -> bool:
    """Fill ``buf`` with a virtual row -1 from which the register recurrence gives row 0 (columns
    0..``last``) exactly: zeros for an open begin, so ``g(0, j) = d + min(0, ...) = d`` (symmetric2:
    ``min(0 + 2d, 0 + d)``); else ``_start_corner``.  False if row 0 must be left to the anti-diagonal
    kernel."""
    buf[:] = np.inf
    if open_begin:
        buf[:last + 2] = 0.0  # columns -1..last; the strips read +inf right of row -1's columns
        return True
    corner = _start_corner(xs, ys, code, wdiag)
    if corner is None:
        return False
    buf[0] = corner
    return True


def _normalized(distance: float, path: NDArray[np.int64] | None, n: int, jend: int, wdiag: float,
                open_begin: bool) -> float:
    """dtw-python's ``normalizedDistance`` for symmetric2, ``distance / len(path)`` for symmetric1 (see
    ``DTWResult``); NaN where it needs a path that was not computed."""
    if wdiag == 2.0:
        if open_begin:
            return distance / (n + jend - int(path[0, 1]) + 1) if path is not None else math.nan
        return distance / (n + jend + 1)
    return distance / len(path) if path is not None else math.nan


def _end_cell(last_row: NDArray[np.float64], lo: int, hi: int, n: int, wdiag: float, open_end: bool,
              xs: NDArray[np.float64], ys: NDArray[np.float64]) -> tuple[int, float]:
    """The path's last column and the distance there, from row N-1's accumulated costs (columns
    ``lo..hi``)."""
    if open_end:
        vals = last_row[lo:hi + 1]
        score = vals / (n + np.arange(lo, hi + 1) + 1.0) if wdiag == 2.0 else vals
        jend = lo + int(np.argmin(score))
    else:
        jend = last_row.shape[0] - 1
    distance = float(last_row[jend])
    if not math.isfinite(distance):
        # Finite samples, and a window that leaves a path (checked by dtw): only float64 overflow of the
        # summed costs gets here, and then no path is better than another.
        span = max(float(np.abs(xs).max()), float(np.abs(ys).max()))
        raise ValueError(f"the accumulated DTW cost overflows float64 (samples up to {span:.3g} in "
                         "magnitude): rescale the series, e.g. to SI units or z-scores")
    return jend, distance


def _check_window(n: int, m: int, window: int | None, open_end: bool) -> None:
    if window is None:
        return
    if n - 1 - window > m - 1:
        raise ValueError(f"window={window} leaves rows without any cell: N={n}, M={m} need window >= {n - m}")
    if not open_end and abs(n - m) > window:
        raise ValueError(f"window={window} excludes the end cell (N-1, M-1): N={n}, M={m} need "
                         f"window >= |N - M| = {abs(n - m)} (or open_end=True)")


def _metric_name(code: int) -> str:
    return "manhattan" if code == kern.METRIC_MANHATTAN else (
        "euclidean" if code == kern.METRIC_EUCLIDEAN else "sqeuclidean")


def _short_distance(xs: NDArray[np.float64], ys: NDArray[np.float64], code: int, wdiag: float,
                    window: int | None, open_begin: bool, open_end: bool, common: dict[str, object],
                    progress: Progress | None) -> DTWResult | None:
    """A short distance (stroke cycles) in one compiled call (``_whole_rows.sweep``), which also checks
    that the samples are finite; None if row 0 cannot start from a virtual row -1."""
    n, m, c = xs.shape[0], ys.shape[0], xs.shape[1]
    corner = 0.0 if open_begin else _start_corner(xs, ys, code, wdiag)
    if corner is None:
        return None
    last_row = np.empty(m)
    kernels = whole_rows.plan(n, m, c, code, wdiag == 2.0, window is not None)
    bad = whole_rows.sweep(*kernels, xs, ys, open_begin, corner, -1 if window is None else window, last_row)
    if bad >= 0:  # a NaN or an infinite value: named here
        require_finite("x", xs)
        require_finite("y", ys)
    lo, hi = (0, m - 1) if window is None else (max(0, n - 1 - window), min(m - 1, n - 1 + window))
    jend, distance = _end_cell(last_row, lo, hi, n, wdiag, open_end, xs, ys)
    if progress is not None:
        progress(1.0, "distance")
    norm = _normalized(distance, None, n, jend, wdiag, open_begin)
    return DTWResult(distance=distance, normalized_distance=norm, path=None, end_index=jend, **common)


def _short_path(xs: NDArray[np.float64], ys: NDArray[np.float64], code: int, wdiag: float, open_begin: bool,
                open_end: bool, common: dict[str, object], progress: Progress | None) -> DTWResult | None:
    """A short path over whole rows (stroke cycles, N >= 10): register strips that keep every value
    (``_whole_rows.path_forward``; 8 bytes per cell, 0.44 ns/cell against 1.8 for the kernel of step
    codes), then the path back through them; None if row 0 cannot start from a virtual row -1."""
    n, m, c = xs.shape[0], ys.shape[0], xs.shape[1]
    start = regs.row_buffer(m)
    if not _register_start(start, xs, ys, code, wdiag, open_begin, m - 1):
        return None
    last_row = np.empty(m)
    block = regs._compiled(regs.ROWS, c, code, wdiag == 2.0, "block", False)
    values, aboves = whole_rows.path_forward(block, xs, ys, start, last_row)
    jend, distance = _end_cell(last_row, 0, m - 1, n, wdiag, open_end, xs, ys)
    out = np.empty((n + m - 1, 2), dtype=np.int64)
    k = whole_rows.path_follow(values, aboves, xs, ys, code, wdiag, jend, out)
    path = out[k + 1:].copy()
    if progress is not None:
        progress(1.0, "path")
    norm = _normalized(distance, path, n, jend, wdiag, open_begin)
    return DTWResult(distance=distance, normalized_distance=norm, path=path, end_index=jend, **common)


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
    xs = as_series("x", x, check_finite=False)
    ys = as_series("y", y, check_finite=False)
    if xs.shape[1] != ys.shape[1]:
        raise ValueError(f"x has {xs.shape[1]} channels but y has {ys.shape[1]}")
    n, m = xs.shape[0], ys.shape[0]
    c = xs.shape[1]
    common = dict(n=n, m=m, metric=_metric_name(code), step_pattern=str(step_pattern), window=window,
                  open_begin=bool(open_begin), open_end=bool(open_end))
    _check_window(n, m, window, bool(open_end))
    short = not return_cost_matrix and regs.supported(c)
    if short and not return_path and n * m < _WIDE_CELLS:
        result = _short_distance(xs, ys, code, wdiag, window, bool(open_begin), bool(open_end), common,
                                 progress)
        if result is not None:
            return result
    require_finite("x", xs)
    require_finite("y", ys)
    if short and window is None and return_path and n >= regs.ROWS and n * m <= _VALUES_CELLS:
        result = _short_path(xs, ys, code, wdiag, bool(open_begin), bool(open_end), common, progress)
        if result is not None:
            return result
    lo, hi = _band(n, m, window)

    xt = np.ascontiguousarray(xs.T)  # channels × N
    yrt = np.ascontiguousarray(ys[::-1].T)  # channels × M, reversed: read forwards along anti-diagonals
    wk = -1 if window is None else window
    ob = bool(open_begin)
    cm: NDArray[np.float64] | None = None
    if return_cost_matrix:
        # Asked for explicitly: the plain row sweep fills the N×M matrix (+inf outside the band).
        cm = np.full((n, m), np.inf)
        kern.forward(xs, ys, lo, hi, code, wdiag, ob, n, np.empty(0), np.zeros(1, dtype=np.int64),
                     np.empty(int(hi[-1] - lo[-1] + 1)), cm, True)
    last_row = np.full(m, np.inf)
    if code == kern.METRIC_MANHATTAN and c == 1:
        strip, strip_dirs = kern.strip_uni, kern.strip_uni_dirs
    elif code == kern.METRIC_MANHATTAN and c in (2, 3):
        strip, strip_dirs = kern.strip_c3, kern.strip_c3_dirs
        if c == 2:
            xt = np.vstack((xt, np.zeros((1, n))))
            yrt = np.vstack((yrt, np.zeros((1, m))))
    else:
        strip, strip_dirs = kern.strip_gen, kern.strip_gen_dirs

    registers = regs.supported(c)
    # The register kernels take the channels as they are (no zero channel) and y forwards.
    xreg = np.ascontiguousarray(xs.T)
    yfwd = np.ascontiguousarray(ys.T)
    ypad = regs.padded_reference(yfwd) if registers else yrt
    ypads: dict[int, NDArray[np.float64]] = {}  # for the last rows short of a whole register strip
    # Bands take the masked register kernel; whole rows the plain one (no mask loops: 0.32 ns/cell).
    band: _BandRows = (None, None) if window is None else (lo, hi)
    # Whole-row symmetric1 distances: strips of 4-lane vectors first (``_register_wide``; 16 rows
    # univariate, 0.29 instead of 0.32 ns/cell), the rows left over in 10-row strips.  Not for short
    # series: there the 5-8 % saved is less than the reference layout and the extra strips cost.
    wide = (registers and window is None and not return_path and n * m >= _WIDE_CELLS
            and wide_strips.supported(c, wdiag == 2.0) and n > wide_strips.ROWS)
    wide_rows = wide_strips.rows_for(c) if wide else 0
    ywide = wide_strips.wide_reference(yfwd, wide_rows) if wide else None

    def sweep(height: int, save: list[NDArray[np.float64]] | None) -> None:
        # Strips are chained from Python (a few µs each): compiled into one function, LLVM inlines the
        # strip into the loop over strips and stops vectorising it.
        a = np.full(m, np.inf)
        b = np.empty(m)
        buf = (wide_strips.row_buffer(m, max(wide_rows, regs.ROWS)) if wide else regs.row_buffer(m)
               ) if registers else a
        for r0 in range(0, n, height):
            r1 = min(n, r0 + height)
            if not registers:
                b.fill(np.inf)
                strip(xt, yrt, r0, r1, m, wk, a, b, code, wdiag, ob)
                a, b = b, a
            else:
                # Register strips (``_register_strips``) advance ``buf`` in place, the rows short of a
                # whole strip with a strip of their own height.  Row 0 too, from a virtual row above
                # (see _register_start), else by the anti-diagonal kernel: the same values either way.
                row = buf[1:m + 1]
                ra = r0
                if r0 == 0 and not _register_start(buf, xs, ys, code, wdiag, ob, int(hi[0])):
                    b.fill(np.inf)
                    strip(xt, yrt, 0, 1, m, wk, row, b, code, wdiag, ob)
                    row[:] = b
                    buf[0] = np.inf
                    ra = 1
                if ywide is not None:
                    ra += wide_strips.sweep(xreg, ywide, ra, r1 - ra, buf, code, wide_rows)
                ra += regs.sweep(xreg, ypad, ra, r1 - ra, buf, code, wdiag == 2.0, *band)
                if ra < r1:
                    rest = r1 - ra
                    if rest not in ypads:
                        ypads[rest] = regs.padded_reference(yfwd, rest)
                    regs.sweep(xreg, ypads[rest], ra, rest, buf, code, wdiag == 2.0, *band, rest)
                a = row
            if progress is not None:
                # Share of the bar: the back-tracking pass is up to about half the work.
                progress(r1 / n * (0.6 if return_path else 1.0), "distance")
            if save is not None and r1 < n:
                save.append(a[lo[r1 - 1]:hi[r1 - 1] + 1].copy())  # band of row r1 - 1 only
        last_row[:] = a

    if not return_path:
        if wide:
            sweep(_STRIP_ROWS - _STRIP_ROWS % wide_rows, None)  # whole wide strips per progress step
        else:
            sweep(regs.whole_strips(_STRIP_ROWS) if registers else _STRIP_ROWS, None)
    else:
        single = n * _span(n, m, window) <= _DIRECT_CELLS
        if single:
            height = n
        elif registers:
            # Memory: N/H checkpoint rows plus H/10 strip input rows (and a quarter of that in register
            # states) for the strip being followed, each of M doubles: least for H ≈ √(10 N) (peaks
            # measured 7 MB at N = M = 10 000, 158 MB at 100 000).  The recomputed cells hardly
            # depend on H.
            height = regs.whole_strips(min(n, _PATH_ROWS, int(math.ceil(math.sqrt(10.0 * n)))))
        else:
            # Tall strips vectorise better (fewer, longer anti-diagonals); √(8N) minimises memory.  Take
            # 1024 rows unless their step codes would exceed 128 MB.
            height = min(n, _PATH_ROWS)
            while height > 16 and height * _span(height, m, window) > 128 * 2**20:
                height //= 2
            height = max(height, min(n, _PATH_ROWS, int(math.ceil(math.sqrt(8.0 * n)))))
        nblocks = -(-n // height)
        if single:
            dirs = np.empty(height * max(_span(height, m, window), 1), dtype=np.uint8)
            s0 = strip_dirs(xt, yrt, 0, n, m, wk, np.empty(0), last_row, code, wdiag, ob, dirs, 0)
        else:
            checkpoints: list[NDArray[np.float64]] = []
            sweep(height, checkpoints)

    jend, distance = _end_cell(last_row, int(lo[-1]), int(hi[-1]), n, wdiag, bool(open_end), xs, ys)

    path: NDArray[np.int64] | None = None
    if progress is not None and (single or not return_path):
        progress(1.0, "path" if return_path else "distance")
    if return_path:
        out_i = np.empty(n + m - 1, dtype=np.int64)
        out_j = np.empty(n + m - 1, dtype=np.int64)
        i, j, k = n - 1, jend, n + m - 2
        if single:
            i, j, k, _ = kern.backtrack_strip(0, n, s0, dirs, i, j, out_i, out_j, k, 0)
        else:
            bnd = np.empty(m)
            scratch = np.empty(m)
            # Step codes of the tallest, widest strip (a recomputed strip never needs more): allocated
            # once, so growing it cannot hold two copies at the same time.
            if registers:
                # Register strips: no step codes; see ``_register_path``.  Step codes only for the head
                # rows of a strip (row 0 and the rows short of whole register strips: at most 10).
                width = m if window is None else min(m, height + 2 * window + 1)
                back = RegisterBacktrack(xs, xreg, ypad, ys, height, width, lo, hi, code, wdiag,
                                         window is not None)
                dirs = np.empty(2 * regs.ROWS * (2 * regs.ROWS + m), dtype=np.uint8)
            else:
                dirs = np.empty(height * max(_span(height, m, window), 1), dtype=np.uint8)

            def exit_cost(b: int, r1: int, j: int) -> float:
                # The forward sweep's cost of the cell where the path leaves strip b.
                return float(last_row[j] if r1 == n else checkpoints[b][j - lo[r1 - 1]])

            for b in range(nblocks - 1, -1, -1):
                r0, r1 = b * height, min(n, (b + 1) * height)
                if b > 0:
                    r = r0 - 1
                    bnd.fill(np.inf)
                    bnd[lo[r]:hi[r] + 1] = checkpoints[b - 1]
                if registers:
                    head = regs.head_end(r0, r1)
                    if head < r1:
                        above = bnd
                        if head > r0:  # the head rows' last row, over the columns the path can reach
                            scratch.fill(np.inf)
                            strip(xt, yrt, r0, head, j + 1, wk, bnd, scratch, code, wdiag, ob)
                            above = scratch
                        i, j, k = back.strips(head, r1, above, exit_cost(b, r1, j), i, j, out_i, out_j, k)
                    done = False
                    if head > r0:
                        ys_part = np.ascontiguousarray(yrt[:, m - 1 - j:m])
                        s0 = strip_dirs(xt, ys_part, r0, head, j + 1, wk, bnd, scratch, code, wdiag, ob,
                                        dirs, 0)
                        i, j, k, done = kern.backtrack_strip(r0, head - r0, s0, dirs, i, j, out_i, out_j, k,
                                                             0)
                else:
                    # The path leaves this strip at (r1 - 1, j), so columns > j never matter, and it
                    # enters it right of the first cell of row r0 - 1 no dearer than its exit: only
                    # those columns are recomputed (the pruning of _register_path.first_cheap_column).
                    coff = first_cheap_column(bnd, j, exit_cost(b, r1, j)) if b > 0 else 0
                    mcols = j + 1 - coff
                    ys_part = np.ascontiguousarray(yrt[:, m - 1 - j:m - coff])
                    s0 = strip_dirs(xt, ys_part, r0, r1, mcols, wk, bnd[coff:], scratch, code, wdiag, ob,
                                    dirs, coff)
                    i, j, k, done = kern.backtrack_strip(r0, r1 - r0, s0, dirs, i, j, out_i, out_j, k, coff)
                if progress is not None:
                    progress(0.6 + 0.4 * (n - r0) / n, "path")
                if done:
                    break
        path = np.column_stack((out_i[k + 1:], out_j[k + 1:]))

    norm = _normalized(distance, path, n, jend, wdiag, bool(open_begin))
    return DTWResult(distance=distance, normalized_distance=norm, path=path, end_index=jend,
                     cost_matrix=cm, **common)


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

    Runs on all cores: the compiled kernels release the GIL, so by default a thread pool of
    ``os.cpu_count()`` workers is used (except for batches too small to gain from it, under 8 M cells
    of distances or 1 M of paths: they run in the caller's thread); any ``concurrent.futures.Executor`` may
    be passed instead (a process pool, a Dask client's executor).  Results come back in input order.
    ``window`` may be one value or one per reference (cycles of different lengths need
    ``window >= |N - M|`` each).
    """
    q = as_series("query", query)
    refs = [as_series(f"references[{k}]", r) for k, r in enumerate(references)]
    if not refs:
        return []
    if window is None or isinstance(window, int | np.integer):
        windows: list[int | None] = [window] * len(refs)  # type: ignore[list-item]
    else:
        windows = list(window)
        if len(windows) != len(refs):
            raise ValueError(f"dtw_many: {len(windows)} windows for {len(refs)} references")
    kw = dict(metric=metric, step_pattern=step_pattern, open_begin=open_begin, open_end=open_end,
              return_path=return_path)
    # Fail early (and in the caller's thread) on bad options.
    for w in windows:
        _check_options(str(metric), str(step_pattern), w)
    cells = sum(q.shape[0] * r.shape[0] for r in refs)
    if executor is None and max_workers is None and cells < _THREADED_CELLS[bool(return_path)]:
        # Less than starting a pool of threads gains (it costs about 0.8 ms): in the caller's thread.
        short = (_short_paths if return_path else _short_distances)(q, refs, windows, kw)
        if short is not None:
            if progress is not None:
                progress(1.0, "dtw")
            return short
        results = []
        for k, (r, w) in enumerate(zip(refs, windows, strict=True)):
            results.append(dtw(q, r, window=w, **kw))
            if progress is not None:
                progress((k + 1) / len(refs), "dtw")
        return results
    own = executor is None
    workers = max_workers or os.cpu_count() or 1  # not the pool's default, min(32, cores + 4) threads
    ex = executor if executor is not None else ThreadPoolExecutor(max_workers=workers)
    # A few contiguous chunks per worker, not one task per reference: a pool task costs tens of µs,
    # as much as a short alignment (200 cycles of 300 samples: 67 -> 54 ms with paths on one worker).
    n_chunks = min(len(refs), 4 * workers)
    bounds = np.linspace(0, len(refs), n_chunks + 1).round().astype(int)
    try:
        futures = [ex.submit(_align_chunk, q, refs[a:b], windows[a:b], kw)
                   for a, b in zip(bounds[:-1], bounds[1:], strict=True)]
        results: list[DTWResult] = []
        for f in futures:
            results.extend(f.result())
            if progress is not None:
                progress(len(results) / len(refs), "dtw")
        return results
    finally:
        if own:
            ex.shutdown(wait=True)


def _align_chunk(q: NDArray[np.float64], refs: Sequence[NDArray[np.float64]], windows: Sequence[int | None],
                 kw: dict[str, object]) -> list[DTWResult]:
    # Module level, so that process pools and Dask can pickle it.
    short = (_short_paths if kw["return_path"] else _short_distances)(q, refs, windows, kw)
    if short is not None:
        return short
    return [dtw(q, r, window=w, **kw) for r, w in zip(refs, windows, strict=True)]  # type: ignore[arg-type]


def _short_paths(q: NDArray[np.float64], refs: Sequence[NDArray[np.float64]],
                 windows: Sequence[int | None], kw: dict[str, object]) -> list[DTWResult] | None:
    """Paths of ``q`` (at least 10 samples) to short references (N·M within ``_VALUES_CELLS``, no
    window) in one compiled call (``_whole_rows.path_many``); None where that does not apply.  As
    ``_short_distances``, a reference the call cannot finish goes through ``dtw``."""
    code, wdiag, _ = _check_options(str(kw["metric"]), str(kw["step_pattern"]), None)
    n, c = q.shape
    if (not refs or n < regs.ROWS or not regs.supported(c) or any(w is not None for w in windows)
            or any(r.shape[1] != c or n * r.shape[0] > _VALUES_CELLS for r in refs)):
        return None
    open_begin, open_end = bool(kw["open_begin"]), bool(kw["open_end"])
    lengths = np.array([r.shape[0] for r in refs], dtype=np.int64)
    offsets = np.concatenate(([0], np.cumsum(lengths)))
    out_offsets = np.concatenate(([0], np.cumsum(n + lengths - 1)))
    out = np.empty((int(out_offsets[-1]), 2), dtype=np.int64)
    distances, ends = np.empty(len(refs)), np.empty(len(refs), dtype=np.int64)
    firsts = np.empty(len(refs), dtype=np.int64)
    block = regs._compiled(regs.ROWS, c, code, wdiag == 2.0, "block", False)
    status = whole_rows.path_many(block, np.ascontiguousarray(q), np.ascontiguousarray(np.concatenate(refs)),
                                  offsets, code, wdiag, open_begin, open_end, distances, ends, out,
                                  out_offsets, firsts)
    name, pattern = _metric_name(code), str(kw["step_pattern"])
    results: list[DTWResult] = []
    for k, r in enumerate(refs):
        if status[k]:
            results.append(dtw(q, r, **kw))  # type: ignore[arg-type]
            continue
        d, jend, path = float(distances[k]), int(ends[k]), out[firsts[k]:out_offsets[k + 1]]
        norm = _normalized(d, path, n, jend, wdiag, open_begin)
        results.append(DTWResult(distance=d, normalized_distance=norm, path=path, n=n, m=int(r.shape[0]),
                                 metric=name, step_pattern=pattern, window=None, open_begin=open_begin,
                                 open_end=open_end, end_index=jend))
    return results


def _short_distances(q: NDArray[np.float64], refs: Sequence[NDArray[np.float64]],
                     windows: Sequence[int | None], kw: dict[str, object]) -> list[DTWResult] | None:
    """Distances of ``q`` to short references (each under 4 M cells; all with a window or none) in one
    compiled call (``_whole_rows.sweep_many``): no Python per reference but the result, and no GIL, so
    a thread runs a whole chunk.  None where that does not apply (``dtw`` then aligns each).  A
    reference the compiled call cannot finish (a NaN, an overflow) goes through ``dtw``, which says
    what is wrong or takes its general route."""
    code, wdiag, _ = _check_options(str(kw["metric"]), str(kw["step_pattern"]), None)
    n, c = q.shape
    banded = windows[0] is not None if windows else False
    if (kw["return_path"] or not refs or not regs.supported(c) or any(r.shape[1] != c for r in refs)
            or any((w is not None) != banded for w in windows)
            or any(n * r.shape[0] >= _WIDE_CELLS for r in refs)):
        return None
    open_begin, open_end = bool(kw["open_begin"]), bool(kw["open_end"])
    for r, w in zip(refs, windows, strict=True):  # the options were checked by dtw_many
        _check_window(n, r.shape[0], w, open_end)
    plans = [whole_rows.plan(n, r.shape[0], c, code, wdiag == 2.0, banded) for r in refs]
    lengths = np.array([r.shape[0] for r in refs], dtype=np.int64)
    offsets = np.concatenate(([0], np.cumsum(lengths)))
    distances = np.empty(len(refs))
    ends = np.empty(len(refs), dtype=np.int64)
    wides, wide_rows, _, rests = (np.array(column, dtype=np.int64) for column in zip(*plans, strict=True))
    bands = np.array([-1 if w is None else int(w) for w in windows], dtype=np.int64)
    status = whole_rows.sweep_many(wides, wide_rows, plans[0][2], rests, np.ascontiguousarray(q),
                                   np.ascontiguousarray(np.concatenate(refs)), offsets, bands, code, wdiag,
                                   open_begin, open_end, distances, ends)
    name, pattern = _metric_name(code), str(kw["step_pattern"])
    out: list[DTWResult] = []
    for k, (r, w) in enumerate(zip(refs, windows, strict=True)):
        if status[k]:
            out.append(dtw(q, r, window=w, **kw))  # type: ignore[arg-type]
            continue
        d, jend = float(distances[k]), int(ends[k])
        out.append(DTWResult(distance=d, normalized_distance=_normalized(d, None, n, jend, wdiag, open_begin),
                             path=None, n=n, m=int(r.shape[0]), metric=name, step_pattern=pattern,
                             window=None if w is None else int(w), open_begin=open_begin, open_end=open_end,
                             end_index=jend))
    return out
