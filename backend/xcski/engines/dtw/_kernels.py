"""Compiled DTW inner loops (numba, ``cache=True``, ``nogil=True`` so threads run them in parallel).

Recurrence (thesis §4.1, Sakoe & Chiba 1978; step patterns as in Giorgino's ``dtw`` package):

* symmetric1: ``g(i, j) = d(i, j) + min(g(i-1, j-1), g(i, j-1), g(i-1, j))``
* symmetric2: ``g(i, j) = min(g(i-1, j-1) + 2 d(i, j), g(i, j-1) + d(i, j), g(i-1, j) + d(i, j))``

with ``g(0, 0) = d(0, 0)`` for both patterns.  The candidates are compared in the order diagonal,
(i, j-1), (i-1, j) and a later candidate wins only if it is *strictly* smaller: this is the first-minimum
rule of dtw-python's ``computeCM`` (its step patterns list the steps in this order), so the stored
step directions, and hence the back-tracked paths, coincide with dtw-python's.

Rows are banded: row ``i`` covers columns ``lo[i]..hi[i]`` (the whole row without a window, the
Sakoe–Chiba band otherwise).  Both bounds are non-decreasing in ``i``.  A working row buffer stores
column ``j`` at index ``j + 1``; index ``lo[i]`` (column ``lo[i] - 1``) is set to +inf before a row is
computed and the columns ``hi[i]+1..hi[i+1]`` are set to +inf after it, so out-of-band neighbours read
+inf without a bounds test in the inner loop.

Step codes stored per cell (one byte): 0 diagonal, 1 from (i, j-1), 2 from (i-1, j), 3 path start.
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
def _local_cost(x: np.ndarray, y: np.ndarray, i: int, j: int, metric: int) -> float:
    # Channels summed in index order, as scipy's cdist does, so multichannel costs are reproducible.
    c = x.shape[1]
    s = 0.0
    if metric == METRIC_MANHATTAN:
        for k in range(c):
            s += abs(x[i, k] - y[j, k])
        return s
    for k in range(c):
        t = x[i, k] - y[j, k]
        s += t * t
    if metric == METRIC_EUCLIDEAN:
        return np.sqrt(s)
    return s


@njit(cache=True, nogil=True)
def _row0(
    x: np.ndarray,
    y: np.ndarray,
    lo: int,
    hi: int,
    cur: np.ndarray,
    metric: int,
    open_begin: bool,
    dirs: np.ndarray,
    doff: int,
    store: bool,
) -> None:
    cur[lo] = np.inf
    for j in range(lo, hi + 1):
        d = _local_cost(x, y, 0, j, metric)
        if j == 0 or open_begin:
            # Open begin: every cell of row 0 may start a path (dtw-python prepends a zero row).
            cur[j + 1] = d
            k = STEP_START
        else:
            cur[j + 1] = cur[j] + d
            k = STEP_LEFT
        if store:
            dirs[doff + j - lo] = k


@njit(cache=True, nogil=True)
def _row(
    x: np.ndarray,
    y: np.ndarray,
    i: int,
    lo: int,
    hi: int,
    prev: np.ndarray,
    cur: np.ndarray,
    metric: int,
    wdiag: float,
    dirs: np.ndarray,
    doff: int,
    store: bool,
) -> None:
    cur[lo] = np.inf
    if not store:
        for j in range(lo, hi + 1):
            d = _local_cost(x, y, i, j, metric)
            best = prev[j] + wdiag * d
            c = cur[j] + d
            if c < best:
                best = c
            c = prev[j + 1] + d
            if c < best:
                best = c
            cur[j + 1] = best
        return
    for j in range(lo, hi + 1):
        d = _local_cost(x, y, i, j, metric)
        best = prev[j] + wdiag * d  # diagonal first (tie rule)
        k = STEP_DIAG
        c = cur[j] + d  # (i, j-1): advances y
        if c < best:
            best = c
            k = STEP_LEFT
        c = prev[j + 1] + d  # (i-1, j): advances x
        if c < best:
            best = c
            k = STEP_UP
        cur[j + 1] = best
        dirs[doff + j - lo] = k


@njit(cache=True, nogil=True)
def _clear_after(cur: np.ndarray, hi: int, hi_next: int) -> None:
    for j in range(hi + 1, hi_next + 1):
        cur[j + 1] = np.inf


@njit(cache=True, nogil=True)
def forward(
    x: np.ndarray,
    y: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    metric: int,
    wdiag: float,
    open_begin: bool,
    block: int,
    ckpt: np.ndarray,
    ckpt_off: np.ndarray,
    last_row: np.ndarray,
    cost_matrix: np.ndarray,
    want_matrix: bool,
) -> None:
    """Sweep all rows with two row buffers (memory O(M)).

    Every row ``b*block - 1`` (b ≥ 1) is copied, band only, into ``ckpt`` at ``ckpt_off[b-1]``; the last
    row, band only, into ``last_row``.  With ``want_matrix`` the full accumulated cost goes to
    ``cost_matrix`` (N×M, +inf outside the band).
    """
    n = x.shape[0]
    m = y.shape[0]
    prev = np.full(m + 2, np.inf)
    cur = np.full(m + 2, np.inf)
    nodirs = np.zeros(0, dtype=np.uint8)
    for i in range(n):
        if i == 0:
            _row0(x, y, lo[0], hi[0], cur, metric, open_begin, nodirs, 0, False)
        else:
            _row(x, y, i, lo[i], hi[i], prev, cur, metric, wdiag, nodirs, 0, False)
        if i + 1 < n:
            _clear_after(cur, hi[i], hi[i + 1])
        if want_matrix:
            for j in range(lo[i], hi[i] + 1):
                cost_matrix[i, j] = cur[j + 1]
        if (i + 1) % block == 0 and i + 1 < n:
            b = (i + 1) // block
            o = ckpt_off[b - 1]
            for j in range(lo[i], hi[i] + 1):
                ckpt[o + j - lo[i]] = cur[j + 1]
        tmp = prev
        prev = cur
        cur = tmp
    for j in range(lo[n - 1], hi[n - 1] + 1):
        last_row[j - lo[n - 1]] = prev[j + 1]


# ---------------------------------------------------------------------------------------------------------
# Tiled anti-diagonal kernels (the fast path for distances and paths).
#
# Rows are processed in strips of H rows; inside a strip the cells are swept by anti-diagonals
# s' = i' + j (i' = i - r0).  Cells of one anti-diagonal depend only on the two previous ones, so the
# inner loop has no loop-carried dependency and vectorises; the three diagonal buffers have H + 2
# entries and stay in L1 whatever N and M are (the untiled sweep's diagonals overflow L2 at N = 100k).
# A strip reads the accumulated cost of row r0 - 1 (``bnd``) and writes that of row r1 - 1
# (``out_row``), so strips chain into a full sweep, and the rows between strips are the checkpoints of
# the exact path.  Buffer index k + 1 holds cell i' = k; index 0 (cell i' = -1) holds the boundary row.
# Each cell's value and step code are the same expressions as in the row sweep above (same tie rule,
# same rounding), only the visiting order differs.
# ---------------------------------------------------------------------------------------------------------


@njit(cache=True, nogil=True, inline="always")
def _diag_uni(p2: np.ndarray, p1a: np.ndarray, p1b: np.ndarray, xs: np.ndarray, ys: np.ndarray,
              out: np.ndarray, wdiag: float, cnt: int) -> None:
    for k in range(cnt):
        d = abs(xs[k] - ys[k])
        a = p2[k] + wdiag * d  # (i-1, j-1)
        b = p1a[k] + d  # (i, j-1)
        e = p1b[k] + d  # (i-1, j)
        a = b if b < a else a
        a = e if e < a else a
        out[k] = a


@njit(cache=True, nogil=True, inline="always")
def _diag_uni_dirs(p2: np.ndarray, p1a: np.ndarray, p1b: np.ndarray, xs: np.ndarray, ys: np.ndarray,
                   out: np.ndarray, dd: np.ndarray, wdiag: float, cnt: int) -> None:
    for k in range(cnt):
        d = abs(xs[k] - ys[k])
        a = p2[k] + wdiag * d
        b = p1a[k] + d
        e = p1b[k] + d
        c = np.uint8(STEP_DIAG)
        if b < a:
            a = b
            c = np.uint8(STEP_LEFT)
        if e < a:
            a = e
            c = np.uint8(STEP_UP)
        out[k] = a
        dd[k] = c


@njit(cache=True, nogil=True, inline="always")
def _diag_cost(dv: np.ndarray, p2: np.ndarray, p1a: np.ndarray, p1b: np.ndarray, out: np.ndarray,
               wdiag: float, cnt: int) -> None:
    for k in range(cnt):
        d = dv[k]
        a = p2[k] + wdiag * d
        b = p1a[k] + d
        e = p1b[k] + d
        a = b if b < a else a
        a = e if e < a else a
        out[k] = a


@njit(cache=True, nogil=True, inline="always")
def _diag_cost_dirs(dv: np.ndarray, p2: np.ndarray, p1a: np.ndarray, p1b: np.ndarray, out: np.ndarray,
                    dd: np.ndarray, wdiag: float, cnt: int) -> None:
    for k in range(cnt):
        d = dv[k]
        a = p2[k] + wdiag * d
        b = p1a[k] + d
        e = p1b[k] + d
        c = np.uint8(STEP_DIAG)
        if b < a:
            a = b
            c = np.uint8(STEP_LEFT)
        if e < a:
            a = e
            c = np.uint8(STEP_UP)
        out[k] = a
        dd[k] = c


@njit(cache=True, nogil=True, inline="always")
def _fill_cost(xt: np.ndarray, yrt: np.ndarray, xo: int, yo: int, dv: np.ndarray, metric: int,
               cnt: int) -> None:
    # Channels accumulated in index order from 0.0, as scipy's cdist does.
    for k in range(cnt):
        dv[k] = 0.0
    for c in range(xt.shape[0]):
        xs = xt[c, xo:]
        ys = yrt[c, yo:]
        if metric == METRIC_MANHATTAN:
            for k in range(cnt):
                dv[k] += abs(xs[k] - ys[k])
        else:
            for k in range(cnt):
                t = xs[k] - ys[k]
                dv[k] += t * t
    if metric == METRIC_EUCLIDEAN:
        for k in range(cnt):
            dv[k] = np.sqrt(dv[k])


@njit(cache=True, nogil=True, inline="always")
def _diag_range(s: int, r0: int, h: int, mcols: int, window: int) -> tuple[int, int]:
    ilo = max(0, s - (mcols - 1))
    ihi = min(h - 1, s)
    if window >= 0:
        a = s - r0 - window
        ilo = max(ilo, -((-a) // 2))  # ceil(a / 2): |i - j| <= w on this anti-diagonal
        ihi = min(ihi, (s - r0 + window) // 2)
    return ilo, ihi


@njit(cache=True, nogil=True, inline="always")
def _strip_range(r0: int, r1: int, mcols: int, window: int) -> tuple[int, int]:
    h = r1 - r0
    if window < 0:
        return 0, h - 1 + mcols - 1
    return max(0, r0 - window), h - 1 + min(mcols - 1, r1 - 1 + window)


@njit(cache=True, nogil=True, inline="always")
def _before(d2: np.ndarray, d1: np.ndarray, d0: np.ndarray, bnd: np.ndarray, r0: int, s: int, ilo: int,
            m: int) -> None:
    if ilo == 0:
        # Boundary row r0 - 1: cell (-1, s) is the "up" neighbour, (-1, s - 1) the diagonal one.
        if r0 > 0:
            d1[0] = bnd[s] if s < m else np.inf
            d2[0] = bnd[s - 1] if s >= 1 else np.inf
        else:
            d1[0] = np.inf
            d2[0] = np.inf
    else:
        d0[ilo] = np.inf


@njit(cache=True, nogil=True, inline="always")
def _after(d0: np.ndarray, out_row: np.ndarray, s: int, ihi: int, h: int) -> None:
    if ihi + 2 < h + 2:
        d0[ihi + 2] = np.inf
    if ihi == h - 1:
        out_row[s - (h - 1)] = d0[h]


# Four strip variants (univariate L1 or generic cost; with or without step codes).  They are separate
# functions on purpose: with two inner loops in one function LLVM vectorised neither (measured 3-7
# ns/cell instead of 0.7), and an early ``break`` out of the diagonal loop had the same effect.
# Arguments, see strip_uni.


@njit(cache=True, nogil=True)
def strip_uni(xt: np.ndarray, yrt: np.ndarray, r0: int, r1: int, mcols: int, window: int, bnd: np.ndarray,
              out_row: np.ndarray, metric: int, wdiag: float, open_begin: bool) -> int:
    """Sweep rows ``r0..r1-1`` over columns ``0..mcols-1`` (``window < 0``: no band), univariate L1.

    ``xt`` is x transposed (channels × N); ``yrt`` is y reversed and transposed, ``yrt[c, M-1-j] =
    y[j, c]``, so both are read forwards along an anti-diagonal.  ``bnd[j]``: accumulated cost of row
    ``r0 - 1`` (+inf outside its band; unused for ``r0 = 0``); ``out_row[j]`` receives row ``r1 - 1``
    for the columns of its band below ``mcols`` (the caller pre-fills +inf).  Returns the first
    anti-diagonal ``s0``; the ``*_dirs`` variants store the step code of cell (i, j) at
    ``dirs[(i' + j - s0) * H + i']``.
    """
    h = r1 - r0
    m = yrt.shape[1]
    d2 = np.full(h + 2, np.inf)
    d1 = np.full(h + 2, np.inf)
    d0 = np.full(h + 2, np.inf)
    x0 = xt[0]
    y0 = yrt[0]
    s0, s1 = _strip_range(r0, r1, mcols, window)
    for s in range(s0, s1 + 1):
        ilo, ihi = _diag_range(s, r0, h, mcols, window)
        cnt = ihi - ilo + 1  # 0 on odd anti-diagonals of a zero-width band: then only sentinels move
        _before(d2, d1, d0, bnd, r0, s, ilo, m)
        xo = r0 + ilo
        yo = m - 1 - s + ilo
        _diag_uni(d2[ilo:], d1[ilo + 1:], d1[ilo:], x0[xo:], y0[yo:], d0[ilo + 1:], wdiag, cnt)
        if r0 == 0 and ilo == 0 and (open_begin or s == 0):
            d0[1] = abs(x0[0] - y0[m - 1 - s])  # path start (row 0)
        _after(d0, out_row, s, ihi, h)
        tmp = d2
        d2 = d1
        d1 = d0
        d0 = tmp
    return s0


@njit(cache=True, nogil=True)
def strip_uni_dirs(xt: np.ndarray, yrt: np.ndarray, r0: int, r1: int, mcols: int, window: int,
                   bnd: np.ndarray, out_row: np.ndarray, metric: int, wdiag: float, open_begin: bool,
                   dirs: np.ndarray, coff: int) -> int:
    h = r1 - r0
    m = yrt.shape[1]
    d2 = np.full(h + 2, np.inf)
    d1 = np.full(h + 2, np.inf)
    d0 = np.full(h + 2, np.inf)
    x0 = xt[0]
    y0 = yrt[0]
    s0, s1 = _strip_range(r0 - coff, r1 - coff, mcols, window)
    for s in range(s0, s1 + 1):
        ilo, ihi = _diag_range(s, r0 - coff, h, mcols, window)
        cnt = ihi - ilo + 1  # 0 on odd anti-diagonals of a zero-width band: then only sentinels move
        _before(d2, d1, d0, bnd, r0, s, ilo, m)
        xo = r0 + ilo
        yo = m - 1 - s + ilo
        _diag_uni_dirs(d2[ilo:], d1[ilo + 1:], d1[ilo:], x0[xo:], y0[yo:], d0[ilo + 1:],
                       dirs[(s - s0) * h + ilo:], wdiag, cnt)
        if r0 == 0 and ilo == 0 and (open_begin or s == 0):
            d0[1] = abs(x0[0] - y0[m - 1 - s])
            dirs[(s - s0) * h] = np.uint8(STEP_START)
        _after(d0, out_row, s, ihi, h)
        tmp = d2
        d2 = d1
        d1 = d0
        d0 = tmp
    return s0


@njit(cache=True, nogil=True)
def strip_gen(xt: np.ndarray, yrt: np.ndarray, r0: int, r1: int, mcols: int, window: int, bnd: np.ndarray,
              out_row: np.ndarray, metric: int, wdiag: float, open_begin: bool) -> int:
    h = r1 - r0
    m = yrt.shape[1]
    d2 = np.full(h + 2, np.inf)
    d1 = np.full(h + 2, np.inf)
    d0 = np.full(h + 2, np.inf)
    dv = np.empty(h + 2)
    s0, s1 = _strip_range(r0, r1, mcols, window)
    for s in range(s0, s1 + 1):
        ilo, ihi = _diag_range(s, r0, h, mcols, window)
        cnt = ihi - ilo + 1  # 0 on odd anti-diagonals of a zero-width band: then only sentinels move
        _before(d2, d1, d0, bnd, r0, s, ilo, m)
        _fill_cost(xt, yrt, r0 + ilo, m - 1 - s + ilo, dv, metric, cnt)
        _diag_cost(dv, d2[ilo:], d1[ilo + 1:], d1[ilo:], d0[ilo + 1:], wdiag, cnt)
        if r0 == 0 and ilo == 0 and (open_begin or s == 0):
            d0[1] = dv[0]  # path start (row 0): dv[0] is this cell's local cost
        _after(d0, out_row, s, ihi, h)
        tmp = d2
        d2 = d1
        d1 = d0
        d0 = tmp
    return s0


@njit(cache=True, nogil=True)
def strip_gen_dirs(xt: np.ndarray, yrt: np.ndarray, r0: int, r1: int, mcols: int, window: int,
                   bnd: np.ndarray, out_row: np.ndarray, metric: int, wdiag: float, open_begin: bool,
                   dirs: np.ndarray, coff: int) -> int:
    h = r1 - r0
    m = yrt.shape[1]
    d2 = np.full(h + 2, np.inf)
    d1 = np.full(h + 2, np.inf)
    d0 = np.full(h + 2, np.inf)
    dv = np.empty(h + 2)
    s0, s1 = _strip_range(r0 - coff, r1 - coff, mcols, window)
    for s in range(s0, s1 + 1):
        ilo, ihi = _diag_range(s, r0 - coff, h, mcols, window)
        cnt = ihi - ilo + 1  # 0 on odd anti-diagonals of a zero-width band: then only sentinels move
        _before(d2, d1, d0, bnd, r0, s, ilo, m)
        _fill_cost(xt, yrt, r0 + ilo, m - 1 - s + ilo, dv, metric, cnt)
        _diag_cost_dirs(dv, d2[ilo:], d1[ilo + 1:], d1[ilo:], d0[ilo + 1:], dirs[(s - s0) * h + ilo:],
                        wdiag, cnt)
        if r0 == 0 and ilo == 0 and (open_begin or s == 0):
            d0[1] = dv[0]
            dirs[(s - s0) * h] = np.uint8(STEP_START)
        _after(d0, out_row, s, ihi, h)
        tmp = d2
        d2 = d1
        d1 = d0
        d0 = tmp
    return s0


@njit(cache=True, nogil=True, inline="always")
def _diag_c3(p2: np.ndarray, p1a: np.ndarray, p1b: np.ndarray, xa: np.ndarray, xb: np.ndarray,
             xc: np.ndarray, ya: np.ndarray, yb: np.ndarray, yc: np.ndarray, out: np.ndarray, wdiag: float,
             cnt: int) -> None:
    for k in range(cnt):
        # ((|a| + |b|) + |c|): cdist's order (0.0 + |a| is exact, so it is the same sum).
        d = abs(xa[k] - ya[k]) + abs(xb[k] - yb[k]) + abs(xc[k] - yc[k])
        a = p2[k] + wdiag * d
        b = p1a[k] + d
        e = p1b[k] + d
        a = b if b < a else a
        a = e if e < a else a
        out[k] = a


@njit(cache=True, nogil=True, inline="always")
def _diag_c3_dirs(p2: np.ndarray, p1a: np.ndarray, p1b: np.ndarray, xa: np.ndarray, xb: np.ndarray,
                  xc: np.ndarray, ya: np.ndarray, yb: np.ndarray, yc: np.ndarray, out: np.ndarray,
                  dd: np.ndarray, wdiag: float, cnt: int) -> None:
    for k in range(cnt):
        d = abs(xa[k] - ya[k]) + abs(xb[k] - yb[k]) + abs(xc[k] - yc[k])
        a = p2[k] + wdiag * d
        b = p1a[k] + d
        e = p1b[k] + d
        c = np.uint8(STEP_DIAG)
        if b < a:
            a = b
            c = np.uint8(STEP_LEFT)
        if e < a:
            a = e
            c = np.uint8(STEP_UP)
        out[k] = a
        dd[k] = c


# Three-channel L1 (IMU axes, 3-D joint angles): the cost is fused into the recurrence loop instead of
# filled channel by channel (1.6x the univariate time instead of 2.6x).  Two channels use it with a
# zero third channel (adding |0 - 0| = +0.0 is exact).


@njit(cache=True, nogil=True)
def strip_c3(xt: np.ndarray, yrt: np.ndarray, r0: int, r1: int, mcols: int, window: int, bnd: np.ndarray,
             out_row: np.ndarray, metric: int, wdiag: float, open_begin: bool) -> int:
    h = r1 - r0
    m = yrt.shape[1]
    d2 = np.full(h + 2, np.inf)
    d1 = np.full(h + 2, np.inf)
    d0 = np.full(h + 2, np.inf)
    xa, xb, xc = xt[0], xt[1], xt[2]
    ya, yb, yc = yrt[0], yrt[1], yrt[2]
    s0, s1 = _strip_range(r0, r1, mcols, window)
    for s in range(s0, s1 + 1):
        ilo, ihi = _diag_range(s, r0, h, mcols, window)
        cnt = ihi - ilo + 1
        _before(d2, d1, d0, bnd, r0, s, ilo, m)
        xo = r0 + ilo
        yo = m - 1 - s + ilo
        _diag_c3(d2[ilo:], d1[ilo + 1:], d1[ilo:], xa[xo:], xb[xo:], xc[xo:], ya[yo:], yb[yo:], yc[yo:],
                 d0[ilo + 1:], wdiag, cnt)
        if r0 == 0 and ilo == 0 and (open_begin or s == 0):
            j = m - 1 - s
            d0[1] = abs(xa[0] - ya[j]) + abs(xb[0] - yb[j]) + abs(xc[0] - yc[j])
        _after(d0, out_row, s, ihi, h)
        tmp = d2
        d2 = d1
        d1 = d0
        d0 = tmp
    return s0


@njit(cache=True, nogil=True)
def strip_c3_dirs(xt: np.ndarray, yrt: np.ndarray, r0: int, r1: int, mcols: int, window: int,
                  bnd: np.ndarray, out_row: np.ndarray, metric: int, wdiag: float, open_begin: bool,
                  dirs: np.ndarray, coff: int) -> int:
    h = r1 - r0
    m = yrt.shape[1]
    d2 = np.full(h + 2, np.inf)
    d1 = np.full(h + 2, np.inf)
    d0 = np.full(h + 2, np.inf)
    xa, xb, xc = xt[0], xt[1], xt[2]
    ya, yb, yc = yrt[0], yrt[1], yrt[2]
    s0, s1 = _strip_range(r0 - coff, r1 - coff, mcols, window)
    for s in range(s0, s1 + 1):
        ilo, ihi = _diag_range(s, r0 - coff, h, mcols, window)
        cnt = ihi - ilo + 1
        _before(d2, d1, d0, bnd, r0, s, ilo, m)
        xo = r0 + ilo
        yo = m - 1 - s + ilo
        _diag_c3_dirs(d2[ilo:], d1[ilo + 1:], d1[ilo:], xa[xo:], xb[xo:], xc[xo:], ya[yo:], yb[yo:],
                      yc[yo:], d0[ilo + 1:], dirs[(s - s0) * h + ilo:], wdiag, cnt)
        if r0 == 0 and ilo == 0 and (open_begin or s == 0):
            j = m - 1 - s
            d0[1] = abs(xa[0] - ya[j]) + abs(xb[0] - yb[j]) + abs(xc[0] - yc[j])
            dirs[(s - s0) * h] = np.uint8(STEP_START)
        _after(d0, out_row, s, ihi, h)
        tmp = d2
        d2 = d1
        d1 = d0
        d0 = tmp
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
    """Follow step codes stored by a ``strip_*_dirs`` kernel (anti-diagonal-major) from cell (i, j) of
    the strip, writing the path backwards into ``out`` from position ``k``.  ``coff``: the strip was
    computed on columns ``coff..`` (its step codes are indexed by ``j - coff``).  Returns the first cell
    outside the strip, the next free position and whether the path start was reached."""
    while i >= r0:
        out_i[k] = i
        out_j[k] = j
        k -= 1
        ip = i - r0
        s = dirs[(ip + j - coff - s0) * h + ip]
        if s == STEP_START:
            return i, j, k, True
        if s == STEP_DIAG:
            i -= 1
            j -= 1
        elif s == STEP_LEFT:
            j -= 1
        else:
            i -= 1
    return i, j, k, False
