"""Short alignments in compiled calls: the register strips over whole rows or a Sakoe–Chiba band.

Distances (``sweep``, with or without a band).  At 300 × 300 the strips themselves take about 30 µs,
and the Python around them in ``core.dtw`` took 70 µs more: validating both series, laying out the
reference for the 10-row strips and again for the rows left over, the row buffer, the unused band
arrays, two kernel calls, the result.  A baseline comparison or a DBA iteration runs hundreds of such
alignments, and since that Python holds the GIL, ``dtw_many`` could not spread them over the cores.
Here the finiteness check, the references, the buffer and its virtual row -1
(``core._start_corner``) and the kernel calls run in one compiled function that releases the GIL;
``core.dtw`` keeps only the argument checks and the result.

Paths (``path_forward``, ``path_follow``).  Up to ``core._VALUES_CELLS`` cells the register kernel
keeps every value (``block`` mode run over whole strips: 0.44 ns/cell at 300 × 300, 8 bytes per cell),
and the path is followed back through them with ``_register_path._follow``'s step rule.  It replaces
the kernel of step codes there (one byte per cell, but 1.8 ns/cell): a 300 × 300 path took 235 µs,
now about 110.

Batches (``sweep_many``, ``path_many``).  ``dtw_many``'s alignments of one query against many short
references run as one compiled loop per chunk of references: no Python per reference but its
result, and no GIL, so each thread runs its chunk alone.  200 cycles of 250-350 samples against a
300-sample template, distances: 12.0 ms on one thread before, 7.9 now (6.2 of them the strips);
paths 24 -> 17 ms on one thread, 20 -> 10 on two (``benchmarks/dtw_batch_bench.py``).

The arithmetic is the kernels' own (``_register_strips``), so the distances and paths are the bits of
the general sweeps of ``core.dtw`` (tests compare them).
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray

from . import _register_strips as regs
from . import _register_wide as wide_strips
from ._kernels import _local_cost
from ._register_path import _follow

ROWS = regs.ROWS
# Wide strips from this many cells on: measured per dtw() call, univariate, narrow against wide: 300²
# 49 against 52 µs, 500² 101 against 100, 1000² 344 against 327 (3 channels: the same crossover).
WIDE_CELLS = 400_000


def plan(n: int, m: int, channels: int, metric: int, symmetric2: bool, banded: bool = False,
         wide_cells: int = WIDE_CELLS) -> tuple[regs.Kernel, int, regs.Kernel, regs.Kernel]:
    """The kernels of ``sweep`` for N rows: ``(wide, wide_rows, main, rest)``, the wide strips'
    kernel and height (0, 0 unless symmetric1 over whole rows with at least ``wide_cells`` cells and a
    whole wide strip of rows), the 10-row strips' kernel and the kernel of the rows left over (0 if
    none are); ``banded``: the kernels that mask each row to its columns."""
    wide, wide_rows = 0, 0
    if (not symmetric2 and not banded and n * m >= wide_cells and wide_strips.supported(channels, symmetric2)
            and n >= wide_strips.rows_for(channels)):
        wide_rows = wide_strips.rows_for(channels)
        wide = wide_strips._compiled(wide_rows // wide_strips.LANES, channels, metric)
    left = n - (n // wide_rows * wide_rows if wide_rows else 0)
    main = regs._compiled(ROWS, channels, metric, symmetric2, "sweep", banded)
    rest = left % ROWS
    return wide, wide_rows, main, (regs._compiled(rest, channels, metric, symmetric2, "sweep", banded)
                                   if rest else 0)


@njit(cache=True, nogil=True)
def _band_bounds(r0: int, nsub: int, rows: int, window: int, m: int) -> NDArray[np.int64]:
    """The first and last column of each row of ``nsub`` strips from row ``r0`` (``regs.sweep``'s
    ``bounds``) for a Sakoe–Chiba band of ``window`` (-1: whole rows, which the kernels do not read)."""
    out = np.empty((nsub, rows, 2), dtype=np.int64)
    if window >= 0:
        for s in range(nsub):
            for r in range(rows):
                i = r0 + s * rows + r
                out[s, r, 0] = max(0, i - window)
                out[s, r, 1] = min(m - 1, i + window)
    return out


@njit(cache=True, nogil=True)
def first_non_finite(a: NDArray[np.float64]) -> int:
    """Flat index of the first NaN or infinite value of ``a`` (C order), or -1."""
    flat = a.ravel()
    for k in range(flat.size):
        if not np.isfinite(flat[k]):
            return k
    return -1


@njit(cache=True, nogil=True)
def sweep(wide: regs.Kernel, wide_rows: int, main: regs.Kernel, rest: regs.Kernel, xs: NDArray[np.float64],
          ys: NDArray[np.float64], open_begin: bool, corner: float, window: int,
          last_row: NDArray[np.float64]) -> int:
    """Accumulated costs of row N-1 into ``last_row`` (M values; +inf outside the band) for ``xs``
    (N × C) against ``ys`` (M × C), both C-contiguous float64, with the kernels of ``plan``: wide strips
    first (if any), then 10-row strips, then one strip of the rows left over.  ``window``: the
    Sakoe–Chiba band (``plan(..., banded=True)``'s kernels), or -1 for whole rows.

    Row -1 is virtual (see ``core._register_start``): zeros over row 0's columns for an open begin,
    else +inf with ``corner`` at column -1.  Returns -1, or, if some sample is not finite, nothing is
    computed and the flat index of the first such sample is returned (``N·C`` added for ``ys``)."""
    n, c = xs.shape
    bad = first_non_finite(xs)
    if bad >= 0:
        return bad
    bad = first_non_finite(ys)
    if bad >= 0:
        return n * c + bad
    _sweep_rows(wide, wide_rows, main, rest, _channels_first(xs), ys, open_begin, corner, window, last_row)
    return -1


@njit(cache=True, nogil=True)
def _channels_first(xs: NDArray[np.float64]) -> NDArray[np.float64]:
    """N × C as the kernels read it: C × N, C-contiguous."""
    n, c = xs.shape
    xt = np.empty((c, n))
    for i in range(n):
        for ch in range(c):
            xt[ch, i] = xs[i, ch]
    return xt


@njit(cache=True, nogil=True)
def _sweep_rows(wide: regs.Kernel, wide_rows: int, main: regs.Kernel, rest: regs.Kernel,
                xt: NDArray[np.float64], ys: NDArray[np.float64], open_begin: bool, corner: float,
                window: int, last_row: NDArray[np.float64]) -> None:
    # sweep without the checks, for the query laid out as the kernels read it (xt: C × N).
    n = xt.shape[1]
    m = ys.shape[0]
    yt = ys.T
    buf = np.full(m + max(ROWS, wide_rows) + 1, np.inf)  # a row_buffer: [0] column -1, [1 + j] column j
    if open_begin:
        buf[:(m if window < 0 else min(m, window + 1)) + 1] = 0.0  # columns -1 .. row 0's last
    else:
        buf[0] = corner
    # No strip resets the padding right of column M-1 that the one before wrote its scratch slot into
    # (regs.sweep does): what a strip reads there only feeds cells right of column M-1, which nothing
    # reads (and a band masks).
    row = 0
    if wide_rows:
        if wide == 0:
            raise ValueError("dtw: no wide kernel for wide strips")
        nsub = n // wide_rows
        regs.invoke(wide, xt, wide_strips.wide_reference(yt, wide_rows), 0, buf, m, 0, nsub, regs._NO_AUX, 0,
                    0, regs._NO_BOUNDS)
        row = nsub * wide_rows
    nsub = (n - row) // ROWS
    if nsub:
        regs.invoke(main, xt, regs.padded_reference(yt, ROWS), 0, buf, m, row, nsub, regs._NO_AUX, 0, 0,
                    _band_bounds(row, nsub, ROWS, window, m))
        row += nsub * ROWS
    if row < n:
        if rest == 0:  # a plan for another N: calling address 0 would take the process down
            raise ValueError("dtw: no kernel for the rows left over (plan made for another length)")
        regs.invoke(rest, xt, regs.padded_reference(yt, n - row), 0, buf, m, row, 1, regs._NO_AUX, 0, 0,
                    _band_bounds(row, 1, n - row, window, m))
    last_row[:] = buf[1:m + 1]


@njit(cache=True, nogil=True)
def _strip_first_row(s: int, n: int) -> int:
    # Strips of 10 rows from row 0; if N is not a multiple of 10, one more ends at row N-1, overlapping
    # the one before: its rows are computed again from the same row above, so they are the same bits.
    return s * ROWS if s < n // ROWS else n - ROWS


@njit(cache=True, nogil=True)
def path_forward(block: regs.Kernel, xs: NDArray[np.float64], ys: NDArray[np.float64],
                 start: NDArray[np.float64], last_row: NDArray[np.float64]
                 ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The forward sweep of a short path over whole rows (N >= 10), every value kept (8 bytes per
    cell): 10-row register strips in ``block`` mode run over all their steps, the first from the
    virtual row -1 ``start`` (a row buffer; see ``core._register_start``), the last ending at row N-1.

    ``xs``/``ys``: N × C and M × C, C-contiguous float64.  Returns ``(values, aboves)``: strip s's values
    ``values[s, 2R + t R + r]`` (row r at step t, column t - r, as ``_register_path._follow`` reads
    them) and the row above it as a row buffer ``aboves[s]``.  Row N-1 goes into ``last_row``."""
    n, c = xs.shape
    m = ys.shape[0]
    xt = np.empty((c, n))  # the kernel reads channels × N
    for i in range(n):
        for ch in range(c):
            xt[ch, i] = xs[i, ch]
    ypad = regs.padded_reference(ys.T, ROWS)
    nstrips = -(-n // ROWS)
    nsteps = m + ROWS - 1
    off = 2 * ROWS
    values = np.empty((nstrips, off + nsteps * ROWS))
    aboves = np.full((nstrips, m + ROWS + 1), np.inf)  # [0] column -1 (+inf below row -1), [1 + j] column j
    aboves[0, :] = start
    for s in range(nstrips):
        first = _strip_first_row(s, n)
        if s:
            r = first - 1 - _strip_first_row(s - 1, n)  # the row above, in the strip before
            for j in range(m):
                aboves[s, 1 + j] = values[s - 1, off + (j + r) * ROWS + r]
        # The register state before step 0 (the C then the P vectors): all +inf, except the diagonal
        # of row 0 at column 0, the corner of the row above.
        values[s, :off] = np.inf
        values[s, ROWS] = aboves[s, 0]
        regs.call_strip(block, xt.ctypes.data, n, ypad.ctypes.data, ypad.shape[1], aboves[s].ctypes.data, m,
                        first, 1, values[s].ctypes.data, 0, nsteps, regs._NO_BOUNDS.ctypes.data)
    r = ROWS - 1
    for j in range(m):
        last_row[j] = values[nstrips - 1, off + (j + r) * ROWS + r]
    return values, aboves


@njit(cache=True, nogil=True)
def path_follow(values: NDArray[np.float64], aboves: NDArray[np.float64], xs: NDArray[np.float64],
                ys: NDArray[np.float64], metric: int, wdiag: float, j: int, out: NDArray[np.int64]) -> int:
    """Follow the path back from its end (N-1, j) through ``path_forward``'s strips to row 0 (the
    step rule of ``_register_path._follow``: diagonal, then (i, j-1), then (i-1, j)); in row 0 the
    virtual row -1 decides where the path begins.  Writes the cells into ``out`` (N + M - 1 rows of
    (i, j)) from its end backwards and returns the row before the first."""
    n = xs.shape[0]
    i, k = n - 1, out.shape[0] - 1
    out_i, out_j = out[:, 0], out[:, 1]
    for s in range(values.shape[0] - 1, -1, -1):
        i, j, k, _ = _follow(values[s], ROWS, 0, _strip_first_row(s, n), aboves[s], 0, 0, xs, ys, metric,
                             wdiag, i, j, out_i, out_j, k)
    return k


@njit(cache=True, nogil=True)
def _end_column(last_row: NDArray[np.float64], n: int, window: int, wdiag: float, open_end: bool) -> int:
    # core._end_cell's choice: column M-1, or for an open end the first minimum (as np.argmin) of the
    # last row over its columns, normalised by N + j + 1 for symmetric2.
    m = last_row.shape[0]
    if not open_end:
        return m - 1
    lo, hi = (0, m - 1) if window < 0 else (max(0, n - 1 - window), min(m - 1, n - 1 + window))
    best, jend = np.inf, lo
    for j in range(lo, hi + 1):
        score = last_row[j] / (n + j + 1.0) if wdiag == 2.0 else last_row[j]
        if score < best or j == lo:
            best, jend = score, j
    return jend


@njit(cache=True, nogil=True)
def _reference_start(xs: NDArray[np.float64], ys: NDArray[np.float64], metric: int, wdiag: float,
                     open_begin: bool) -> tuple[int, float]:
    # A batch reference's status before its sweep (1: a sample is not finite; 2: symmetric2's 2 d(0, 0)
    # overflows, so no virtual row -1 gives row 0) and the corner of the virtual row -1
    # (core._start_corner, the same sum).
    if first_non_finite(ys) >= 0:
        return 1, 0.0
    if open_begin or wdiag != 2.0:
        return 0, 0.0
    d = _local_cost(xs, ys, 0, 0, metric)
    return (0, -d) if np.isfinite(d + d) else (2, 0.0)


@njit(cache=True, nogil=True)
def sweep_many(wides: NDArray[np.int64], wide_rows: NDArray[np.int64], main: regs.Kernel,
               rests: NDArray[np.int64], xs: NDArray[np.float64], ys_all: NDArray[np.float64],
               offsets: NDArray[np.int64], windows: NDArray[np.int64], metric: int, wdiag: float,
               open_begin: bool, open_end: bool, distances: NDArray[np.float64], ends: NDArray[np.int64]
               ) -> NDArray[np.int64]:
    """``sweep`` for one query ``xs`` against references ``ys_all[offsets[r]:offsets[r + 1]]`` (window
    ``windows[r]``, -1 for none; ``wides[r]``, ``wide_rows[r]``, ``rests[r]``: ``plan``'s wide kernel and
    kernel of the rows left over for that length, which differ with and without wide strips)
    in one compiled call without the GIL, so that a thread runs a whole chunk of a batch.

    Fills ``distances[r]`` and ``ends[r]`` (the path's last column: ``core._end_cell``'s choice) and
    returns a status per reference: 0 done; 1 a sample is not finite; 2 row 0 cannot start from a
    virtual row -1 (symmetric2, ``2 d(0, 0)`` overflows); 3 the accumulated cost overflows.  Not 0:
    the caller aligns that reference through ``core.dtw``, which reports it or takes another route."""
    n = xs.shape[0]
    count = offsets.shape[0] - 1
    status = np.zeros(count, dtype=np.int64)
    if first_non_finite(xs) >= 0:
        status[:] = 1
        return status
    xt = _channels_first(xs)
    for r in range(count):
        ys = ys_all[offsets[r]:offsets[r + 1]]
        m = ys.shape[0]
        status[r], corner = _reference_start(xs, ys, metric, wdiag, open_begin)
        if status[r]:
            continue
        last_row = np.empty(m)
        _sweep_rows(wides[r], wide_rows[r], main, rests[r], xt, ys, open_begin, corner, windows[r], last_row)
        jend = _end_column(last_row, n, windows[r], wdiag, open_end)
        distances[r], ends[r] = last_row[jend], jend
        if not np.isfinite(last_row[jend]):
            status[r] = 3
    return status


@njit(cache=True, nogil=True)
def path_many(block: regs.Kernel, xs: NDArray[np.float64], ys_all: NDArray[np.float64],
              offsets: NDArray[np.int64], metric: int, wdiag: float, open_begin: bool, open_end: bool,
              distances: NDArray[np.float64], ends: NDArray[np.int64], out: NDArray[np.int64],
              out_offsets: NDArray[np.int64], firsts: NDArray[np.int64]) -> NDArray[np.int64]:
    """Paths of one query ``xs`` (N >= 10 rows) to references ``ys_all[offsets[r]:offsets[r + 1]]``
    (whole rows, each N·M within ``core._VALUES_CELLS``) through ``path_forward`` and ``path_follow``,
    in one compiled call without the GIL.  Reference r's path is written into
    ``out[out_offsets[r]:out_offsets[r + 1]]`` (N + M - 1 rows) from the end; ``firsts[r]`` is the row of
    its first cell.  Fills ``distances`` and ``ends`` and returns ``sweep_many``'s statuses."""
    n = xs.shape[0]
    count = offsets.shape[0] - 1
    status = np.zeros(count, dtype=np.int64)
    if first_non_finite(xs) >= 0:
        status[:] = 1
        return status
    for r in range(count):
        ys = ys_all[offsets[r]:offsets[r + 1]]
        m = ys.shape[0]
        status[r], corner = _reference_start(xs, ys, metric, wdiag, open_begin)
        if status[r]:
            continue
        start = np.full(m + ROWS + 1, np.inf)  # the virtual row -1 (core._register_start)
        if open_begin:
            start[:m + 1] = 0.0
        else:
            start[0] = corner
        last_row = np.empty(m)
        values, aboves = path_forward(block, xs, ys, start, last_row)
        jend = _end_column(last_row, n, -1, wdiag, open_end)
        distances[r], ends[r] = last_row[jend], jend
        if not np.isfinite(last_row[jend]):
            status[r] = 3
            continue
        k = path_follow(values, aboves, xs, ys, metric, wdiag, jend, out[out_offsets[r]:out_offsets[r + 1]])
        firsts[r] = out_offsets[r] + k + 1
    return status
