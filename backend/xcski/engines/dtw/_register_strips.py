"""Register-resident DTW strips: the forward sweeps of distances and paths, with or without a band.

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
cells, plus a shuffle, a load and a store per step (10 cells).  Measured on this machine (EPYC, Zen 1;
``benchmarks/dtw_floor_bench.py`` and the latency loops quoted there): the core runs at 2.96 GHz under
load (not the 2.0 GHz /proc/cpuinfo reports), ``minpd`` issues on two pipes, ``addpd``/``subpd`` on the
two others, so the 5-µop mix peaks at 4 per cycle, 0.21 ns/cell; independent chains of exactly that
mix, ``y`` loaded from memory, sustain 3.2-3.3 µops per cycle: 0.27 ns/cell with 8-10 chains, 0.29
with 5 (a 10-row strip has 5).  That µop rate is the bound: register moves, spill reloads, the
shuffle, load and store of each step count against it too (``_register_wide`` goes further).

Whole-row symmetric1 sweeps (distances) keep per vector its last value and the minimum of the two
values above it (``emit_pair_loop``), unrolled by two steps, so no value moves between registers.  Measured
at N = M = 10 000, univariate, CPU time: ``R = 8`` 0.336 ns/cell (no spills, but the per-step load,
shuffle and store over fewer cells), **10: 0.316**, 12: 0.323, 14: 0.330 (spills).  The previous form
(the previous value and the diagonal per vector, which move one vector down each step: a register
move per vector and step) ran at 0.324 for ``R = 10``, and is still used where the state must be saved
or masked (bands, paths, symmetric2, whose minimum has another shape).  Symmetric2 0.49; 2 channels
0.55, 3 channels 0.76 ns/cell.  Each channel adds a subtract, an absolute value and an add, so 3
channels take 11.2 µops per 2 cells instead of 5.2: with the arithmetic as the bound, 2.15x the
univariate time is the floor for them (``dtw_floor_bench.py`` measures 2.3x for the bare arithmetic).

Numba does not vectorise this (the same strip as an unrolled loop of scalars ran at 1.0 ns/cell), so
the kernel is written in LLVM IR and compiled by llvmlite, the LLVM binding numba itself is built on
(no compiler needed at install time; 30 ms per variant, 120-180 ms for the banded ones, once per
process).

Arithmetic is the same as the numba kernels' cell for cell:

* symmetric1: ``min(a + d, b + d, c + d) == min(a, b, c) + d`` exactly, since rounding is monotone;
* symmetric2: ``min(g(i-1,j-1) + 2d, min(g(i,j-1), g(i-1,j)) + d)`` with ``2d = d + d`` (exact);
* the local cost sums the channels in index order, as ``_fill_cost`` (and scipy's cdist) do.

Cells left of column 0 and right of column M-1 are computed too (the skew makes the first and last
``R - 1`` steps partial).  Left of column 0 every input is +inf, so they stay +inf; right of column M-1
they are garbage that nothing left of them reads.  ``y`` is padded with zeros so those reads stay in
bounds.

Bands (and the pruned columns of a path's back-tracking) take a second variant of the same kernel:
each row's first and last column come in an array, cells outside them are set to +inf during the
first and last steps of a strip (where some row is outside its columns), and the steps between run
unmasked.  Measured 0.38 ns/cell with a ±10 % band at N = 100 000.
"""

from __future__ import annotations

import ctypes
import threading
from collections.abc import Callable
from functools import cache
from typing import Any

import numpy as np
from llvmlite import ir as llir
from numba import njit, types
from numba.extending import intrinsic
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
#            ptr aux, i64 t0, i64 t1, ptr bounds)
Kernel = int  # the address of a compiled @strip (see call_strip)
_P, _I = ctypes.c_void_p, ctypes.c_int64
_KERNEL = ctypes.CFUNCTYPE(None, _P, _I, _P, _I, _P, _I, _I, _I, _P, _I, _I, _P)


Emit = Callable[[str], None]


def emit_kernel_open(e: Emit, vtype: str) -> None:
    """The intrinsics a kernel of ``vtype`` vectors uses and the ``@strip`` definition line, whose
    arguments are ``_KERNEL``'s."""
    lanes = vtype[1:vtype.index(" ")]
    e(f"declare {vtype} @llvm.fabs.v{lanes}f64({vtype})")
    e(f"declare {vtype} @llvm.sqrt.v{lanes}f64({vtype})")
    e("define void @strip(ptr noalias %x, i64 %xstride, ptr noalias %y, i64 %ystride, ptr noalias %buf, "
      "i64 %m, i64 %r0, i64 %nsub, ptr noalias %aux, i64 %t0, i64 %t1, ptr noalias %bounds) nounwind {")


def emit_strips_head(e: Emit, rows: int) -> None:
    """The head of the loop over the ``%nsub`` strips: block ``sub``, strip ``%s``, first row ``%row``."""
    e("  %empty = icmp sle i64 %nsub, 0")
    e("  br i1 %empty, label %exit, label %sub")
    e("sub:")
    e("  %s = phi i64 [0, %entry], [%s.next, %subend]")
    e(f"  %srow = mul i64 %s, {rows}")
    e("  %row = add i64 %r0, %srow")


def emit_kernel_close(e: Emit) -> None:
    """The end of the loop over strips (``%s`` in block ``sub``, from block ``subend``) and of ``@strip``."""
    e("  %s.next = add i64 %s, 1")
    e("  %sdone = icmp eq i64 %s.next, %nsub")
    e("  br i1 %sdone, label %exit, label %sub")
    e("exit:")
    e("  ret void")
    e("}")
PairStep = Callable[[str, str, list[str], list[str], str], tuple[list[str], list[str], str]]


def emit_min(e: Emit, vtype: str, out: str, a: str, b: str) -> None:
    """``out = min(a, b)`` as compare and select (``minpd``): with a tie or NaN it takes ``b``."""
    lanes = vtype[1:vtype.index(" ")]
    e(f"  {out}.c = fcmp olt {vtype} {a}, {b}")
    e(f"  {out} = select <{lanes} x i1> {out}.c, {vtype} {a}, {vtype} {b}")


def emit_cell_cost(e: Emit, vtype: str, channels: int, metric: int, xs: list[str], yptrs: list[str],
                   tag: str) -> str:
    """The local cost of one vector of cells (every kernel's, so that all give the same bits): per
    channel ``x - y`` from the vector at ``yptrs[c]``, its absolute value (or square), summed in channel
    order as ``_fill_cost`` and scipy's cdist do (the first term as it is: ``0 + t`` is ``t``); the
    square root for euclidean.  Returns the value's name."""
    lanes = vtype[1:vtype.index(" ")]
    acc = ""
    for c in range(channels):
        e(f"  %Y{c}_{tag} = load {vtype}, ptr {yptrs[c]}, align 8")
        e(f"  %df{c}_{tag} = fsub {vtype} {xs[c]}, %Y{c}_{tag}")
        if metric == METRIC_MANHATTAN:
            e(f"  %ab{c}_{tag} = call {vtype} @llvm.fabs.v{lanes}f64({vtype} %df{c}_{tag})")
        else:
            e(f"  %ab{c}_{tag} = fmul {vtype} %df{c}_{tag}, %df{c}_{tag}")
        if c == 0:
            acc = f"%ab{c}_{tag}"
        else:
            e(f"  %sm{c}_{tag} = fadd {vtype} {acc}, %ab{c}_{tag}")
            acc = f"%sm{c}_{tag}"
    if metric == METRIC_EUCLIDEAN:
        e(f"  %sq{tag} = call {vtype} @llvm.sqrt.v{lanes}f64({vtype} {acc})")
        acc = f"%sq{tag}"
    return acc


def emit_pair_cells(e: Emit, vtype: str, k_vec: int, sfx: str, ns: list[str], ws: list[str], u0p: str,
                    u0: str, cost: Callable[[int], str]) -> tuple[list[str], list[str]]:
    """One step of a symmetric1 sweep in the pair-minimum form (``emit_pair_loop``), for 2- and 4-lane
    strips alike: ``ns[k]`` = N_k(t-1); ``ws[k]`` (k >= 1) = min(N_{k-1}(t-1), N_{k-1}(t-2)); ``u0p``
    and ``u0``: vector 0's upper neighbours at steps t - 1 and t; ``cost(k)`` emits vector k's local
    cost.  Vectors go from the last to the first, so that each W is read before the vector above
    overwrites it: the register allocator can update them in place.  Returns N(t) and W(t + 1)."""
    out_n = [f"%N{k}{sfx}" for k in range(k_vec)]
    out_w = [""] + [f"%W{k}{sfx}" for k in range(1, k_vec)]
    for k in reversed(range(k_vec)):
        d = cost(k)
        if k == 0:
            # min(min(diagonal, left), upper): the fresh upper value passes one minimum only.
            emit_min(e, vtype, f"%m1{k}{sfx}", u0p, ns[0])
            emit_min(e, vtype, f"%m2{k}{sfx}", f"%m1{k}{sfx}", u0)
        else:
            emit_min(e, vtype, f"%m2{k}{sfx}", ws[k], ns[k])
        e(f"  {out_n[k]} = fadd {vtype} %m2{k}{sfx}, {d}")
        if k + 1 < k_vec:
            emit_min(e, vtype, out_w[k + 1], out_n[k], ns[k])  # what the vector below reads next step
    return out_n, out_w


def emit_pair_loop(e: Emit, vtype: str, vinf: str, k_vec: int, pred: str, cin: list[str], u0init: str,
                   step: PairStep) -> list[str]:
    """Steps 0..%nsteps-1 of a whole-row symmetric1 strip in the pair-minimum form, unrolled by two.

    The plain loop (``_ir``'s ``loop``) keeps, per vector, its previous value C and its diagonal P,
    which at the next step become the diagonal of the vector below: the values move down one register
    per step, and LLVM emits a register move per vector and step (4 of the step's 41 instructions,
    all floating-point µops, whose rate is the bound).  Kept instead: N_k and the pair minimum W_k of
    the vector above (the min of its last two values, the diagonal and upper neighbours of vector k),
    so g = d + min(W_k, N_k): the same minimum of the same three values, so the same bits.  Each
    vector then updates its own two registers, which swap roles every step, hence the unrolling.

    ``step(sfx, t, ns, ws, u0p)`` emits one step (see ``emit_pair_cells``) and returns N, W and vector
    0's upper neighbours.  Emitted after block ``pred``; ends in block ``joinp``, whose names for the
    last step's N are returned."""
    e("  %npair = and i64 %nsteps, -2")
    e("  %gop = icmp slt i64 0, %npair")
    e("  br i1 %gop, label %headp, label %exitp")
    e("headp:")
    e(f"  %tp = phi i64 [0, %{pred}], [%tp.next, %headp]")
    for k in range(k_vec):
        e(f"  %n{k} = phi {vtype} [{cin[k]}, %{pred}], [%N{k}.pb, %headp]")
    for k in range(1, k_vec):
        e(f"  %w{k} = phi {vtype} [{vinf}, %{pred}], [%W{k}.pb, %headp]")
    e(f"  %u0 = phi {vtype} [{u0init}, %{pred}], [%U0.pb, %headp]")
    na, wa, ua = step(".pa", "%tp", [f"%n{k}" for k in range(k_vec)],
                      [vinf] + [f"%w{k}" for k in range(1, k_vec)], "%u0")
    # An opaque copy of t + 1: vector k + 1 at step t + 1 reads the y vector that vector k read at step t;
    # if LLVM sees that, it loads each once for both steps and spills what it keeps.
    e("  %tp1a = add i64 %tp, 1")
    e('  %tp1 = call i64 asm "", "=r,0"(i64 %tp1a)')
    step(".pb", "%tp1", na, wa, ua)
    e("  %tp.next = add i64 %tp, 2")
    e("  %more = icmp slt i64 %tp.next, %npair")
    e("  br i1 %more, label %headp, label %exitp")
    e("exitp:")
    for k in range(k_vec):
        e(f"  %ne{k} = phi {vtype} [{cin[k]}, %{pred}], [%N{k}.pb, %headp]")
    for k in range(1, k_vec):
        e(f"  %we{k} = phi {vtype} [{vinf}, %{pred}], [%W{k}.pb, %headp]")
    e(f"  %ue = phi {vtype} [{u0init}, %{pred}], [%U0.pb, %headp]")
    e("  %odd = icmp ne i64 %npair, %nsteps")
    e("  br i1 %odd, label %lastp, label %joinp")
    e("lastp:")
    nl, _, _ = step(".pl", "%npair", [f"%ne{k}" for k in range(k_vec)],
                    [vinf] + [f"%we{k}" for k in range(1, k_vec)], "%ue")
    e("  br label %joinp")
    e("joinp:")
    for k in range(k_vec):
        e(f"  %nf{k} = phi {vtype} [%ne{k}, %exitp], [{nl[k]}, %lastp]")
    return [f"%nf{k}" for k in range(k_vec)]


def _ir(rows: int, channels: int, metric: int, symmetric2: bool, mode: str = "sweep",
        banded: bool = True) -> str:
    """LLVM IR of ``nsub`` register strips of ``rows`` rows from row ``r0``.

    ``x``: channels × N (row stride ``xstride``); ``y``: channels × 2(M + 2(R-1)) (row stride
    ``ystride``) as ``padded_reference`` builds it, starting at the buffer's column 0, so vector ``k``
    at step ``t`` of a strip starting at column ``c0`` loads the pair at ``2(c0 + t - k + R - 1)``:
    ``(y[c0 + t - k], y[c0 + t - k - K])``, its rows' columns.  A row buffer has ``L = M + R + 1``
    doubles: ``[0]`` column -1, ``[1 + j]`` column j, then R - 1 times +inf (read as the row above
    beyond column M-1) and one scratch slot for stores left of column -1.

    ``bounds`` (int64, nsub × R × 2; read only if ``banded``): the first and last column of every row
    of every strip (the band, or the columns a back-tracking pass recomputes; buffer columns).  Strip s
    starts at the first row's first column ``c0`` and runs ``cend - c0 + R`` steps, ``cend`` the last
    row's last column; row r is at column ``c0 + t - r`` at step t, and cells outside the row's columns
    are set to +inf.  That mask costs a compare and a select per vector, so it runs only over the first
    and last steps, where some row is outside its columns; the steps between run unmasked, in a
    function of their own.  After a strip the 2R - 1 buffer entries right of ``cend`` are set to +inf:
    the next strip reads up to R columns further.  Without ``banded`` every row covers columns
    0..M-1 and one unmasked loop runs ``M + R - 1`` steps.

    Modes:

    * ``sweep``: ``buf`` is one row buffer, advanced in place from row r0 - 1 to the last row swept.
    * ``checkpoint``: ``buf`` holds nsub + 1 row buffers; strip s reads buffer s and writes its last row
      into buffer s + 1.  At every step t that is a multiple of ``SAVE_EVERY`` the strip's state (R
      values of the previous step, then R diagonal neighbours) goes to
      ``aux[(s * nsave + t / SAVE_EVERY) * 2R ...]``, ``nsave = (M + R - 2) / SAVE_EVERY + 1``.
    * ``block``: one strip (nsub = 1) restarted at step ``t0`` from the state at ``aux[0 .. 2R)`` and run
      to step ``t1 - 1``; every value is stored, ``aux[2R + (t - t0) * R + r]``; nothing else is written.
    """
    if rows < 1:
        raise ValueError("rows must be positive")
    if mode not in ("sweep", "checkpoint", "block"):
        raise ValueError(f"unknown mode {mode!r}")
    if mode != "sweep" and rows % 2:
        raise ValueError("saved register states (2R values) need an even strip height")
    k_vec = (rows + 1) // 2  # an odd strip's last lane is a dummy row (a copy of the last row's x)
    # Vector k holds rows k (lane 0) and k + K (lane 1), K = ceil(R/2).  The upper neighbours of vector
    # k >= 1 are then vector k - 1 itself; only vector 0 needs a shuffle (see %U0).
    lane_rows = [(k, min(k + k_vec, rows - 1)) for k in range(k_vec)]  # the dummy copies row R - 1
    lines: list[str] = []
    fast_lines: list[str] = []
    target = [lines]

    def e(line: str) -> None:
        target[0].append(line)

    # A strip's state: the K vectors of the previous step, then the K diagonal vectors (4K doubles).
    def store_state(ptr: str, cs: list[str], ps: list[str], tag: str) -> None:
        for k in range(k_vec):
            e(f"  %ssc{k}{tag} = getelementptr double, ptr {ptr}, i64 {2 * k}")
            e(f"  store {_V} {cs[k]}, ptr %ssc{k}{tag}, align 8")
            e(f"  %ssp{k}{tag} = getelementptr double, ptr {ptr}, i64 {2 * k_vec + 2 * k}")
            e(f"  store {_V} {ps[k]}, ptr %ssp{k}{tag}, align 8")

    def load_state(ptr: str, tag: str) -> tuple[list[str], list[str]]:
        cs, ps = [], []
        for k in range(k_vec):
            e(f"  %lsc{k}{tag} = getelementptr double, ptr {ptr}, i64 {2 * k}")
            e(f"  %lc{k}{tag} = load {_V}, ptr %lsc{k}{tag}, align 8")
            e(f"  %lsp{k}{tag} = getelementptr double, ptr {ptr}, i64 {2 * k_vec + 2 * k}")
            e(f"  %lp{k}{tag} = load {_V}, ptr %lsp{k}{tag}, align 8")
            cs.append(f"%lc{k}{tag}")
            ps.append(f"%lp{k}{tag}")
        return cs, ps

    emit_kernel_open(e, _V)
    e("entry:")
    e(f"  %st = alloca [{4 * k_vec} x double], align 16")  # C then P vectors (odd R: a dummy lane)
    e(f"  %scratch = add i64 %m, {rows}")
    e(f"  %len = add i64 %m, {rows + 1}")
    e(f"  %nsv0 = add i64 %m, {rows - 2}")
    e(f"  %nsv1 = udiv i64 %nsv0, {SAVE_EVERY}")
    e("  %nsv = add i64 %nsv1, 1")
    emit_strips_head(e, rows)
    if not banded:
        # Whole rows: every row covers columns 0..M-1; cells left of column 0 are +inf from their
        # inputs, and those right of M-1 are never read, so no mask loops (they cost 15 % here).
        e("  %c0 = add i64 0, 0")
        e(f"  %nsteps = add i64 %m, {rows - 1}")
    e(f"  %boff = mul i64 %s, {2 * rows}")
    for r in range(rows if banded else 0):
        e(f"  %lop{r} = getelementptr i64, ptr %bounds, i64 %boff")
        e(f"  %lopr{r} = getelementptr i64, ptr %lop{r}, i64 {2 * r}")
        e(f"  %lo{r} = load i64, ptr %lopr{r}")
        e(f"  %hipr{r} = getelementptr i64, ptr %lop{r}, i64 {2 * r + 1}")
        e(f"  %hi{r} = load i64, ptr %hipr{r}")
    if banded:
        e("  %c0 = add i64 %lo0, 0")
        e(f"  %cend = add i64 %hi{rows - 1}, 0")
        e("  %span = sub i64 %cend, %c0")
        e(f"  %nsteps = add i64 %span, {rows}")
    # Row r is inside its columns at step t iff A_r <= t <= B_r.
    for r in range(rows if banded else 0):
        e(f"  %A{r}0 = sub i64 %lo{r}, %c0")
        e(f"  %A{r} = add i64 %A{r}0, {r}")
        e(f"  %B{r}0 = sub i64 %hi{r}, %c0")
        e(f"  %B{r} = add i64 %B{r}0, {r}")
    prev_a, prev_b = "%A0", "%B0"
    for r in range(1, rows if banded else 0):
        e(f"  %ma{r} = icmp sgt i64 %A{r}, {prev_a}")
        e(f"  %tA{r} = select i1 %ma{r}, i64 %A{r}, i64 {prev_a}")
        e(f"  %mb{r} = icmp slt i64 %B{r}, {prev_b}")
        e(f"  %tB{r} = select i1 %mb{r}, i64 %B{r}, i64 {prev_b}")
        prev_a, prev_b = f"%tA{r}", f"%tB{r}"
    if banded:
        e(f"  %tA = add i64 {prev_a}, 0")  # first step with every row right of its first column
        e(f"  %tB = add i64 {prev_b}, 1")  # first step with some row right of its last column
    if mode == "checkpoint":
        e("  %inoff = mul i64 %s, %len")
        e("  %inb = getelementptr double, ptr %buf, i64 %inoff")
        e("  %outb = getelementptr double, ptr %inb, i64 %len")
        e("  %svs = mul i64 %s, %nsv")
    else:
        e("  %inb = getelementptr double, ptr %buf, i64 0")
        e("  %outb = getelementptr double, ptr %buf, i64 0")
    e("  %inc = getelementptr double, ptr %inb, i64 %c0")
    e("  %c02 = shl i64 %c0, 1")
    e("  %yc = getelementptr double, ptr %y, i64 %c02")

    def load_x() -> None:
        for c in range(channels):
            e(f"  %xo{c} = mul i64 %xstride, {c}")
            e(f"  %xr{c} = add i64 %xo{c}, %row")
            for k, (ra, rb) in enumerate(lane_rows):
                e(f"  %xa{c}_{k} = add i64 %xr{c}, {ra}")
                e(f"  %xpa{c}_{k} = getelementptr double, ptr %x, i64 %xa{c}_{k}")
                e(f"  %xva{c}_{k} = load double, ptr %xpa{c}_{k}")
                e(f"  %xb{c}_{k} = add i64 %xr{c}, {rb}")
                e(f"  %xpb{c}_{k} = getelementptr double, ptr %x, i64 %xb{c}_{k}")
                e(f"  %xvb{c}_{k} = load double, ptr %xpb{c}_{k}")
                e(f"  %xh{c}_{k} = insertelement {_V} poison, double %xva{c}_{k}, i32 0")
                e(f"  %X{c}_{k} = insertelement {_V} %xh{c}_{k}, double %xvb{c}_{k}, i32 1")
        for c in range(channels):
            e(f"  %yo{c} = mul i64 %ystride, {c}")

    load_x()
    if mode == "block":
        cin, pin = load_state("%aux", "in")
    else:
        e("  %corner = load double, ptr %inc")  # column c0 - 1 of the row above
        e(f"  %P0init = insertelement {_V} {_VINF}, double %corner, i32 0")
        cin = [_VINF] * k_vec
        pin = ["%P0init"] + [_VINF] * (k_vec - 1)

    cur = ["sub"]

    def local_cost(k: int, sfx: str) -> str:
        # Vector k's local cost at the step with suffix sfx (%q2 set).
        yptrs = []
        for c in range(channels):
            e(f"  %yq{c}_{k}{sfx} = add i64 %yo{c}, %q2{sfx}")
            e(f"  %yi{c}_{k}{sfx} = sub i64 %yq{c}_{k}{sfx}, {2 * k}")
            e(f"  %yp{c}_{k}{sfx} = getelementptr double, ptr %yc, i64 %yi{c}_{k}{sfx}")
            yptrs.append(f"%yp{c}_{k}{sfx}")
        return emit_cell_cost(e, _V, channels, metric, [f"%X{c}_{k}" for c in range(channels)], yptrs,
                              f"{k}{sfx}")

    def step(name: str, masked: bool) -> None:
        # One step t of the strip (SSA names suffixed with the loop's name).
        sfx = f".{name}"
        t = f"%t{sfx}"
        up = [f"%U0{sfx}"] + [f"%C{k - 1}{sfx}" for k in range(1, k_vec)]
        e(f"  %tn{sfx} = add i64 {t}, 1")
        e(f"  %upp{sfx} = getelementptr double, ptr %inc, i64 %tn{sfx}")
        e(f"  %up{sfx} = load double, ptr %upp{sfx}")
        e(f"  %upv{sfx} = insertelement {_V} poison, double %up{sfx}, i32 0")
        # Upper neighbours: row k - 1 is the same lane of the previous vector, except for row 0 (the row
        # above the strip) and row K, the upper lane's first row, whose neighbour is row K - 1.
        e(f"  %U0{sfx} = shufflevector {_V} %upv{sfx}, {_V} %C{k_vec - 1}{sfx}, <2 x i32> <i32 0, i32 2>")
        e(f"  %q{sfx} = add i64 {t}, {rows - 1}")
        e(f"  %q2{sfx} = shl i64 %q{sfx}, 1")
        if masked:
            e(f"  %tv0{sfx} = insertelement <2 x i64> poison, i64 {t}, i32 0")
            e(f"  %tv{sfx} = shufflevector <2 x i64> %tv0{sfx}, <2 x i64> poison, <2 x i32> zeroinitializer")
        for k in range(k_vec):
            d = local_cost(k, sfx)
            out = f"%R{k}{sfx}" if masked else f"%N{k}{sfx}"
            p, c_, u = f"%P{k}{sfx}", f"%C{k}{sfx}", up[k]
            if not symmetric2:
                e(f"  %c1{k}{sfx} = fcmp olt {_V} {p}, {c_}")
                e(f"  %m1{k}{sfx} = select <2 x i1> %c1{k}{sfx}, {_V} {p}, {_V} {c_}")
                e(f"  %c2{k}{sfx} = fcmp olt {_V} %m1{k}{sfx}, {u}")
                e(f"  %m2{k}{sfx} = select <2 x i1> %c2{k}{sfx}, {_V} %m1{k}{sfx}, {_V} {u}")
                e(f"  {out} = fadd {_V} %m2{k}{sfx}, {d}")
            else:
                e(f"  %c1{k}{sfx} = fcmp olt {_V} {c_}, {u}")
                e(f"  %m1{k}{sfx} = select <2 x i1> %c1{k}{sfx}, {_V} {c_}, {_V} {u}")
                e(f"  %b{k}{sfx} = fadd {_V} %m1{k}{sfx}, {d}")
                e(f"  %dd{k}{sfx} = fadd {_V} {d}, {d}")
                e(f"  %a{k}{sfx} = fadd {_V} {p}, %dd{k}{sfx}")
                e(f"  %c2{k}{sfx} = fcmp olt {_V} %a{k}{sfx}, %b{k}{sfx}")
                e(f"  {out} = select <2 x i1> %c2{k}{sfx}, {_V} %a{k}{sfx}, {_V} %b{k}{sfx}")
            if masked:
                e(f"  %ge{k}{sfx} = icmp sge <2 x i64> %tv{sfx}, %AV{k}{sfx}")
                e(f"  %le{k}{sfx} = icmp sle <2 x i64> %tv{sfx}, %BV{k}{sfx}")
                e(f"  %in{k}{sfx} = and <2 x i1> %ge{k}{sfx}, %le{k}{sfx}")
                e(f"  %N{k}{sfx} = select <2 x i1> %in{k}{sfx}, {_V} {out}, {_V} {_VINF}")
        if mode == "block":
            e(f"  %vt{sfx} = sub i64 {t}, %t0")
            e(f"  %vo{sfx} = mul i64 %vt{sfx}, {rows}")
            e(f"  %vo2{sfx} = add i64 %vo{sfx}, {4 * k_vec}")  # after the state
            for k in range(k_vec):
                for lane, r in ((0, k), (1, k + k_vec)):
                    if r >= rows:
                        continue
                    e(f"  %ve{k}_{lane}{sfx} = extractelement {_V} %N{k}{sfx}, i32 {lane}")
                    e(f"  %vi{k}_{lane}{sfx} = add i64 %vo2{sfx}, {r}")
                    e(f"  %vp{k}_{lane}{sfx} = getelementptr double, ptr %aux, i64 %vi{k}_{lane}{sfx}")
                    e(f"  store double %ve{k}_{lane}{sfx}, ptr %vp{k}_{lane}{sfx}")
        else:
            store_last(sfx, t, [f"%N{k}{sfx}" for k in range(k_vec)])

    def store_last(sfx: str, t: str, ns: list[str]) -> None:
        # The strip's last row reached column c0 + t - (R - 1): store it at out[1 + that].  Left of
        # column -1 (the first steps of a strip at column 0) the store goes to the scratch slot.
        r_last = rows - 1
        v_last, lane_last = (r_last - k_vec, 1) if r_last >= k_vec else (r_last, 0)
        e(f"  %last{sfx} = extractelement {_V} {ns[v_last]}, i32 {lane_last}")
        e(f"  %oi0{sfx} = add i64 %c0, {t}")
        e(f"  %oi{sfx} = sub i64 %oi0{sfx}, {rows - 2}")
        e(f"  %ok{sfx} = icmp sge i64 %oi{sfx}, 0")
        e(f"  %oi2{sfx} = select i1 %ok{sfx}, i64 %oi{sfx}, i64 %scratch")
        e(f"  %op{sfx} = getelementptr double, ptr %outb, i64 %oi2{sfx}")
        e(f"  store double %last{sfx}, ptr %op{sfx}")

    def masks(sfx: str) -> None:
        # Each row's step range as lane vectors, loaded afresh before each masked loop (volatile, so
        # that LLVM does not keep them live across the unmasked steps; a few loads per strip).
        for r in range(rows):
            e(f"  %vlo{r}{sfx} = load volatile i64, ptr %lopr{r}")
            e(f"  %vhi{r}{sfx} = load volatile i64, ptr %hipr{r}")
            e(f"  %vA0{r}{sfx} = sub i64 %vlo{r}{sfx}, %c0")
            e(f"  %vA{r}{sfx} = add i64 %vA0{r}{sfx}, {r}")
            e(f"  %vB0{r}{sfx} = sub i64 %vhi{r}{sfx}, %c0")
            e(f"  %vB{r}{sfx} = add i64 %vB0{r}{sfx}, {r}")
        for k, (ra, rb) in enumerate(lane_rows):
            e(f"  %AVa{k}{sfx} = insertelement <2 x i64> poison, i64 %vA{ra}{sfx}, i32 0")
            e(f"  %AV{k}{sfx} = insertelement <2 x i64> %AVa{k}{sfx}, i64 %vA{rb}{sfx}, i32 1")
            e(f"  %BVa{k}{sfx} = insertelement <2 x i64> poison, i64 %vB{ra}{sfx}, i32 0")
            e(f"  %BV{k}{sfx} = insertelement <2 x i64> %BVa{k}{sfx}, i64 %vB{rb}{sfx}, i32 1")

    def loop(name: str, start: str, end: str, masked: bool, cin: list[str], pin: list[str]
             ) -> tuple[list[str], list[str]]:
        pred = cur[0]
        sfx = f".{name}"
        if masked:
            masks(sfx)
        e(f"  %go{sfx} = icmp slt i64 {start}, {end}")
        e(f"  br i1 %go{sfx}, label %head{sfx}, label %exit{sfx}")
        e(f"head{sfx}:")
        e(f"  %t{sfx} = phi i64 [{start}, %{pred}], [%tn{sfx}, %body{sfx}]")
        for k in range(k_vec):
            e(f"  %C{k}{sfx} = phi {_V} [{cin[k]}, %{pred}], [%N{k}{sfx}, %body{sfx}]")
            nxt = f"%U0{sfx}" if k == 0 else f"%C{k - 1}{sfx}"
            e(f"  %P{k}{sfx} = phi {_V} [{pin[k]}, %{pred}], [{nxt}, %body{sfx}]")
        if mode == "checkpoint":
            e(f"  %tm{sfx} = and i64 %t{sfx}, {SAVE_EVERY - 1}")
            e(f"  %due{sfx} = icmp eq i64 %tm{sfx}, 0")
            e(f"  br i1 %due{sfx}, label %save{sfx}, label %body{sfx}")
            e(f"save{sfx}:")
            e(f"  %slot{sfx} = udiv i64 %t{sfx}, {SAVE_EVERY}")
            e(f"  %sidx{sfx} = add i64 %svs, %slot{sfx}")
            e(f"  %soff{sfx} = mul i64 %sidx{sfx}, {4 * k_vec}")
            e(f"  %sbase{sfx} = getelementptr double, ptr %aux, i64 %soff{sfx}")
            store_state(f"%sbase{sfx}", [f"%C{k}{sfx}" for k in range(k_vec)],
                        [f"%P{k}{sfx}" for k in range(k_vec)], f"w{sfx}")
        e(f"  br label %body{sfx}")
        e(f"body{sfx}:")
        step(name, masked)
        e(f"  %fin{sfx} = icmp eq i64 %tn{sfx}, {end}")
        e(f"  br i1 %fin{sfx}, label %exit{sfx}, label %head{sfx}")
        e(f"exit{sfx}:")
        cout, pout = [], []
        for k in range(k_vec):
            nxt = f"%U0{sfx}" if k == 0 else f"%C{k - 1}{sfx}"
            e(f"  %Ce{k}{sfx} = phi {_V} [{cin[k]}, %{pred}], [%N{k}{sfx}, %body{sfx}]")
            e(f"  %Pe{k}{sfx} = phi {_V} [{pin[k]}, %{pred}], [{nxt}, %body{sfx}]")
            cout.append(f"%Ce{k}{sfx}")
            pout.append(f"%Pe{k}{sfx}")
        cur[0] = f"exit{sfx}"
        return cout, pout

    def pair_step(sfx: str, t: str, ns: list[str], ws: list[str], u0p: str
                  ) -> tuple[list[str], list[str], str]:
        # One step of the whole-row symmetric1 distance sweep (emit_pair_loop): vector 0's upper
        # neighbours from the row above and the last vector, the cells, the last row's store.
        e(f"  %tn{sfx} = add i64 {t}, 1")
        e(f"  %upp{sfx} = getelementptr double, ptr %inc, i64 %tn{sfx}")
        e(f"  %up{sfx} = load double, ptr %upp{sfx}")
        e(f"  %upv{sfx} = insertelement {_V} poison, double %up{sfx}, i32 0")
        e(f"  %U0{sfx} = shufflevector {_V} %upv{sfx}, {_V} {ns[k_vec - 1]}, <2 x i32> <i32 0, i32 2>")
        e(f"  %q{sfx} = add i64 {t}, {rows - 1}")
        e(f"  %q2{sfx} = shl i64 %q{sfx}, 1")
        out_n, out_w = emit_pair_cells(e, _V, k_vec, sfx, ns, ws, u0p, f"%U0{sfx}",
                                       lambda k: local_cost(k, sfx))
        store_last(sfx, t, out_n)
        return out_n, out_w, f"%U0{sfx}"

    if mode != "block" and banded:
        # void @fast(...): steps ts..te-1 without masks, from and back to the state at %st.
        target[0] = fast_lines
        saved = cur[0]
        e("define internal void @fast(ptr noalias %x, i64 %xstride, ptr noalias %yc, i64 %ystride, "
          "ptr %inc, ptr %outb, i64 %c0, i64 %scratch, ptr noalias %aux, i64 %svs, i64 %row, "
          "ptr noalias %st, i64 %ts, i64 %te) noinline nounwind {")
        e("fentry:")
        load_x()
        fc, fp = load_state("%st", "f")
        cur[0] = "fentry"
        fc, fp = loop("mid", "%ts", "%te", False, fc, fp)
        store_state("%st", fc, fp, "f")
        e("  ret void")
        e("}")
        target[0] = lines
        cur[0] = saved

    if mode == "block":
        loop("blk", "%t0", "%t1", banded, cin, pin)
        e("  br label %subend")
    elif not banded and mode == "sweep" and not symmetric2:
        emit_pair_loop(e, _V, _VINF, k_vec, cur[0], cin, pin[0], pair_step)
        e("  br label %subend")
    elif not banded:
        loop("all", "0", "%nsteps", False, cin, pin)
        e("  br label %subend")
    else:
        # Masked [0, e1), unmasked [e1, e2), masked [e2, nsteps).
        e("  %lt1 = icmp slt i64 %tA, %nsteps")
        e("  %e1 = select i1 %lt1, i64 %tA, i64 %nsteps")
        e("  %lt2 = icmp slt i64 %tB, %nsteps")
        e("  %e2a = select i1 %lt2, i64 %tB, i64 %nsteps")
        e("  %lt3 = icmp slt i64 %e2a, %e1")
        e("  %e2 = select i1 %lt3, i64 %e1, i64 %e2a")
        cs, ps = loop("pre", "0", "%e1", True, cin, pin)
        # The unmasked steps run in a function of their own (its state passed through %st): inlined,
        # LLVM allocated the registers of all three loops together and spilled the loop-carried state
        # of the hot one (measured 0.41-0.45 instead of 0.33 ns/cell).
        store_state("%st", cs, ps, "m")
        svs = "%svs" if mode == "checkpoint" else "0"
        e("  call void @fast(ptr %x, i64 %xstride, ptr %yc, i64 %ystride, ptr %inc, ptr %outb, i64 %c0, "
          f"i64 %scratch, ptr %aux, i64 {svs}, i64 %row, ptr %st, i64 %e1, i64 %e2)")
        cs, ps = load_state("%st", "m")
        loop("post", "%e2", "%nsteps", True, cs, ps)
        # The next strip reads up to 2R - 1 columns right of this one's last: +inf there.
        for i in range(2 * rows - 1):
            e(f"  %rc{i} = add i64 %cend, {i + 2}")
            e(f"  %rcl{i} = icmp slt i64 %rc{i}, %scratch")
            e(f"  %rci{i} = select i1 %rcl{i}, i64 %rc{i}, i64 %scratch")
            e(f"  %rcp{i} = getelementptr double, ptr %outb, i64 %rci{i}")
            e(f"  store double {_INF}, ptr %rcp{i}")
        e("  br label %subend")
    e("subend:")
    if mode == "sweep":
        e(f"  store double {_INF}, ptr %buf")  # column -1 of the next strip's row above
    emit_kernel_close(e)
    return "\n".join(lines + fast_lines)


_lock = threading.Lock()
_engines: list[object] = []  # compiled code lives as long as its execution engine


def _jit_address(ir: str, name: str = "strip") -> int:
    """Compile IR at -O3 for this CPU and return the address of function ``name``; the code lives as
    long as the process."""
    import llvmlite.binding as llvm

    with _lock:
        llvm.initialize_native_target()
        llvm.initialize_native_asmprinter()
        module = llvm.parse_assembly(ir)
        module.verify()
        machine = llvm.Target.from_default_triple().create_target_machine(
            cpu=llvm.get_host_cpu_name(), features=llvm.get_host_cpu_features().flatten(), opt=3)
        passes = llvm.create_pass_builder(machine, llvm.create_pipeline_tuning_options(speed_level=3))
        passes.getModulePassManager().run(module, passes)
        engine = llvm.create_mcjit_compiler(module, machine)
        engine.finalize_object()
        _engines.append(engine)
        return int(engine.get_function_address(name))


def _jit(ir: str, name: str, signature: type) -> Callable[..., Any]:
    """``_jit_address`` as a ctypes function of ``signature``, for callers outside compiled code
    (ctypes releases the GIL during a call)."""
    return signature(_jit_address(ir, name))


@cache
def _compiled(rows: int, channels: int, metric: int, symmetric2: bool, mode: str = "sweep",
              banded: bool = False) -> Kernel:
    return _jit_address(_ir(rows, channels, metric, symmetric2, mode, banded))


_NO_AUX = np.zeros(1)
_NO_BOUNDS = np.zeros(1, dtype=np.int64)


@intrinsic
def call_strip(typingctx: Any, kernel: Any, x: Any, xstride: Any, y: Any, ystride: Any, buf: Any, m: Any,
               r0: Any, nsub: Any, aux: Any, t0: Any, t1: Any, bounds: Any) -> Any:
    """Call the kernel at address ``kernel`` with ``_KERNEL``'s arguments (pointers as integers) from
    compiled code: a direct call through the address.  A ctypes function passed to numba instead
    costs a pointer lookup of about 3 µs at every dispatch."""
    sig = types.void(*([types.int64] * 13))

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        i64, ptr = llir.IntType(64), llir.IntType(8).as_pointer()
        kinds = [ptr, i64, ptr, i64, ptr, i64, i64, i64, ptr, i64, i64, ptr]
        fn = builder.inttoptr(args[0], llir.FunctionType(llir.VoidType(), kinds).as_pointer())
        vals = [builder.inttoptr(a, k) if k is ptr else a for a, k in zip(args[1:], kinds, strict=True)]
        builder.call(fn, vals)
        return context.get_dummy_value()

    return sig, codegen


@njit(cache=True, nogil=True)
def invoke(kernel: Kernel, xt: np.ndarray, y: np.ndarray, y_off: int, buf: np.ndarray, m: int, r0: int,
           nsub: int, aux: np.ndarray, t0: int, t1: int, bounds: np.ndarray) -> None:
    """Call a kernel with the arrays' addresses (``y`` from double ``y_off`` on).  Compiled: from Python,
    the four ``.ctypes.data`` lookups (3 µs each) and the ctypes call cost 15-25 µs, which a short
    series' strips (30 µs at 300 × 300) felt; through numba and ``call_strip`` a call costs about
    1 µs, and runs without the GIL, as ctypes does."""
    call_strip(kernel, xt.ctypes.data, xt.shape[1], y.ctypes.data + 8 * y_off, y.shape[1], buf.ctypes.data,
               m, r0, nsub, aux.ctypes.data, t0, t1, bounds.ctypes.data)


def supported(channels: int) -> bool:
    """Whether the register kernel covers this problem (1 to 4 channels, with or without a band)."""
    return 1 <= channels <= MAX_CHANNELS


def head_end(r0: int, r1: int, rows: int = ROWS) -> int:
    """First row of the register strips in rows ``r0..r1-1``: the rows before it (row 0, which holds the
    path start, and the remainder of whole strips) are left to the anti-diagonal kernel."""
    start = r0 + (1 if r0 == 0 else 0)
    return start + (r1 - start) % rows


def whole_strips(height: int, rows: int = ROWS) -> int:
    """``height`` rounded down to whole register strips (so only the first and last get head rows)."""
    return max(rows, height - height % rows) if height >= rows else height


@njit(cache=True, nogil=True)
def padded_reference(yt: NDArray[np.float64], rows: int = ROWS) -> NDArray[np.float64]:
    """The reference as the kernel reads it: channels × 2(M + 2(R-1)), for each sample position
    ``q`` (from -(R-1)) the pair ``(y[q], y[q - K])``, K = ceil(R/2) (zero outside 0..M-1), so that
    one aligned load gives both lanes of a vector (rows k and k + K lag K columns behind each other).
    ``yt`` is channels × M (any layout).  Compiled, so that ``_whole_rows`` builds it in its own
    compiled call (and Python callers save the 4 µs numpy took)."""
    c, m = yt.shape
    pad = rows - 1
    length = m + 2 * pad  # positions -(R-1) .. M+R-2
    lag = (rows + 1) // 2
    out = np.zeros((c, 2 * length))
    count = min(m, length - pad - lag)  # lane 1: y[q - K], as far as the positions go
    for ch in range(c):
        for q in range(m):
            out[ch, 2 * (pad + q)] = yt[ch, q]  # lane 0: y[q] at position q
        for q in range(count):
            out[ch, 2 * (pad + lag + q) + 1] = yt[ch, q]
    return out


def row_buffer(m: int, rows: int = ROWS) -> NDArray[np.float64]:
    """A strip buffer for M columns: ``buf[0]`` corner, ``buf[1:M+1]`` the row, +inf padding, scratch."""
    return np.full(m + rows + 1, np.inf)


def _bounds(lo: NDArray[np.int64], hi: NDArray[np.int64], nsub: int, rows: int) -> NDArray[np.int64]:
    out = np.empty((nsub, rows, 2), dtype=np.int64)
    out[:, :, 0] = lo[:nsub * rows].reshape(nsub, rows)
    out[:, :, 1] = hi[:nsub * rows].reshape(nsub, rows)
    return out


def sweep(xt: NDArray[np.float64], ypad: NDArray[np.float64], r0: int, nrows: int, buf: NDArray[np.float64],
          metric: int, symmetric2: bool, lo: NDArray[np.int64] | None = None,
          hi: NDArray[np.int64] | None = None, rows: int = ROWS) -> int:
    """Advance ``buf`` (a row buffer for at least ``rows``-row strips) from row ``r0 - 1`` to row
    ``r0 + k - 1`` for the largest multiple ``k`` of ``rows`` not above ``nrows``; returns ``k``.
    ``ypad`` is ``padded_reference(y, rows)``; with a band, row ``i`` covers columns ``lo[i]..hi[i]``
    and ``buf`` must hold +inf outside row ``r0 - 1``'s columns (None: whole rows).  The
    caller sets ``buf[0]`` (the corner) before the first strip; afterwards it is +inf.  Arrays must be
    C-contiguous float64."""
    nsub = nrows // rows
    if nsub == 0:
        return 0
    c, n = xt.shape
    m = ypad.shape[1] // 2 - 2 * (rows - 1)
    if ypad.shape[0] != c or buf.shape[0] < m + rows + 1 or r0 + nsub * rows > n:
        raise ValueError("register strip: inconsistent shapes")
    banded = lo is not None and hi is not None
    bounds = _bounds(lo[r0:], hi[r0:], nsub, rows) if banded else _NO_BOUNDS
    invoke(_compiled(rows, c, metric, symmetric2, "sweep", banded), xt, ypad, 0, buf, m, r0, nsub, _NO_AUX,
           0, 0, bounds)
    buf[m + 1:] = np.inf  # padding again (a buffer made for taller strips has the scratch slot inside it)
    return nsub * rows


def saves_per_strip(mcols: int, rows: int = ROWS) -> int:
    """Register states a checkpoint strip saves over ``mcols`` columns (steps 0, 64, ... < M + R - 1)."""
    return (mcols + rows - 2) // SAVE_EVERY + 1


def checkpoint_sweep(xt: NDArray[np.float64], ypad: NDArray[np.float64], r0: int, nsub: int,
                     buffers: NDArray[np.float64], states: NDArray[np.float64], mcols: int, metric: int,
                     symmetric2: bool, coff: int, bounds: NDArray[np.int64], banded: bool,
                     rows: int = ROWS) -> None:
    """Sweep ``nsub`` strips from row ``r0`` over buffer columns ``0..mcols-1``, matrix columns
    ``coff..coff+mcols-1`` (``checkpoint`` mode; the kernel reads the reference from
    ``ypad[c, 2*coff:]``).  ``bounds`` (nsub × R × 2): each row's first and last buffer column (read
    with ``banded`` only; without, every row covers all ``mcols`` columns).

    ``buffers``: (nsub + 1) × (mcols + R + 1), row 0 filled by the caller (corner, row r0 - 1, +inf
    elsewhere); the corners and padding of the others are set here.  ``states``: at least
    ``nsub * saves_per_strip(mcols) * 2R`` doubles."""
    c, n = xt.shape
    width = mcols + rows + 1
    if (buffers.shape[0] < nsub + 1 or buffers.shape[1] != width or not buffers.flags.c_contiguous
            or states.size < nsub * saves_per_strip(mcols, rows) * 2 * rows or r0 + nsub * rows > n
            or bounds.shape != (nsub, rows, 2) or not bounds.flags.c_contiguous):
        raise ValueError("register checkpoint strip: inconsistent shapes")
    if bounds.size and (bounds.min() < 0 or bounds.max() >= mcols
                        or (bounds[:, :, 0] > bounds[:, :, 1]).any()):
        raise ValueError("register checkpoint strip: columns out of range")
    buffers[1:nsub + 1, 0] = np.inf
    buffers[1:nsub + 1, mcols + 1:mcols + rows] = np.inf
    m = ypad.shape[1] // 2 - 2 * (rows - 1)
    if not 1 <= mcols <= m - coff or coff < 0:
        raise ValueError("register checkpoint strip: columns out of range")
    invoke(_compiled(rows, c, metric, symmetric2, "checkpoint", banded), xt, ypad, 2 * coff, buffers, mcols,
           r0, nsub, states, 0, 0, bounds)
