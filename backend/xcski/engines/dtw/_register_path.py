"""Exact warping path through register strips, without step codes.

The forward sweep keeps one row every ``H`` rows (``core``).  Going back, each ``H``-row strip is
recomputed from its checkpoint by the register kernel in ``checkpoint`` mode (masked to the band if
there is one), at the distance kernel's speed, over the columns between the path's exit and the first
cell of the row above the strip that is not dearer than the exit (see ``strips``).  That pass keeps, per
10-row register strip, its input row and its register state every 64 steps.  The path is then followed
back strip by strip: the steps just before the current cell are re-run from the nearest saved state
(``block`` mode, at most 66 steps × 10 rows), and the step taken at each path cell is decided from the
accumulated costs of its three predecessors with the first-minimum rule of the step-code kernels
(diagonal, then (i, j-1), then (i-1, j)).  Since the recomputed values are the forward values bit for
bit, so is every comparison, and the path equals the one a full matrix of step codes gives.

This replaces storing one step-code byte per recomputed cell, whose kernel (a compare, two selects
and a byte store more per cell) ran at about 1.7 ns/cell.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray

from . import _kernels as kern
from . import _register_strips as regs


@njit(cache=True, nogil=True)
def _follow(vals: np.ndarray, rows: int, tb: int, i_base: int, above: np.ndarray, coff: int, c0: int,
            xs: np.ndarray, ys: np.ndarray, metric: int, wdiag: float, i: int, j: int, out_i: np.ndarray,
            out_j: np.ndarray, k: int) -> tuple[int, int, int, bool]:
    """Follow the path back from cell (i, j) of the register strip starting at row ``i_base`` and at
    buffer column ``c0`` (matrix column ``coff + c0``), using the values of steps ``tb..`` in
    ``vals[2R + (t - tb) * R + r]`` (+inf outside each row's columns) and the row above in
    ``above[1 + j - coff]``.  Stops before a cell whose predecessors lie before step ``tb`` (returns
    False) or once the path has left the strip upwards (returns True)."""
    off = 2 * rows
    while i >= i_base:
        r = i - i_base
        jr = j - coff
        t = jr - c0 + r  # >= r: a path cell is inside its row's columns, which start at c0 or later
        lowest = t
        if t >= 1:
            lowest = t - 1
        if r >= 1 and t >= 2:
            lowest = t - 2
        if lowest < tb:
            return i, j, k, False
        left = vals[off + (t - 1 - tb) * rows + r] if t >= 1 else np.inf
        if r >= 1:
            up = vals[off + (t - 1 - tb) * rows + r - 1]
            diag = vals[off + (t - 2 - tb) * rows + r - 1] if t >= 2 else np.inf
        else:
            up = above[1 + jr]
            diag = above[jr]  # above[0] is column coff - 1: +inf
        d = kern._local_cost(xs, ys, i, j, metric)
        best = diag + wdiag * d
        step = kern.STEP_DIAG
        c = left + d
        if c < best:
            best = c
            step = kern.STEP_LEFT
        c = up + d
        if c < best:
            step = kern.STEP_UP
        out_i[k] = i
        out_j[k] = j
        k -= 1
        if step == kern.STEP_DIAG:
            i -= 1
            j -= 1
        elif step == kern.STEP_LEFT:
            j -= 1
        else:
            i -= 1
    return i, j, k, True


@njit(cache=True, nogil=True)
def _follow_strips(block: regs.Kernel, xt: np.ndarray, ypad: np.ndarray, y_off: int,
                   bufs: np.ndarray, states: np.ndarray, nsave: int, aux: np.ndarray, bounds: np.ndarray,
                   head: int, nsub: int, rows: int, save_every: int, mcols: int, coff: int, xs: np.ndarray,
                   ys: np.ndarray, metric: int, wdiag: float, i: int, j: int, out_i: np.ndarray,
                   out_j: np.ndarray, k: int) -> tuple[int, int, int]:
    # The whole walk in one compiled loop: called from Python, each block re-run cost ~17 µs of ctypes
    # and numpy overhead for ~0.3 µs of work (measured 1356 blocks at N = 10 000).
    n = xt.shape[1]
    yp = ypad.ctypes.data + 8 * y_off
    ystride = ypad.shape[1]
    for s in range(nsub - 1, -1, -1):
        i_base = head + s * rows
        above = bufs[s]
        c0 = bounds[s, 0, 0]
        left_strip = False
        while not left_strip:
            t = j - coff - c0 + (i - i_base)
            tb = save_every * (max(t - 2, 0) // save_every)
            slot = (s * nsave + tb // save_every) * 2 * rows
            aux[:2 * rows] = states[slot:slot + 2 * rows]
            regs.call_strip(block, xt.ctypes.data, n, yp, ystride, above.ctypes.data, mcols, i_base, 1,
                            aux.ctypes.data, tb, t, bounds[s].ctypes.data)
            i, j, k, left_strip = _follow(aux, rows, tb, i_base, above, coff, c0, xs, ys, metric, wdiag, i,
                                          j, out_i, out_j, k)
    return i, j, k


def first_cheap_column(above: NDArray[np.float64], j: int, exit_cost: float) -> int:
    """The first of columns 0..j where the row above a strip costs at most the path's exit cost.

    Costs never decrease along a path (``fl(g + d) >= g`` for ``d >= 0``), so the path crosses that
    row at such a column, and every cell of the strip left of the first one is reached only through
    cells dearer than the exit: it is not on the path, and treating it as +inf changes no comparison
    the path makes (PrunedDTW's argument, Silva & Batista 2016)."""
    cheap = np.flatnonzero(above[:j + 1] <= exit_cost)
    if not cheap.size:
        raise RuntimeError("DTW back-tracking: no cell of the row above a strip reaches the exit cost")
    return int(cheap[0])


class RegisterBacktrack:
    """Buffers for following the path back through strips of at most ``height`` rows and ``width``
    recomputed columns (M, or the band plus H; allocated once: ≈ 8·(H/10 + 1)·width bytes of strip
    input rows plus a quarter of that in register states)."""

    def __init__(self, xs: NDArray[np.float64], xt: NDArray[np.float64], ypad: NDArray[np.float64],
                 ys: NDArray[np.float64], height: int, width: int, lo: NDArray[np.int64],
                 hi: NDArray[np.int64], metric: int, wdiag: float, banded: bool) -> None:
        self.xs, self.xt, self.ypad, self.ys = xs, xt, ypad, ys
        self.banded = banded
        self.metric, self.wdiag, self.lo, self.hi = metric, wdiag, lo, hi
        self.rows = regs.ROWS
        nsub = height // self.rows + 1
        self.rowbufs = np.empty(nsub * (width + self.rows + 1))  # width: most columns a strip recomputes
        self.states = np.empty(nsub * regs.saves_per_strip(width) * 2 * self.rows)
        self.aux = np.empty(2 * self.rows + (regs.SAVE_EVERY + 2) * self.rows)

    def strips(self, head: int, r1: int, above: NDArray[np.float64], exit_cost: float, i: int, j: int,
               out_i: NDArray[np.int64], out_j: NDArray[np.int64], k: int) -> tuple[int, int, int]:
        """Follow the path from its exit cell (i = r1 - 1, j) through the register strips of rows
        ``head..r1-1`` (a whole number of them); ``above``: row ``head - 1`` over columns 0..j;
        ``exit_cost``: the forward sweep's ``g(i, j)``.
        Returns the first cell above ``head`` and the next free position of ``out``.

        Only columns from ``first_cheap_column(above, j, exit_cost)`` on are recomputed."""
        rows = self.rows
        nsub = (r1 - head) // rows
        coff = first_cheap_column(above, j, exit_cost)
        mcols = j + 1 - coff
        width = mcols + rows + 1
        # Each row's columns: its band, cut to coff..j.
        band_rows = slice(head, head + nsub * rows)
        lo_rel = np.maximum(self.lo[band_rows] - coff, 0)
        hi_rel = np.minimum(self.hi[band_rows], j) - coff
        bounds = np.ascontiguousarray(np.stack((lo_rel, hi_rel), axis=1).reshape(nsub, rows, 2))
        bufs = self.rowbufs[:(nsub + 1) * width].reshape(nsub + 1, width)
        bufs[0, 0] = np.inf
        bufs[0, 1:mcols + 1] = above[coff:j + 1]
        bufs[0, mcols + 1:] = np.inf
        regs.checkpoint_sweep(self.xt, self.ypad, head, nsub, bufs, self.states, mcols, self.metric,
                              self.wdiag == 2.0, coff, bounds, self.banded)
        c = self.xt.shape[0]
        block = regs._compiled(rows, c, self.metric, self.wdiag == 2.0, "block", self.banded)
        return _follow_strips(block, self.xt, self.ypad, 2 * coff, bufs, self.states,
                              regs.saves_per_strip(mcols), self.aux, bounds, head, nsub, rows,
                              regs.SAVE_EVERY, mcols, coff, self.xs, self.ys, self.metric, self.wdiag, i, j,
                              out_i, out_j, k)
