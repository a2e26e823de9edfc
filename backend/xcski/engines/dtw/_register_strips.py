"""Register-resident DTW strips: the fast forward sweep for unbanded distances and path checkpoints.

Why a second kernel.  The anti-diagonal kernels of ``_kernels`` keep three diagonals in L1 and read
every neighbour from memory: five loads and a store per cell, which bounds them at 1.25 cycles/cell
on this machine's load ports (0.68 ns/cell measured at N = 100 000).  Here a strip of ``R`` rows is
held in vector registers instead, skewed so that row ``r`` of the strip is at column ``t - r`` at step
``t``.  Then

* the left neighbour ``g(i, j-1)`` of every row is the row's own value from the previous step,
* the upper neighbour ``g(i-1, j)`` is the row above's previous value.  A 2-lane vector ``k`` holds
  rows ``k`` and ``k + K`` (``K = ceil(R/2)``; an odd strip's last lane is a dummy row), so the row
  above each lane is the same lane of vector ``k - 1``: no shuffle, except for vector 0, whose lanes
  take the row above the strip (read from memory, one value per step) and row ``K - 1``;
* the diagonal neighbour ``g(i-1, j-1)`` is the upper neighbour of the previous step, so it costs
  nothing,

and per cell only the sample of ``y`` is loaded (``padded_reference`` interleaves ``y[q]`` with
``y[q - K]``, so one load fills both lanes).  The strip's last row is written back into the same
buffer it read the row above from (a step writes a column the steps after it no longer read), so strips
chain in place.

Cost per vector and step: subtract, absolute value, two minima, add: 5 floating-point µops for 2
cells, plus one shuffle per step.  Zen 1 issues 4 per cycle, so the floor is 0.65 cycles/cell
(0.325 ns at 2 GHz), and the kernel is there: measured at M = 100 000, univariate symmetric1, CPU time,
``R = 8`` 0.35 ns/cell, **10: 0.33**, 12: 0.33, 14: 0.34, 16: 0.41 (the state spills from the 16
vector registers).  With neighbouring rows in a vector (rows 2k, 2k+1; a shuffle per vector) it was
0.36.  Symmetric2 (one more add and a compare) 0.49; 2 channels 0.55, 3 channels 0.78 ns/cell.  Each
channel adds a subtract, an absolute value and an add, so 3 channels take 11.2 µops per 2 cells
instead of 5.2: with the arithmetic as the bound, 2.15x the univariate time is the floor for them.

Numba does not vectorise this (the same strip as an unrolled loop of scalars ran at 1.0 ns/cell), so
the kernel is written in LLVM IR and compiled by llvmlite, the LLVM binding numba itself is built on
(no compiler needed at install time; about 30 ms per variant, once per process).

Arithmetic is the same as the numba kernels' cell for cell:

* symmetric1: ``min(a + d, b + d, c + d) == min(a, b, c) + d`` exactly, since rounding is monotone;
* symmetric2: ``min(g(i-1,j-1) + 2d, min(g(i,j-1), g(i-1,j)) + d)`` with ``2d = d + d`` (exact);
* the local cost sums the channels in index order, as ``_fill_cost`` (and scipy's cdist) do.

Cells left of column 0 and right of column M-1 are computed too (the skew makes the first and last
``R - 1`` steps partial).  Left of column 0 every input is +inf, so they stay +inf; right of column M-1
they are garbage that nothing left of them reads.  ``y`` is padded with zeros so those reads stay in
bounds.
"""

from __future__ import annotations

import ctypes
import threading
from collections.abc import Callable
from functools import cache

import numpy as np
from numpy.typing import NDArray

ROWS = 10  # rows per register strip (5 vectors of 2 lanes; measured best, see the docstring)

METRIC_MANHATTAN = 0
METRIC_EUCLIDEAN = 1
METRIC_SQEUCLIDEAN = 2
MAX_CHANNELS = 4

_INF = "0x7FF0000000000000"
_V = "<2 x double>"
_VINF = f"<double {_INF}, double {_INF}>"

SAVE_EVERY = 64  # checkpoint mode: register state saved every this many steps (a power of two)

# void strip(ptr x, i64 xstride, ptr y, i64 ystride, ptr buf, i64 m, i64 r0, i64 nsub,
#            ptr aux, i64 t0, i64 t1)
_Signature = Callable[..., None]


def _ir(rows: int, channels: int, metric: int, symmetric2: bool, mode: str = "sweep") -> str:
    """LLVM IR of ``nsub`` register strips of ``rows`` rows from row ``r0``.

    ``x``: channels × N (row stride ``xstride``); ``y``: channels × 2(M + 2(R-1)) (row stride
    ``ystride``) as ``padded_reference`` builds it, so vector ``k`` at step ``t`` loads the pair at
    ``2(t - k + R - 1)``: ``(y[t - k], y[t - k - K])``, its rows' columns.  A row buffer has
    ``L = M + R + 1`` doubles:
    ``[0]`` the corner cell (column -1), ``[1 + j]`` the row, then R - 1 times +inf (read as the row
    above beyond column M-1) and one scratch slot for the stores of the first R - 2 steps.

    Modes:

    * ``sweep``: ``buf`` is one row buffer, advanced in place from row r0 - 1 to the last row swept.
    * ``checkpoint``: ``buf`` holds nsub + 1 row buffers; strip s reads buffer s and writes its last row
      into buffer s + 1 (whose corner and padding the caller fills with +inf).  At every step t that is
      a multiple of ``SAVE_EVERY`` the strip's state (R values of the previous step, then R diagonal
      neighbours) goes to ``aux[(s * nsave + t / SAVE_EVERY) * 2R ...]``, ``nsave = ceil((M+R-1)/64)``.
    * ``block``: one strip (nsub = 1) restarted at step ``t0`` from the state at ``aux[0 .. 2R)`` and run
      to step ``t1 - 1``; every value is stored, ``aux[2R + (t - t0) * R + r]``; nothing else is written.
    """
    if rows < 1:
        raise ValueError("rows must be positive")
    if mode not in ("sweep", "checkpoint", "block"):
        raise ValueError(f"unknown mode {mode!r}")
    k_vec = (rows + 1) // 2  # an odd strip's last lane is a dummy row (a copy of the last row's x)
    # Vector k holds rows k (lane 0) and k + K (lane 1), K = ceil(R/2).  The upper neighbours of vector
    # k >= 1 are then vector k - 1 itself; only vector 0 needs a shuffle (see %U0).
    up = ["%U0"] + [f"%C{k - 1}" for k in range(1, k_vec)]
    lines: list[str] = []
    e = lines.append
    e("declare <2 x double> @llvm.fabs.v2f64(<2 x double>)")
    e("declare <2 x double> @llvm.sqrt.v2f64(<2 x double>)")
    e("define void @strip(ptr noalias %x, i64 %xstride, ptr noalias %y, i64 %ystride, ptr noalias %buf, "
      "i64 %m, i64 %r0, i64 %nsub, ptr noalias %aux, i64 %t0, i64 %t1) nounwind {")
    e("entry:")
    e(f"  %tend = add i64 %m, {rows - 1}")
    e(f"  %scratch = add i64 %m, {rows}")
    e(f"  %len = add i64 %m, {rows + 1}")
    e(f"  %nsv0 = add i64 %m, {rows - 2}")  # nsave = ceil((M + R - 1) / T) = (M + R - 2) / T + 1
    e(f"  %nsv1 = udiv i64 %nsv0, {SAVE_EVERY}")
    e("  %nsv = add i64 %nsv1, 1")
    if mode == "block":
        e("  %tstart = add i64 %t0, 0")
        e("  %tstop = add i64 %t1, 0")
        e("  %empty = icmp sge i64 %t0, %t1")
    else:
        e("  %tstart = add i64 0, 0")
        e("  %tstop = add i64 %tend, 0")
        e("  %empty = icmp sle i64 %nsub, 0")
    e("  br i1 %empty, label %exit, label %sub")
    e("sub:")
    e("  %s = phi i64 [0, %entry], [%s.next, %subend]")
    e(f"  %srow = mul i64 %s, {rows}")
    e("  %row = add i64 %r0, %srow")
    if mode == "checkpoint":
        e("  %inoff = mul i64 %s, %len")
        e("  %inb = getelementptr double, ptr %buf, i64 %inoff")
        e("  %outb = getelementptr double, ptr %inb, i64 %len")
        e("  %svs = mul i64 %s, %nsv")
    else:
        e("  %inb = getelementptr double, ptr %buf, i64 0")
        e("  %outb = getelementptr double, ptr %buf, i64 0")
    # x vectors (rows 2k, 2k+1 of the strip) for every channel: constant over the strip.
    for c in range(channels):
        e(f"  %xo{c} = mul i64 %xstride, {c}")
        e(f"  %xr{c} = add i64 %xo{c}, %row")
        for k in range(k_vec):
            # lane 0: row k, lane 1: row k + K
            e(f"  %xa{c}_{k} = add i64 %xr{c}, {k}")
            e(f"  %xpa{c}_{k} = getelementptr double, ptr %x, i64 %xa{c}_{k}")
            e(f"  %xva{c}_{k} = load double, ptr %xpa{c}_{k}")
            e(f"  %xb{c}_{k} = add i64 %xr{c}, {min(k + k_vec, rows - 1)}")
            e(f"  %xpb{c}_{k} = getelementptr double, ptr %x, i64 %xb{c}_{k}")
            e(f"  %xvb{c}_{k} = load double, ptr %xpb{c}_{k}")
            e(f"  %xh{c}_{k} = insertelement {_V} poison, double %xva{c}_{k}, i32 0")
            e(f"  %X{c}_{k} = insertelement {_V} %xh{c}_{k}, double %xvb{c}_{k}, i32 1")
    if mode == "block":
        for k in range(k_vec):
            e(f"  %sc{k} = getelementptr double, ptr %aux, i64 {2 * k}")
            e(f"  %C{k}init = load {_V}, ptr %sc{k}, align 8")
            e(f"  %sp{k} = getelementptr double, ptr %aux, i64 {rows + 2 * k}")
            e(f"  %P{k}init = load {_V}, ptr %sp{k}, align 8")
    else:
        e("  %corner = load double, ptr %inb")
        e(f"  %P0init = insertelement {_V} {_VINF}, double %corner, i32 0")
    e("  br label %loop")
    e("loop:")
    e("  %t = phi i64 [%tstart, %sub], [%t.next, %body]")
    for k in range(k_vec):
        cinit = f"%C{k}init" if mode == "block" else _VINF
        pinit = f"%P{k}init" if mode == "block" else ("%P0init" if k == 0 else _VINF)
        e(f"  %C{k} = phi {_V} [{cinit}, %sub], [%N{k}, %body]")  # this row, previous step: left
        e(f"  %P{k} = phi {_V} [{pinit}, %sub], [{up[k]}, %body]")  # diagonal: last step's upper one
    if mode == "checkpoint":
        e(f"  %tm = and i64 %t, {SAVE_EVERY - 1}")
        e("  %due = icmp eq i64 %tm, 0")
        e("  br i1 %due, label %save, label %body")
        e("save:")
        e(f"  %slot = udiv i64 %t, {SAVE_EVERY}")
        e("  %sidx = add i64 %svs, %slot")
        e(f"  %soff = mul i64 %sidx, {2 * rows}")
        e("  %sbase = getelementptr double, ptr %aux, i64 %soff")
        for k in range(k_vec):
            e(f"  %wc{k} = getelementptr double, ptr %sbase, i64 {2 * k}")
            e(f"  store {_V} %C{k}, ptr %wc{k}, align 8")
            e(f"  %wp{k} = getelementptr double, ptr %sbase, i64 {rows + 2 * k}")
            e(f"  store {_V} %P{k}, ptr %wp{k}, align 8")
        e("  br label %body")
    else:
        e("  br label %body")
    e("body:")
    e("  %tn = add i64 %t, 1")
    e("  %upp = getelementptr double, ptr %inb, i64 %tn")
    e("  %up = load double, ptr %upp")
    e(f"  %upv = insertelement {_V} poison, double %up, i32 0")
    # Upper neighbours: row k - 1 is the same lane of the previous vector, except for row 0 (the row
    # above the strip) and row K, the upper lane's first row, whose neighbour is row K - 1.
    e(f"  %U0 = shufflevector {_V} %upv, {_V} %C{k_vec - 1}, <2 x i32> <i32 0, i32 2>")
    e(f"  %q = add i64 %t, {rows - 1}")
    e("  %q2 = shl i64 %q, 1")
    for c in range(channels):
        e(f"  %yo{c} = mul i64 %ystride, {c}")
        e(f"  %yq{c} = add i64 %yo{c}, %q2")
    for k in range(k_vec):
        acc = ""
        for c in range(channels):
            e(f"  %yi{c}_{k} = sub i64 %yq{c}, {2 * k}")
            e(f"  %yp{c}_{k} = getelementptr double, ptr %y, i64 %yi{c}_{k}")
            e(f"  %Y{c}_{k} = load {_V}, ptr %yp{c}_{k}, align 8")
            e(f"  %df{c}_{k} = fsub {_V} %X{c}_{k}, %Y{c}_{k}")
            if metric == METRIC_MANHATTAN:
                e(f"  %t{c}_{k} = call {_V} @llvm.fabs.v2f64({_V} %df{c}_{k})")
            else:
                e(f"  %t{c}_{k} = fmul {_V} %df{c}_{k}, %df{c}_{k}")
            if c == 0:
                acc = f"%t{c}_{k}"  # 0.0 + t is t exactly
            else:
                e(f"  %s{c}_{k} = fadd {_V} {acc}, %t{c}_{k}")
                acc = f"%s{c}_{k}"
        if metric == METRIC_EUCLIDEAN:
            e(f"  %sq{k} = call {_V} @llvm.sqrt.v2f64({_V} {acc})")
            acc = f"%sq{k}"
        d = acc
        if not symmetric2:
            e(f"  %c1{k} = fcmp olt {_V} %P{k}, %C{k}")
            e(f"  %m1{k} = select <2 x i1> %c1{k}, {_V} %P{k}, {_V} %C{k}")
            e(f"  %c2{k} = fcmp olt {_V} %m1{k}, {up[k]}")
            e(f"  %m2{k} = select <2 x i1> %c2{k}, {_V} %m1{k}, {_V} {up[k]}")
            e(f"  %N{k} = fadd {_V} %m2{k}, {d}")
        else:
            e(f"  %c1{k} = fcmp olt {_V} %C{k}, {up[k]}")
            e(f"  %m1{k} = select <2 x i1> %c1{k}, {_V} %C{k}, {_V} {up[k]}")
            e(f"  %b{k} = fadd {_V} %m1{k}, {d}")
            e(f"  %dd{k} = fadd {_V} {d}, {d}")
            e(f"  %a{k} = fadd {_V} %P{k}, %dd{k}")
            e(f"  %c2{k} = fcmp olt {_V} %a{k}, %b{k}")
            e(f"  %N{k} = select <2 x i1> %c2{k}, {_V} %a{k}, {_V} %b{k}")
    if mode == "block":
        e("  %vt = sub i64 %t, %t0")
        e(f"  %vo = mul i64 %vt, {rows}")
        e(f"  %vo2 = add i64 %vo, {2 * rows}")
        for k in range(k_vec):
            for lane, r in ((0, k), (1, k + k_vec)):
                if r >= rows:
                    continue
                e(f"  %ve{k}_{lane} = extractelement {_V} %N{k}, i32 {lane}")
                e(f"  %vi{k}_{lane} = add i64 %vo2, {r}")
                e(f"  %vp{k}_{lane} = getelementptr double, ptr %aux, i64 %vi{k}_{lane}")
                e(f"  store double %ve{k}_{lane}, ptr %vp{k}_{lane}")
    else:
        # The strip's last row reached column t - (R - 1): store it at out[1 + t - (R - 1)].  The first
        # R - 2 steps have no such column; they store into the scratch slot instead of branching.
        r_last = rows - 1
        v_last, lane_last = (r_last - k_vec, 1) if r_last >= k_vec else (r_last, 0)
        e(f"  %last = extractelement {_V} %N{v_last}, i32 {lane_last}")
        e(f"  %oi = sub i64 %t, {rows - 2}")
        e("  %ok = icmp sgt i64 %oi, 0")
        e("  %oi2 = select i1 %ok, i64 %oi, i64 %scratch")
        e("  %op = getelementptr double, ptr %outb, i64 %oi2")
        e("  store double %last, ptr %op")
    e("  %t.next = add i64 %t, 1")
    e("  %tdone = icmp eq i64 %t.next, %tstop")
    e("  br i1 %tdone, label %subend, label %loop")
    e("subend:")
    if mode == "sweep":
        e(f"  store double {_INF}, ptr %buf")  # corner of the next strip: column -1 is outside the matrix
    e("  %s.next = add i64 %s, 1")
    done = "true" if mode == "block" else "%sdone0"
    if mode != "block":
        e("  %sdone0 = icmp eq i64 %s.next, %nsub")
    e(f"  br i1 {done}, label %exit, label %sub")
    e("exit:")
    e("  ret void")
    e("}")
    return "\n".join(lines)


_lock = threading.Lock()
_engines: list[object] = []  # compiled code lives as long as its execution engine


@cache
def _compiled(rows: int, channels: int, metric: int, symmetric2: bool, mode: str = "sweep") -> _Signature:
    import llvmlite.binding as llvm

    with _lock:
        llvm.initialize_native_target()
        llvm.initialize_native_asmprinter()
        module = llvm.parse_assembly(_ir(rows, channels, metric, symmetric2, mode))
        module.verify()
        machine = llvm.Target.from_default_triple().create_target_machine(
            cpu=llvm.get_host_cpu_name(), features=llvm.get_host_cpu_features().flatten(), opt=3)
        passes = llvm.create_pass_builder(machine, llvm.create_pipeline_tuning_options(speed_level=3))
        passes.getModulePassManager().run(module, passes)
        engine = llvm.create_mcjit_compiler(module, machine)
        engine.finalize_object()
        _engines.append(engine)
        address = engine.get_function_address("strip")
    i64 = ctypes.c_int64
    # ctypes releases the GIL during the call, so dtw_many's threads run strips in parallel.
    ptr = ctypes.c_void_p
    return ctypes.CFUNCTYPE(None, ptr, i64, ptr, i64, ptr, i64, i64, i64, ptr, i64, i64)(address)


def supported(channels: int, window: int | None) -> bool:
    """Whether the register kernel covers this problem (no band; the band kernels are memory-bound
    anyway and already proportional to the band)."""
    return window is None and 1 <= channels <= MAX_CHANNELS


def head_end(r0: int, r1: int, rows: int = ROWS) -> int:
    """First row of the register strips in rows ``r0..r1-1``: the rows before it (row 0, which holds the
    path start, and the remainder of whole strips) are left to the anti-diagonal kernel."""
    start = r0 + (1 if r0 == 0 else 0)
    return start + (r1 - start) % rows


def whole_strips(height: int, rows: int = ROWS) -> int:
    """``height`` rounded down to whole register strips (so only the first and last get head rows)."""
    return max(rows, height - height % rows) if height >= rows else height


def padded_reference(yt: NDArray[np.float64], rows: int = ROWS) -> NDArray[np.float64]:
    """The reference as the kernel reads it: channels × 2(M + 2(R-1)), for each sample position
    ``q`` (from -(R-1)) the pair ``(y[q], y[q - K])``, K = ceil(R/2) (zero outside 0..M-1), so that
    one aligned load gives both lanes of a vector (rows k and k + K lag K columns behind each other)."""
    c, m = yt.shape
    pad = rows - 1
    ext = np.zeros((c, m + 2 * pad))
    ext[:, pad:pad + m] = yt
    out = np.zeros((c, 2 * ext.shape[1]))
    out[:, 0::2] = ext
    lag = (rows + 1) // 2
    out[:, 2 * lag + 1::2] = ext[:, :ext.shape[1] - lag]
    return out


def row_buffer(m: int, rows: int = ROWS) -> NDArray[np.float64]:
    """A strip buffer for M columns: ``buf[0]`` corner, ``buf[1:M+1]`` the row, +inf padding, scratch."""
    return np.full(m + rows + 1, np.inf)


def sweep(xt: NDArray[np.float64], ypad: NDArray[np.float64], r0: int, nrows: int, buf: NDArray[np.float64],
          metric: int, symmetric2: bool, rows: int = ROWS) -> int:
    """Advance ``buf`` (a row buffer for at least ``rows``-row strips) from row ``r0 - 1`` to row
    ``r0 + k - 1`` for the largest multiple ``k`` of ``rows`` not above ``nrows``; returns ``k``.
    ``ypad`` is ``padded_reference(y, rows)``.  The caller sets ``buf[0]`` (the corner) before the
    first strip; afterwards it is +inf.  Arrays must be C-contiguous float64."""
    nsub = nrows // rows
    if nsub == 0:
        return 0
    c, n = xt.shape
    m = ypad.shape[1] // 2 - 2 * (rows - 1)
    if ypad.shape[0] != c or buf.shape[0] < m + rows + 1 or r0 + nsub * rows > n:
        raise ValueError("register strip: inconsistent shapes")
    fn = _compiled(rows, c, metric, symmetric2)
    fn(xt.ctypes.data, n, ypad.ctypes.data, ypad.shape[1], buf.ctypes.data, m, r0, nsub, None, 0, 0)
    buf[m + 1:] = np.inf  # padding again (a buffer made for taller strips has the scratch slot inside it)
    return nsub * rows


def saves_per_strip(mcols: int, rows: int = ROWS) -> int:
    """Register states a checkpoint strip saves over ``mcols`` columns (steps 0, 64, ... < M + R - 1)."""
    return (mcols + rows - 2) // SAVE_EVERY + 1


def checkpoint_sweep(xt: NDArray[np.float64], ypad: NDArray[np.float64], r0: int, nsub: int,
                     buffers: NDArray[np.float64], states: NDArray[np.float64], mcols: int, metric: int,
                     symmetric2: bool, coff: int, rows: int = ROWS) -> None:
    """Sweep ``nsub`` strips from row ``r0`` over columns ``coff..coff+mcols-1`` (``checkpoint`` mode;
    the kernel reads the reference from ``ypad[c, 2*coff:]``, whose padding left of column ``coff``
    is then real samples instead of zeros: finite, and read only left of the edge, where cells are
    +inf whatever they read).

    ``buffers``: (nsub + 1) × (mcols + R + 1), row 0 filled by the caller (corner, row r0 - 1, +inf
    padding); the corners and padding of the others are set here.  ``states``: at least
    ``nsub * saves_per_strip(mcols) * 2R`` doubles."""
    c, n = xt.shape
    width = mcols + rows + 1
    if (buffers.shape[0] < nsub + 1 or buffers.shape[1] != width or not buffers.flags.c_contiguous
            or states.size < nsub * saves_per_strip(mcols, rows) * 2 * rows or r0 + nsub * rows > n):
        raise ValueError("register checkpoint strip: inconsistent shapes")
    buffers[1:nsub + 1, 0] = np.inf
    buffers[1:nsub + 1, mcols + 1:mcols + rows] = np.inf
    m = ypad.shape[1] // 2 - 2 * (rows - 1)
    if not 1 <= mcols <= m - coff or coff < 0:
        raise ValueError("register checkpoint strip: columns out of range")
    fn = _compiled(rows, c, metric, symmetric2, "checkpoint")
    fn(xt.ctypes.data, n, ypad.ctypes.data + 16 * coff, ypad.shape[1], buffers.ctypes.data, mcols, r0, nsub,
       states.ctypes.data, 0, 0)
