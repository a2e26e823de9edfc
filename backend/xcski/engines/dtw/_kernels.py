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


@njit(cache=True, nogil=True)
def block_directions(
    x: np.ndarray,
    y: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    r0: int,
    r1: int,
    start_row: np.ndarray,
    metric: int,
    wdiag: float,
    open_begin: bool,
    dirs: np.ndarray,
    doff: np.ndarray,
    end_row: np.ndarray,
) -> None:
    """Recompute rows ``r0..r1-1`` from the saved band of row ``r0 - 1`` and store their step codes;
    the band of row ``r1 - 1`` is copied to ``end_row``.

    The arithmetic is the same, in the same order, as in :func:`forward`, so the recomputed costs are
    bit-identical and so are the steps.
    """
    m = y.shape[0]
    prev = np.full(m + 2, np.inf)
    cur = np.full(m + 2, np.inf)
    if r0 > 0:
        for j in range(lo[r0 - 1], hi[r0 - 1] + 1):
            prev[j + 1] = start_row[j - lo[r0 - 1]]
        _clear_after(prev, hi[r0 - 1], hi[r0])
    for i in range(r0, r1):
        if i == 0:
            _row0(x, y, lo[0], hi[0], cur, metric, open_begin, dirs, doff[0], True)
        else:
            _row(x, y, i, lo[i], hi[i], prev, cur, metric, wdiag, dirs, doff[i - r0], True)
        if i + 1 < r1:
            _clear_after(cur, hi[i], hi[i + 1])
        tmp = prev
        prev = cur
        cur = tmp
    for j in range(lo[r1 - 1], hi[r1 - 1] + 1):
        end_row[j - lo[r1 - 1]] = prev[j + 1]


@njit(cache=True, nogil=True)
def backtrack_block(
    lo: np.ndarray,
    r0: int,
    dirs: np.ndarray,
    doff: np.ndarray,
    i: int,
    j: int,
    out_i: np.ndarray,
    out_j: np.ndarray,
    k: int,
) -> tuple[int, int, int, bool]:
    """Follow step codes from cell (i, j) (inside the block) writing the path backwards into ``out``
    from position ``k``.  Returns the first cell outside the block, the next free position and whether
    the path start was reached."""
    while i >= r0:
        out_i[k] = i
        out_j[k] = j
        k -= 1
        s = dirs[doff[i - r0] + j - lo[i]]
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


@njit(cache=True, nogil=True)
def distance_antidiagonal(x: np.ndarray, y: np.ndarray, metric: int, wdiag: float) -> float:
    """Exact distance without a window or open ends, sweeping anti-diagonals ``i + j = s``.

    Cells on one anti-diagonal depend only on the two previous diagonals, so the inner loop has no
    loop-carried dependency and the compiler vectorises it (the row sweep is bound by the
    ``min → add`` chain along ``j``).  Three diagonal buffers indexed by ``i``; O(N + M) memory.
    Only the minimum is needed, and ``min`` of rounded sums equals the row sweep's result bit for bit.
    """
    n = x.shape[0]
    m = y.shape[0]
    c = x.shape[1]
    # Buffers indexed by i + 1 so that i - 1 = -1 reads the +inf sentinel at index 0.
    d2 = np.full(n + 2, np.inf)  # diagonal s - 2
    d1 = np.full(n + 2, np.inf)  # diagonal s - 1
    d0 = np.full(n + 2, np.inf)  # diagonal s
    x1 = np.empty(n)
    y1 = np.empty(m)
    uni = c == 1 and metric == METRIC_MANHATTAN
    if uni:
        # y stored reversed so that y[s - i] = yr[m - 1 - s + i] is read forwards (vectorisable).
        for i in range(n):
            x1[i] = x[i, 0]
        for j in range(m):
            y1[j] = y[m - 1 - j, 0]
    d1[1] = _local_cost(x, y, 0, 0, metric)
    for s in range(1, n + m - 1):
        ilo = max(0, s - (m - 1))
        ihi = min(n - 1, s)
        # Reset the sentinels around the live range of this diagonal.
        d0[ilo] = np.inf
        if ihi + 2 < n + 2:
            d0[ihi + 2] = np.inf
        if uni:
            off = m - 1 - s
            for i in range(ilo, ihi + 1):
                d = abs(x1[i] - y1[off + i])
                a = d2[i] + wdiag * d  # (i-1, j-1)
                b = d1[i + 1] + d  # (i, j-1)
                e = d1[i] + d  # (i-1, j)
                a = b if b < a else a
                a = e if e < a else a
                d0[i + 1] = a
        else:
            for i in range(ilo, ihi + 1):
                d = _local_cost(x, y, i, s - i, metric)
                a = d2[i] + wdiag * d
                b = d1[i + 1] + d
                e = d1[i] + d
                a = b if b < a else a
                a = e if e < a else a
                d0[i + 1] = a
        # The sentinels written above are exactly the out-of-range cells the next two diagonals read
        # (bounds grow by at most one per diagonal), so stale buffer values are never used.
        tmp = d2
        d2 = d1
        d1 = d0
        d0 = tmp
    return d1[n]
