"""Wide register strips: whole-row symmetric1 distance sweeps with 4-lane (256-bit) vectors.

Why.  The 2-lane strips of ``_register_strips`` hold 10 rows in 5 vectors; each step's five vectors
depend on the step before through a minimum, a minimum and an add, and five such chains are too few
for this core's floating-point pipes (independent chains of exactly a cell's arithmetic: 0.29 ns/cell
with 5 chains of 2 lanes, 0.27 with 4 chains of 4 lanes; ``benchmarks/dtw_floor_bench.py`` measures
the arithmetic's floors).  More 2-lane vectors do not fit the 16 vector registers.  A 256-bit vector
holds 4 rows in one register, and Zen 1 executes it as two independent 128-bit halves: 4 vectors give
16 rows in 12 registers (no spills), and the per-step load, shuffle and store are shared by 16 cells
instead of 10.  Measured, N = M = 10 000, univariate, CPU time, in one run: 0.291 ns/cell against 0.315
for the 2-lane strips; 12 rows 0.308, 20 rows 0.296 (spills).  The bound is the floating-point µop rate
(about 3.25 per cycle sustained; 2.5 µops per cell of arithmetic plus about 0.3 for each step's
extract, unpack, insert and store at 16 rows).

Layout (as ``_register_strips``, with 4 lanes): vector ``k`` holds rows ``k + BLOCK[l] K`` in lane
``l`` (``K`` vectors, ``R = 4K`` rows: lane ``l`` sweeps block ``BLOCK[l]`` of K rows); row ``r`` is at
column ``t - r`` at step ``t``.  The upper neighbour of a lane of vector ``k >= 1`` is the same lane of
vector ``k - 1``; vector 0's are the row above the strip (block 0, from the buffer) and the last rows of
blocks 0-2 in the last vector.  With the blocks in lane order 2, 0 | 3, 1 those are (lane 3, above |
lanes 0, 1): one unpack-high of the last vector's high half with the buffer (a folded load) and one
128-bit insert of its low half.  The natural order needs a rotation across the halves, vpermpd and a
blend, which LLVM picks for any order unless the high half is made opaque; the order 0, 2 | 1, 3
(above, lane 2 | lanes 0, 1) needs a separate load of the row above (0.300 instead of 0.291 ns/cell).
The strip's last row (block 3, lane 2) is stored one step late from the high half already extracted.
The reference is read as ``wide_reference`` interleaves it: for each position ``q`` the four samples
``y[q - BLOCK[l] K]``, so one aligned load fills a vector.  The state is in the pair-minimum form of
``_register_strips.emit_pair_loop`` (each vector's last value and the minimum of the two values above it),
unrolled by two steps.  Same minimum of the same three values and the same local cost as the other
kernels, so the same bits (checked bit for bit against the anti-diagonal kernel).
"""

from __future__ import annotations

from functools import cache

import numpy as np
from numba import njit
from numpy.typing import NDArray

from ._register_strips import (
    _NO_AUX,
    _NO_BOUNDS,
    MAX_CHANNELS,
    Kernel,
    _jit_address,
    emit_cell_cost,
    emit_kernel_close,
    emit_kernel_open,
    emit_pair_cells,
    emit_pair_loop,
    emit_strips_head,
    invoke,
)

LANES = 4
VECTORS = 4
ROWS = LANES * VECTORS  # rows per wide strip
# Lane l holds rows k + BLOCK[l] K (see the module docstring and step()).
BLOCK = (2, 0, 3, 1)  # the halves in step() are built for this order
LANE_OF_BLOCK = tuple(BLOCK.index(b) for b in range(LANES))
_INF = "0x7FF0000000000000"
_V = f"<{LANES} x double>"
_VINF = "<" + ", ".join([f"double {_INF}"] * LANES) + ">"


def _ir(k_vec: int, channels: int, metric: int) -> str:
    """LLVM IR of ``nsub`` wide strips of ``4 k_vec`` rows from row ``r0`` (signature of
    ``_register_strips``' kernels; ``aux``, ``t0``, ``t1`` and ``bounds`` unused).  ``buf`` is one row
    buffer (``[0]`` column -1, ``[1 + j]`` column j, R - 1 times +inf, a scratch slot), advanced in place."""
    rows = LANES * k_vec
    lines: list[str] = []
    e = lines.append
    emit_kernel_open(e, _V)
    e("entry:")
    e(f"  %scratch = add i64 %m, {rows}")
    e(f"  %nsteps = add i64 %m, {rows - 1}")
    emit_strips_head(e, rows)
    for c in range(channels):
        e(f"  %xr{c}0 = mul i64 %xstride, {c}")
        e(f"  %xr{c} = add i64 %xr{c}0, %row")
        e(f"  %yo{c} = mul i64 %ystride, {c}")
        for k in range(k_vec):
            prev = "poison"
            for lane in range(LANES):
                e(f"  %xi{c}_{k}_{lane} = add i64 %xr{c}, {k + BLOCK[lane] * k_vec}")
                e(f"  %xp{c}_{k}_{lane} = getelementptr double, ptr %x, i64 %xi{c}_{k}_{lane}")
                e(f"  %xv{c}_{k}_{lane} = load double, ptr %xp{c}_{k}_{lane}")
                e(f"  %X{c}_{k}_{lane} = insertelement {_V} {prev}, double %xv{c}_{k}_{lane}, i32 {lane}")
                prev = f"%X{c}_{k}_{lane}"
    e("  %corner = load double, ptr %buf")  # column -1 of the row above
    e(f"  %U0init = insertelement {_V} {_VINF}, double %corner, i32 {LANE_OF_BLOCK[0]}")

    def x_of(c: int, k: int) -> str:
        return f"%X{c}_{k}_{LANES - 1}"

    def local_cost(k: int, sfx: str) -> str:
        # align 8 (emit_cell_cost): any array works; wide_reference makes it 32, so no load splits a line
        yptrs = []
        for c in range(channels):
            e(f"  %yi{c}_{k}{sfx} = sub i64 %q4{c}{sfx}, {LANES * k}")
            e(f"  %yp{c}_{k}{sfx} = getelementptr double, ptr %y, i64 %yi{c}_{k}{sfx}")
            yptrs.append(f"%yp{c}_{k}{sfx}")
        return emit_cell_cost(e, _V, channels, metric, [x_of(c, k) for c in range(channels)], yptrs,
                              f"{k}{sfx}")

    def step(sfx: str, t: str, ns: list[str], ws: list[str], u0p: str) -> tuple[list[str], list[str], str]:
        # One step (emit_pair_cells has the arguments).  Vector 0's upper neighbours: lane l (block
        # BLOCK[l]) takes the row above (block 0) or the last row of the block before, in the last
        # vector: with BLOCK = (2, 0 | 3, 1) that is (lane 3, the row above | lanes 0, 1) = (unpack-high
        # of the last vector's high half with buf[t..t+1], whose second value is the row above at
        # column t | the low half as it is).  The high half goes through an opaque copy: otherwise LLVM
        # folds the pieces back into one 4-lane shuffle and lowers it as vpermpd and a blend (5 µops on
        # Zen 1 instead of 2).
        e(f"  %upp{sfx} = getelementptr double, ptr %buf, i64 {t}")
        e(f"  %upm{sfx} = load <2 x double>, ptr %upp{sfx}, align 8")
        last = ns[k_vec - 1]
        e(f"  %nlo{sfx} = shufflevector {_V} {last}, {_V} poison, <2 x i32> <i32 0, i32 1>")
        e(f"  %nhi0{sfx} = shufflevector {_V} {last}, {_V} poison, <2 x i32> <i32 2, i32 3>")
        e(f'  %nhi{sfx} = call <2 x double> asm "", "=x,0"(<2 x double> %nhi0{sfx})')
        e(f"  %ulo{sfx} = shufflevector <2 x double> %nhi{sfx}, <2 x double> %upm{sfx}, "
          "<2 x i32> <i32 1, i32 3>")
        e(f"  %U0{sfx} = shufflevector <2 x double> %ulo{sfx}, <2 x double> %nlo{sfx}, "
          "<4 x i32> <i32 0, i32 1, i32 2, i32 3>")
        e(f"  %q{sfx} = add i64 {t}, {rows - 1}")
        for c in range(channels):
            e(f"  %q4a{c}{sfx} = shl i64 %q{sfx}, 2")
            e(f"  %q4{c}{sfx} = add i64 %q4a{c}{sfx}, %yo{c}")
        out_n, out_w = emit_pair_cells(e, _V, k_vec, sfx, ns, ws, u0p, f"%U0{sfx}",
                                       lambda k: local_cost(k, sfx))
        # The strip's last row (block 3: lane 2, the high half's first) reached column t - 1 - (R - 1)
        # at the previous step: buf[1 + that] (the half is at hand; the last step's value is stored
        # after the loop).  Left of column -1 the store goes to the scratch slot.
        e(f"  %last{sfx} = extractelement <2 x double> %nhi{sfx}, i32 {LANE_OF_BLOCK[LANES - 1] - 2}")
        e(f"  %oi{sfx} = sub i64 {t}, {rows - 1}")
        e(f"  %ok{sfx} = icmp sge i64 %oi{sfx}, 0")
        e(f"  %oi2{sfx} = select i1 %ok{sfx}, i64 %oi{sfx}, i64 %scratch")
        e(f"  %op{sfx} = getelementptr double, ptr %buf, i64 %oi2{sfx}")
        e(f"  store double %last{sfx}, ptr %op{sfx}")
        return out_n, out_w, f"%U0{sfx}"

    nf = emit_pair_loop(e, _V, _VINF, k_vec, "sub", [_VINF] * k_vec, "%U0init", step)
    # the last step's last row: column M - 1, buf[M]
    e(f"  %finv = extractelement {_V} {nf[k_vec - 1]}, i32 {LANE_OF_BLOCK[LANES - 1]}")
    e("  %finp = getelementptr double, ptr %buf, i64 %m")
    e("  store double %finv, ptr %finp")
    e("  br label %subend")
    e("subend:")
    e(f"  store double {_INF}, ptr %buf")  # column -1 of the next strip's row above
    emit_kernel_close(e)
    return "\n".join(lines)


@cache
def _compiled(k_vec: int, channels: int, metric: int) -> Kernel:
    return _jit_address(_ir(k_vec, channels, metric))


# Rows per wide strip by channel count: more channels need more x vectors, which spill at 16 rows.
# Measured at N = M = 6000, CPU time, ns/cell (8 / 12 / 16 rows; the 10-row 2-lane strips):
# 2 channels 0.544 / 0.494 / 0.519 (0.545); 3 channels 0.731 / 0.723 / 0.730 (0.755);
# 4 channels 0.912 / 0.940 / 0.954 (0.971).
_ROWS_FOR_CHANNELS = {1: ROWS, 2: 12, 3: 12, 4: 8}


def rows_for(channels: int) -> int:
    """Rows per wide strip for this many channels (1 to 4)."""
    return _ROWS_FOR_CHANNELS[channels]


def supported(channels: int, symmetric2: bool) -> bool:
    """Whether wide strips cover this distance sweep (symmetric1, whole rows, 1 to 4 channels)."""
    return not symmetric2 and 1 <= channels <= MAX_CHANNELS


@njit(cache=True, nogil=True)
def wide_reference(yt: NDArray[np.float64], rows: int = ROWS) -> NDArray[np.float64]:
    """The reference as the wide kernel reads it: channels × 4(M + 2(R-1)), for each sample position
    ``q`` (from -(R-1)) the four samples ``y[q - BLOCK[l] K]``, ``K = R / 4`` (zero outside 0..M-1).
    ``yt`` is channels × M (any layout).  Compiled (numpy took 20 µs at M = 1000, a tenth of a
    1000 × 1000 sweep's 4 % gain)."""
    c, m = yt.shape
    pad = rows - 1
    k_vec = rows // LANES
    width = m + 2 * pad  # positions -(R-1) .. M+R-2
    size = c * width * LANES
    # 64-byte aligned, so that no 32-byte load splits a cache line
    raw = np.zeros(size + 8)
    start = (64 - raw.ctypes.data % 64) % 64 // 8
    out = raw[start:start + size].reshape((c, width * LANES))
    for ch in range(c):
        for lane in range(LANES):
            lag = BLOCK[lane] * k_vec
            for q in range(min(m, width - pad - lag)):
                out[ch, LANES * (q + pad + lag) + lane] = yt[ch, q]
    return out


def row_buffer(m: int, rows: int = ROWS) -> NDArray[np.float64]:
    """A buffer for wide strips of ``rows`` rows (and for every shorter strip)."""
    return np.full(m + rows + 1, np.inf)


def sweep(xt: NDArray[np.float64], ywide: NDArray[np.float64], r0: int, nrows: int, buf: NDArray[np.float64],
          metric: int, rows: int = ROWS) -> int:
    """Advance ``buf`` from row ``r0 - 1`` by as many whole wide strips as fit in ``nrows`` rows;
    returns the rows swept.  ``ywide`` is ``wide_reference(y, rows)``; ``buf`` a ``row_buffer`` (the
    caller sets ``buf[0]``, the corner, before the first strip; afterwards it is +inf)."""
    nsub = nrows // rows
    if nsub == 0:
        return 0
    c, n = xt.shape
    m = ywide.shape[1] // LANES - 2 * (rows - 1)
    if (rows % LANES or ywide.shape[0] != c or buf.shape[0] < m + rows + 1 or r0 + nsub * rows > n
            or not (xt.flags.c_contiguous and ywide.flags.c_contiguous)):
        raise ValueError("wide register strip: inconsistent shapes")
    invoke(_compiled(rows // LANES, c, metric), xt, ywide, 0, buf, m, r0, nsub, _NO_AUX, 0, 0, _NO_BOUNDS)
    buf[m + 1:] = np.inf
    return nsub * rows
