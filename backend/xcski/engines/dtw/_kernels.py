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
notes, /work/shared/notes/dtw.md §3).  Measured for a univariate distance on the shared 2-vCPU machine
(load 8, issue 17): 0.9–1.1 ns/cell from N = 1000, but 2.0 ns/cell at N = 300, where each of the 2N
anti-diagonals is short and its fixed cost (slices, vector-loop set-up and scalar remainder) weighs against
its cells.  (Interleaving the diagonals of two independent sweeps, to give stores time to retire, measured
no gain: 1.87 against 1.89 ns/cell at N = 300.)
A strip reads row ``r0 - 1`` (``bnd``) and writes row ``r1 - 1`` (``out_row``), so strips chain into a
full sweep and the rows between strips are the checkpoints of the exact path.

Layout: ``xt`` is x transposed (channels × N); ``yrt`` is y reversed and transposed
(``yrt[c, M-1-j] = y[j, c]``), so both are read forwards along an anti-diagonal.  Diagonal buffer index
``k + 1`` holds cell ``i' = k``; index 0 holds the boundary row ``r0 - 1``.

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
    p2: np.ndarray,
    p1a: np.ndarray,
    p1b: np.ndarray,
    xs: np.ndarray,
    ys: np.ndarray,
    out: np.ndarray,
    wdiag: float,
    cnt: int,
) -> None:
    for k in range(cnt):
        d = abs(xs[k] - ys[k])
        a = p2[k] + wdiag * d  # (i-1, j-1)
        b = p1a[k] + d  # (i, j-1)
        e = p1b[k] + d  # (i-1, j)
        a = b if b < a else a
        a = e if e < a else a
        out[k] = a


@njit(cache=True, nogil=True, inline="always")
def _diag_uni_dirs(
    p2: np.ndarray,
    p1a: np.ndarray,
    p1b: np.ndarray,
    xs: np.ndarray,
    ys: np.ndarray,
    out: np.ndarray,
    dd: np.ndarray,
    wdiag: float,
    cnt: int,
) -> None:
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
def _fill_cost(
    xt: np.ndarray, yrt: np.ndarray, xo: int, yo: int, dv: np.ndarray, metric: int, cnt: int
) -> None:
    # Channels accumulated in index order from 0.0, as scipy's cdist does, so costs are reproducible.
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
def _diag_cost(
    dv: np.ndarray, p2: np.ndarray, p1a: np.ndarray, p1b: np.ndarray, out: np.ndarray, wdiag: float, cnt: int
) -> None:
    for k in range(cnt):
        d = dv[k]
        a = p2[k] + wdiag * d
        b = p1a[k] + d
        e = p1b[k] + d
        a = b if b < a else a
        a = e if e < a else a
        out[k] = a


@njit(cache=True, nogil=True, inline="always")
def _diag_cost_dirs(
    dv: np.ndarray,
    p2: np.ndarray,
    p1a: np.ndarray,
    p1b: np.ndarray,
    out: np.ndarray,
    dd: np.ndarray,
    wdiag: float,
    cnt: int,
) -> None:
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
        a = s - r0 - window
        ilo = max(ilo, -((-a) // 2))  # ceil(a / 2)
        ihi = min(ihi, (s - r0 + window) // 2)
    return ilo, ihi


@njit(cache=True, nogil=True, inline="always")
def _before(
    d2: np.ndarray, d1: np.ndarray, d0: np.ndarray, bnd: np.ndarray, r0: int, s: int, ilo: int, m: int
) -> None:
    if ilo == 0:
        # Boundary row r0 - 1: cell (-1, s) is the "up" neighbour of (0, s), (-1, s - 1) its diagonal.
        if r0 > 0:
            d1[0] = bnd[s] if s < m else np.inf
            d2[0] = bnd[s - 1] if s >= 1 else np.inf
        else:
            d1[0] = np.inf
            d2[0] = np.inf
    else:
        d0[ilo] = np.inf  # left of the band: its cell reads +inf next diagonal


@njit(cache=True, nogil=True, inline="always")
def _after(d0: np.ndarray, out_row: np.ndarray, s: int, ihi: int, h: int) -> None:
    if ihi + 2 < h + 2:
        d0[ihi + 2] = np.inf  # below the band's end: +inf for the next diagonal
    if ihi == h - 1:
        out_row[s - (h - 1)] = d0[h]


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
        _diag_uni(d2[ilo:], d1[ilo + 1 :], d1[ilo:], x0[xo:], y0[yo:], d0[ilo + 1 :], wdiag, cnt)
        if r0 == 0 and ilo == 0 and (open_begin or s == 0):
            d0[1] = abs(x0[0] - y0[m - 1 - s])  # path start
        _after(d0, out_row, s, ihi, h)
        d2, d1, d0 = d1, d0, d2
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
    d2 = np.full(h + 2, np.inf)
    d1 = np.full(h + 2, np.inf)
    d0 = np.full(h + 2, np.inf)
    x0 = xt[0]
    y0 = yrt[0]
    s0, s1 = _strip_range(r0 - coff, r1 - coff, mcols, window)
    for s in range(s0, s1 + 1):
        ilo, ihi = _diag_range(s, r0 - coff, h, mcols, window)
        cnt = ihi - ilo + 1
        _before(d2, d1, d0, bnd, r0, s, ilo, m)
        xo = r0 + ilo
        yo = m - 1 - s + ilo
        _diag_uni_dirs(
            d2[ilo:],
            d1[ilo + 1 :],
            d1[ilo:],
            x0[xo:],
            y0[yo:],
            d0[ilo + 1 :],
            dirs[(s - s0) * h + ilo :],
            wdiag,
            cnt,
        )
        if r0 == 0 and ilo == 0 and (open_begin or s == 0):
            d0[1] = abs(x0[0] - y0[m - 1 - s])
            dirs[(s - s0) * h] = np.uint8(STEP_START)
        _after(d0, out_row, s, ihi, h)
        d2, d1, d0 = d1, d0, d2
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
    d2 = np.full(h + 2, np.inf)
    d1 = np.full(h + 2, np.inf)
    d0 = np.full(h + 2, np.inf)
    dv = np.empty(h + 2)
    s0, s1 = _strip_range(r0, r1, mcols, window)
    for s in range(s0, s1 + 1):
        ilo, ihi = _diag_range(s, r0, h, mcols, window)
        cnt = ihi - ilo + 1
        _before(d2, d1, d0, bnd, r0, s, ilo, m)
        _fill_cost(xt, yrt, r0 + ilo, m - 1 - s + ilo, dv, metric, cnt)
        _diag_cost(dv, d2[ilo:], d1[ilo + 1 :], d1[ilo:], d0[ilo + 1 :], wdiag, cnt)
        if r0 == 0 and ilo == 0 and (open_begin or s == 0):
            d0[1] = dv[0]  # path start: dv[0] is this cell's local cost
        _after(d0, out_row, s, ihi, h)
        d2, d1, d0 = d1, d0, d2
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
    d2 = np.full(h + 2, np.inf)
    d1 = np.full(h + 2, np.inf)
    d0 = np.full(h + 2, np.inf)
    dv = np.empty(h + 2)
    s0, s1 = _strip_range(r0 - coff, r1 - coff, mcols, window)
    for s in range(s0, s1 + 1):
        ilo, ihi = _diag_range(s, r0 - coff, h, mcols, window)
        cnt = ihi - ilo + 1
        _before(d2, d1, d0, bnd, r0, s, ilo, m)
        _fill_cost(xt, yrt, r0 + ilo, m - 1 - s + ilo, dv, metric, cnt)
        _diag_cost_dirs(
            dv, d2[ilo:], d1[ilo + 1 :], d1[ilo:], d0[ilo + 1 :], dirs[(s - s0) * h + ilo :], wdiag, cnt
        )
        if r0 == 0 and ilo == 0 and (open_begin or s == 0):
            d0[1] = dv[0]
            dirs[(s - s0) * h] = np.uint8(STEP_START)
        _after(d0, out_row, s, ihi, h)
        d2, d1, d0 = d1, d0, d2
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
