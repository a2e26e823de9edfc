"""Compiled DTW strips: the one kernel family (numba, ``cache=True``, ``nogil=True`` so threads overlap).

Recurrence (thesis §4.1, Sakoe & Chiba 1978; step patterns as in Giorgino's ``dtw`` package, J. Stat.
Softw. 31(7), 2009):

* symmetric1: ``g(i, j) = d(i, j) + min(g(i-1, j-1), g(i, j-1), g(i-1, j))``
* symmetric2: ``g(i, j) = min(g(i-1, j-1) + 2 d(i, j), g(i, j-1) + d(i, j), g(i-1, j) + d(i, j))``

with ``g(0, 0) = d(0, 0)``; ``g = +inf`` outside the matrix and outside the Sakoe–Chiba band.  Each
candidate is one rounded addition and ``min`` is exact, so any visiting order gives the same bits.  The
candidates are compared in the order diagonal, (i, j-1), (i-1, j), a later one winning only if it is
*strictly* smaller: dtw-python's first-minimum rule (its ``computeCM`` scans the steps in that order), so
step codes, and paths, coincide with dtw-python's.

Strips.  Rows ``r0..r1-1`` are swept by anti-diagonals ``s = i' + j`` (``i' = i - r0``).  Cells of one
anti-diagonal depend only on the two before it, so the inner loop has no loop-carried dependency and
LLVM vectorises it (AVX2 ``vminpd``); its three diagonal buffers (H + 2 doubles) stay in cache at any M.
A row-by-row loop waits on the ``min -> add`` chain of each row instead (1.9–2.2 ns/cell in the research
notes, /work/shared/notes/dtw.md §3).
A strip reads row ``r0 - 1`` (``bnd``) and writes row ``r1 - 1`` (``out_row``), so strips chain into a
full sweep and the rows between strips are the checkpoints of the exact path.

Layout: ``xt`` is x transposed (channels × N); ``yrt`` is y reversed and transposed
(``yrt[c, M-1-j] = y[j, c]``), so both are read forwards along an anti-diagonal.  The three diagonals
live in one buffer ``g`` of 3 (H + 2) doubles at offsets ``o2, o1, o0`` (anti-diagonals s-2, s-1, s),
rotated as integers; in each, index ``k + 1`` holds cell ``i' = k`` and index 0 the boundary row ``r0 - 1``.

The fixed cost of an anti-diagonal is what matters at small N (2N diagonals of at most N cells; a
band of width w has diagonals of about w cells at any N), so the diagonal loop creates no array: a
slice, an array rebound (``d2, d1, d0 = d1, d0, d2``) or an array passed to an inlined helper that
branches costs numba reference-count calls (atomic, ~10 per diagonal), which took 60 % of a 300-sample
banded distance.  The inner loops index with ``uint64`` offsets: numba wraps a negative *signed* index
(``i < 0 -> i + len``), a select that LLVM cannot drop from ``offset + k`` and that kept the loop
scalar.  Measured per cell, univariate L1 distance strips on the shared 2-vCPU machine (issue 17, same
process, before → after): N = 300 1.87 → 0.99 ns, its 10 % band 4.7 → 1.7 ns; N = 1000 band 2.0 → 0.85
ns; N = 10 000 unchanged (0.93 ns, band 0.73 ns).

Variants: univariate L1 (the cost inlined into the recurrence loop) and any cost (the local costs of a
diagonal filled channel by channel first, summed in channel order from 0.0 as scipy's ``cdist`` does);
each with or without step codes.  They are separate functions on purpose: with two inner loops behind a
flag in one function LLVM vectorised neither (measured 3–7 ns/cell instead of 0.7).

Step codes (one byte per cell, anti-diagonal-major: cell ``(i', j)`` at ``(i' + j - coff - s0) * H + i'``):
0 diagonal, 1 from (i, j-1), 2 from (i-1, j), 3 path start.
"""

from __future__ import annotations

import numpy as np
from numba import njit

STEP_DIAG = 0
STEP_LEFT = 1
STEP_UP = 2
STEP_START = 3

METRIC_MANHATTAN = 0
METRIC_EUCLIDEAN = 1
METRIC_SQEUCLIDEAN = 2


@njit(cache=True, nogil=True, inline="always")
def _diag_uni(
    g: np.ndarray,
    o2: int,
    o1: int,
    o0: int,
    x: np.ndarray,
    xo: int,
    y: np.ndarray,
    yo: int,
    wdiag: float,
    cnt: int,
) -> None:
    # Cells k = 0..cnt-1 of one anti-diagonal: g[o0 + k] from g[o2 + k] (i-1, j-1), g[o1 + k + 1]
    # (i, j-1), g[o1 + k] (i-1, j) and the cost |x[xo + k] - y[yo + k]|.  Unsigned offsets (see the
    # module docstring): with signed ones numba's negative-index wraparound keeps LLVM from vectorising.
    u2, u1, u1b, u0 = np.uint64(o2), np.uint64(o1), np.uint64(o1 + 1), np.uint64(o0)
    ux, uy = np.uint64(xo), np.uint64(yo)
    for k in range(np.uint64(max(cnt, 0))):
        d = abs(x[ux + k] - y[uy + k])
        a = g[u2 + k] + wdiag * d
        b = g[u1b + k] + d
        e = g[u1 + k] + d
        a = b if b < a else a
        a = e if e < a else a
        g[u0 + k] = a


@njit(cache=True, nogil=True, inline="always")
def _diag_uni_dirs(
    g: np.ndarray,
    o2: int,
    o1: int,
    o0: int,
    x: np.ndarray,
    xo: int,
    y: np.ndarray,
    yo: int,
    dirs: np.ndarray,
    do: int,
    wdiag: float,
    cnt: int,
) -> None:
    # _diag_uni storing each cell's step code at dirs[do + k].
    u2, u1, u1b, u0 = np.uint64(o2), np.uint64(o1), np.uint64(o1 + 1), np.uint64(o0)
    ux, uy, ud = np.uint64(xo), np.uint64(yo), np.uint64(do)
    for k in range(np.uint64(max(cnt, 0))):
        d = abs(x[ux + k] - y[uy + k])
        a = g[u2 + k] + wdiag * d
        b = g[u1b + k] + d
        e = g[u1 + k] + d
        c = np.uint8(STEP_DIAG)
        if b < a:
            a = b
            c = np.uint8(STEP_LEFT)
        if e < a:
            a = e
            c = np.uint8(STEP_UP)
        g[u0 + k] = a
        dirs[ud + k] = c


@njit(cache=True, nogil=True, inline="always")
def _fill_cost(
    xt: np.ndarray, yrt: np.ndarray, xo: int, yo: int, dv: np.ndarray, metric: int, cnt: int
) -> None:
    # dv[k] = cost of x[xo + k] against yr[yo + k].  Channels accumulated in index order from 0.0, as
    # scipy's cdist does, so costs are reproducible.
    n = np.uint64(max(cnt, 0))
    ux, uy = np.uint64(xo), np.uint64(yo)
    for k in range(n):
        dv[k] = 0.0
    for c in range(xt.shape[0]):
        if metric == METRIC_MANHATTAN:
            for k in range(n):
                dv[k] += abs(xt[c, ux + k] - yrt[c, uy + k])
        else:
            for k in range(n):
                t = xt[c, ux + k] - yrt[c, uy + k]
                dv[k] += t * t
    if metric == METRIC_EUCLIDEAN:
        for k in range(n):
            dv[k] = np.sqrt(dv[k])


@njit(cache=True, nogil=True, inline="always")
def _diag_cost(dv: np.ndarray, g: np.ndarray, o2: int, o1: int, o0: int, wdiag: float, cnt: int) -> None:
    # _diag_uni with the local costs of the diagonal in dv.
    u2, u1, u1b, u0 = np.uint64(o2), np.uint64(o1), np.uint64(o1 + 1), np.uint64(o0)
    for k in range(np.uint64(max(cnt, 0))):
        d = dv[k]
        a = g[u2 + k] + wdiag * d
        b = g[u1b + k] + d
        e = g[u1 + k] + d
        a = b if b < a else a
        a = e if e < a else a
        g[u0 + k] = a


@njit(cache=True, nogil=True, inline="always")
def _diag_cost_dirs(
    dv: np.ndarray,
    g: np.ndarray,
    o2: int,
    o1: int,
    o0: int,
    dirs: np.ndarray,
    do: int,
    wdiag: float,
    cnt: int,
) -> None:
    u2, u1, u1b, u0 = np.uint64(o2), np.uint64(o1), np.uint64(o1 + 1), np.uint64(o0)
    ud = np.uint64(do)
    for k in range(np.uint64(max(cnt, 0))):
        d = dv[k]
        a = g[u2 + k] + wdiag * d
        b = g[u1b + k] + d
        e = g[u1 + k] + d
        c = np.uint8(STEP_DIAG)
        if b < a:
            a = b
            c = np.uint8(STEP_LEFT)
        if e < a:
            a = e
            c = np.uint8(STEP_UP)
        g[u0 + k] = a
        dirs[ud + k] = c


@njit(cache=True, nogil=True, inline="always")
def _strip_range(r0: int, r1: int, mcols: int, window: int) -> tuple[int, int]:
    # First and last anti-diagonal of the strip (``window < 0``: no band).
    h = r1 - r0
    if window < 0:
        return 0, h - 1 + mcols - 1
    return max(0, r0 - window), h - 1 + min(mcols - 1, r1 - 1 + window)


@njit(cache=True, nogil=True, inline="always")
def _diag_range(s: int, r0: int, h: int, mcols: int, window: int) -> tuple[int, int]:
    # Rows i' of anti-diagonal s inside the strip, the matrix and the band |i - j| <= w.
    ilo = max(0, s - (mcols - 1))
    ihi = min(h - 1, s)
    if window >= 0:
        ilo = max(ilo, (s - r0 - window + 1) >> 1)  # ceil((s - r0 - w) / 2); >> floors, also below 0
        ihi = min(ihi, (s - r0 + window) >> 1)
    return ilo, ihi


@njit(cache=True, nogil=True)
def strip_uni(
    xt: np.ndarray,
    yrt: np.ndarray,
    r0: int,
    r1: int,
    mcols: int,
    window: int,
    bnd: np.ndarray,
    out_row: np.ndarray,
    metric: int,
    wdiag: float,
    open_begin: bool,
) -> int:
    """Sweep rows ``r0..r1-1`` over columns ``0..mcols-1`` (``window < 0``: no band), univariate L1.

    ``bnd[j]``: accumulated cost of row ``r0 - 1`` (+inf outside its band; unused for ``r0 = 0``);
    ``out_row[j]`` receives row ``r1 - 1`` for the columns of its band (the caller pre-fills +inf).
    Returns the first anti-diagonal ``s0``.  Row 0 starts a path at column 0, or at any column with
    ``open_begin`` (dtw-python prepends a zero row)."""
    h = r1 - r0
    m = yrt.shape[1]
    ln = h + 2
    g = np.full(3 * ln, np.inf)  # diagonals s-2, s-1, s at offsets o2, o1, o0 (rotated, never copied)
    o2, o1, o0 = 0, ln, 2 * ln
    x0 = xt[0]
    y0 = yrt[0]
    s0, s1 = _strip_range(r0, r1, mcols, window)
    for s in range(s0, s1 + 1):
        ilo, ihi = _diag_range(s, r0, h, mcols, window)
        if ilo == 0:  # boundary row r0 - 1: (-1, s) is the "up" neighbour of (0, s), (-1, s - 1) its diagonal
            g[o1] = bnd[s] if r0 > 0 and s < m else np.inf
            g[o2] = bnd[s - 1] if r0 > 0 and s >= 1 else np.inf
        else:
            g[o0 + ilo] = np.inf  # left of the band: its cell reads +inf next diagonal
        cnt = ihi - ilo + 1  # 0 on odd anti-diagonals of a zero-width band: then only the sentinels move
        _diag_uni(g, o2 + ilo, o1 + ilo, o0 + ilo + 1, x0, r0 + ilo, y0, m - 1 - s + ilo, wdiag, cnt)
        if r0 == 0 and ilo == 0 and (open_begin or s == 0):
            g[o0 + 1] = abs(x0[0] - y0[m - 1 - s])  # path start
        g[o0 + ihi + 2] = np.inf  # below the band's end: +inf for the next diagonal (ihi + 2 <= h + 1)
        if ihi == h - 1:
            out_row[s - (h - 1)] = g[o0 + h]
        o2, o1, o0 = o1, o0, o2
    return s0


@njit(cache=True, nogil=True)
def strip_uni_dirs(
    xt: np.ndarray,
    yrt: np.ndarray,
    r0: int,
    r1: int,
    mcols: int,
    window: int,
    bnd: np.ndarray,
    out_row: np.ndarray,
    metric: int,
    wdiag: float,
    open_begin: bool,
    dirs: np.ndarray,
    coff: int,
) -> int:
    """``strip_uni`` storing step codes; ``yrt`` and ``bnd`` start at column ``coff`` (a strip recomputed
    on columns ``coff..coff+mcols-1`` only: the band is shifted by ``coff``)."""
    h = r1 - r0
    m = yrt.shape[1]
    ln = h + 2
    g = np.full(3 * ln, np.inf)
    o2, o1, o0 = 0, ln, 2 * ln
    x0 = xt[0]
    y0 = yrt[0]
    s0, s1 = _strip_range(r0 - coff, r1 - coff, mcols, window)
    for s in range(s0, s1 + 1):
        ilo, ihi = _diag_range(s, r0 - coff, h, mcols, window)
        if ilo == 0:  # boundary row r0 - 1: (-1, s) is the "up" neighbour of (0, s), (-1, s - 1) its diagonal
            g[o1] = bnd[s] if r0 > 0 and s < m else np.inf
            g[o2] = bnd[s - 1] if r0 > 0 and s >= 1 else np.inf
        else:
            g[o0 + ilo] = np.inf  # left of the band: its cell reads +inf next diagonal
        do = (s - s0) * h
        cnt = ihi - ilo + 1
        _diag_uni_dirs(
            g, o2 + ilo, o1 + ilo, o0 + ilo + 1, x0, r0 + ilo, y0, m - 1 - s + ilo, dirs, do + ilo, wdiag, cnt
        )
        if r0 == 0 and ilo == 0 and (open_begin or s == 0):
            g[o0 + 1] = abs(x0[0] - y0[m - 1 - s])
            dirs[do] = np.uint8(STEP_START)
        g[o0 + ihi + 2] = np.inf  # below the band's end: +inf for the next diagonal (ihi + 2 <= h + 1)
        if ihi == h - 1:
            out_row[s - (h - 1)] = g[o0 + h]
        o2, o1, o0 = o1, o0, o2
    return s0


@njit(cache=True, nogil=True)
def strip_gen(
    xt: np.ndarray,
    yrt: np.ndarray,
    r0: int,
    r1: int,
    mcols: int,
    window: int,
    bnd: np.ndarray,
    out_row: np.ndarray,
    metric: int,
    wdiag: float,
    open_begin: bool,
) -> int:
    """``strip_uni`` for any channel count and metric."""
    h = r1 - r0
    m = yrt.shape[1]
    ln = h + 2
    g = np.full(3 * ln, np.inf)
    o2, o1, o0 = 0, ln, 2 * ln
    dv = np.empty(h + 2)
    s0, s1 = _strip_range(r0, r1, mcols, window)
    for s in range(s0, s1 + 1):
        ilo, ihi = _diag_range(s, r0, h, mcols, window)
        cnt = ihi - ilo + 1
        if ilo == 0:  # boundary row r0 - 1: (-1, s) is the "up" neighbour of (0, s), (-1, s - 1) its diagonal
            g[o1] = bnd[s] if r0 > 0 and s < m else np.inf
            g[o2] = bnd[s - 1] if r0 > 0 and s >= 1 else np.inf
        else:
            g[o0 + ilo] = np.inf  # left of the band: its cell reads +inf next diagonal
        _fill_cost(xt, yrt, r0 + ilo, m - 1 - s + ilo, dv, metric, cnt)
        _diag_cost(dv, g, o2 + ilo, o1 + ilo, o0 + ilo + 1, wdiag, cnt)
        if r0 == 0 and ilo == 0 and (open_begin or s == 0):
            g[o0 + 1] = dv[0]  # path start: dv[0] is this cell's local cost
        g[o0 + ihi + 2] = np.inf  # below the band's end: +inf for the next diagonal (ihi + 2 <= h + 1)
        if ihi == h - 1:
            out_row[s - (h - 1)] = g[o0 + h]
        o2, o1, o0 = o1, o0, o2
    return s0


@njit(cache=True, nogil=True)
def strip_gen_dirs(
    xt: np.ndarray,
    yrt: np.ndarray,
    r0: int,
    r1: int,
    mcols: int,
    window: int,
    bnd: np.ndarray,
    out_row: np.ndarray,
    metric: int,
    wdiag: float,
    open_begin: bool,
    dirs: np.ndarray,
    coff: int,
) -> int:
    """``strip_gen`` storing step codes (see ``strip_uni_dirs``)."""
    h = r1 - r0
    m = yrt.shape[1]
    ln = h + 2
    g = np.full(3 * ln, np.inf)
    o2, o1, o0 = 0, ln, 2 * ln
    dv = np.empty(h + 2)
    s0, s1 = _strip_range(r0 - coff, r1 - coff, mcols, window)
    for s in range(s0, s1 + 1):
        ilo, ihi = _diag_range(s, r0 - coff, h, mcols, window)
        cnt = ihi - ilo + 1
        if ilo == 0:  # boundary row r0 - 1: (-1, s) is the "up" neighbour of (0, s), (-1, s - 1) its diagonal
            g[o1] = bnd[s] if r0 > 0 and s < m else np.inf
            g[o2] = bnd[s - 1] if r0 > 0 and s >= 1 else np.inf
        else:
            g[o0 + ilo] = np.inf  # left of the band: its cell reads +inf next diagonal
        _fill_cost(xt, yrt, r0 + ilo, m - 1 - s + ilo, dv, metric, cnt)
        do = (s - s0) * h
        _diag_cost_dirs(dv, g, o2 + ilo, o1 + ilo, o0 + ilo + 1, dirs, do + ilo, wdiag, cnt)
        if r0 == 0 and ilo == 0 and (open_begin or s == 0):
            g[o0 + 1] = dv[0]
            dirs[do] = np.uint8(STEP_START)
        g[o0 + ihi + 2] = np.inf  # below the band's end: +inf for the next diagonal (ihi + 2 <= h + 1)
        if ihi == h - 1:
            out_row[s - (h - 1)] = g[o0 + h]
        o2, o1, o0 = o1, o0, o2
    return s0


@njit(cache=True, nogil=True)
def backtrack_strip(
    r0: int,
    h: int,
    s0: int,
    dirs: np.ndarray,
    i: int,
    j: int,
    out_i: np.ndarray,
    out_j: np.ndarray,
    k: int,
    coff: int,
) -> tuple[int, int, int, bool]:
    """Follow the step codes of a ``strip_*_dirs`` call back from cell (i, j), writing the path backwards
    into ``out_i``/``out_j`` from position ``k``.  Returns the first cell outside the strip (above it),
    the next free position and whether the path start was reached."""
    while i >= r0:
        out_i[k] = i
        out_j[k] = j
        k -= 1
        ip = i - r0
        code = dirs[(ip + j - coff - s0) * h + ip]
        if code == STEP_START:
            return i, j, k, True
        if code == STEP_DIAG:
            i -= 1
            j -= 1
        elif code == STEP_LEFT:
            j -= 1
        else:
            i -= 1
    return i, j, k, False


@njit(cache=True, nogil=True)
def first_non_finite(a: np.ndarray) -> int:
    """Index of the first NaN or infinite value of the 1-D ``a``, or -1."""
    for k in range(a.shape[0]):
        if not np.isfinite(a[k]):
            return k
    return -1
