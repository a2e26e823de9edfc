"""The simple DTW kernel, row by row, as the reference of the anti-diagonal strips in tests.

Written from the recurrence (thesis §4.1; Giorgino 2009 for the step patterns): ``g(i, j)`` is the first
minimum of ``g(i-1, j-1) + w d``, ``g(i, j-1) + d``, ``g(i-1, j) + d`` in that order, ``g(0, 0) = d(0, 0)``,
row 0 open to every column with ``open_begin``, +inf outside the Sakoe–Chiba band ``|i - j| <= window``.
One plain loop per cell, no strips, no anti-diagonals: an independent implementation of the same
arithmetic (local costs summed over channels in order from 0.0, as scipy's ``cdist``), so the strips
must agree with it bit for bit.
"""

from __future__ import annotations

import numpy as np
from numba import njit

MANHATTAN, EUCLIDEAN, SQEUCLIDEAN = 0, 1, 2
METRIC_CODES = {"manhattan": MANHATTAN, "euclidean": EUCLIDEAN, "sqeuclidean": SQEUCLIDEAN}


@njit(cache=True)
def _cost(x: np.ndarray, y: np.ndarray, i: int, j: int, metric: int) -> float:
    s = 0.0
    for k in range(x.shape[1]):
        t = x[i, k] - y[j, k]
        s += abs(t) if metric == MANHATTAN else t * t
    return np.sqrt(s) if metric == EUCLIDEAN else s


@njit(cache=True)
def _rows(x: np.ndarray, y: np.ndarray, metric: int, wdiag: float, window: int, open_begin: bool,
          n_rows: int) -> np.ndarray:
    m = y.shape[0]
    prev = np.full(m, np.inf)
    cur = np.full(m, np.inf)
    for i in range(n_rows):
        lo = 0 if window < 0 else max(0, i - window)
        hi = m - 1 if window < 0 else min(m - 1, i + window)
        cur[:] = np.inf
        for j in range(lo, hi + 1):
            d = _cost(x, y, i, j, metric)
            if i == 0:
                g = d if (j == 0 or open_begin) else cur[j - 1] + d
            else:
                g = (prev[j - 1] if j > 0 else np.inf) + wdiag * d
                left = (cur[j - 1] if j > 0 else np.inf) + d
                if left < g:
                    g = left
                up = prev[j] + d
                if up < g:
                    g = up
            cur[j] = g
        prev, cur = cur, prev
    return prev


def last_row(x: np.ndarray, y: np.ndarray, metric: str | int = "manhattan", pattern: str = "symmetric1",
             window: int | None = None, open_begin: bool = False, rows: int | None = None) -> np.ndarray:
    """Accumulated cost of row ``rows - 1`` (default the last row), +inf outside its band."""
    x2 = np.ascontiguousarray(x.reshape(len(x), -1), dtype=np.float64)
    y2 = np.ascontiguousarray(y.reshape(len(y), -1), dtype=np.float64)
    code = METRIC_CODES[metric] if isinstance(metric, str) else int(metric)
    wdiag = 2.0 if pattern == "symmetric2" else 1.0
    return _rows(x2, y2, code, wdiag, -1 if window is None else window, open_begin,
                 len(x2) if rows is None else rows)
