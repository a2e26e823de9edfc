"""The register-strip kernel (LLVM IR) against the anti-diagonal kernel and dtw-python, bit for bit."""

from __future__ import annotations

import dtw as dtwpy
import numpy as np
import pytest
from xcski.engines.dtw import _kernels as kern
from xcski.engines.dtw import _register_strips as regs
from xcski.engines.dtw import _register_wide as wide
from xcski.engines.dtw import dtw


def _register_rows(x: np.ndarray, y: np.ndarray, metric: int, wdiag: float, open_begin: bool,
                   rows: int, banded: bool = False) -> tuple[np.ndarray, int]:
    """Row 0 by the anti-diagonal kernel, then as many whole register strips as fit (``banded``: the
    masked kernel, given whole rows as the band)."""
    xt = np.ascontiguousarray(x.T)
    yrt = np.ascontiguousarray(y[::-1].T)
    m = y.shape[0]
    buf = regs.row_buffer(m, rows)
    row0 = np.full(m, np.inf)
    kern.strip_gen(xt, yrt, 0, 1, m, -1, np.full(m, np.inf), row0, metric, wdiag, open_begin)
    buf[1:m + 1] = row0
    ypad = regs.padded_reference(np.ascontiguousarray(y.T), rows)
    lo, hi = np.zeros(x.shape[0], dtype=np.int64), np.full(x.shape[0], m - 1, dtype=np.int64)
    band = (lo, hi) if banded else (None, None)
    done = regs.sweep(xt, ypad, 1, x.shape[0] - 1, buf, metric, wdiag == 2.0, *band, rows)
    return buf[1:m + 1].copy(), 1 + done


@pytest.mark.parametrize("banded", [False, True])
@pytest.mark.parametrize("rows", [1, 2, 3, 4, 7, 10])
def test_register_strips_equal_the_anti_diagonal_kernel_bit_for_bit(rows: int, banded: bool) -> None:
    rng = np.random.default_rng(rows)
    compared = 0
    for t in range(120):
        c = 1 + t % regs.MAX_CHANNELS
        n, m = int(rng.integers(2, 70)), int(rng.integers(1, 70))
        x = rng.normal(size=(n, c)).cumsum(0)
        y = rng.normal(size=(m, c)).cumsum(0)
        if t % 3 == 0:  # ties everywhere
            x, y = np.round(x), np.round(y)
        metric = (kern.METRIC_MANHATTAN, kern.METRIC_EUCLIDEAN, kern.METRIC_SQEUCLIDEAN)[t % 3]
        wdiag = 2.0 if t % 4 >= 2 else 1.0
        ob = t % 5 == 0
        got, last = _register_rows(x, y, metric, wdiag, ob, rows, banded)
        want = np.full(m, np.inf)
        xt, yrt = np.ascontiguousarray(x.T), np.ascontiguousarray(y[::-1].T)
        kern.strip_gen(xt, yrt, 0, last, m, -1, np.full(m, np.inf), want, metric, wdiag, ob)
        np.testing.assert_array_equal(got, want, err_msg=f"case {t}")
        compared += last > 1
    assert compared > 60  # most cases reached the register strips


def test_register_strips_keep_inf_left_of_the_band_edge_and_big_values() -> None:
    # Left of column 0 the skew computes cells that must stay +inf; huge samples must not turn into NaN.
    x = np.array([1e300, -1e300, 0.0, 1e300] * 6)[:, None]
    y = np.array([0.0, 1e300, -1e300])[:, None]
    got, last = _register_rows(x, y, kern.METRIC_MANHATTAN, 1.0, False, 10)
    ref = dtwpy.dtw(x[:last, 0], y[:, 0], dist_method="cityblock", step_pattern=dtwpy.symmetric1,
                    distance_only=True).distance
    assert got[-1] == ref


@pytest.mark.parametrize("pattern", ["symmetric1", "symmetric2"])
@pytest.mark.parametrize("channels", [1, 3])
def test_distances_through_register_strips_match_dtw_python(pattern: str, channels: int) -> None:
    rng = np.random.default_rng(channels)
    x = rng.normal(size=(1234, channels)).cumsum(0)
    y = rng.normal(size=(987, channels)).cumsum(0)
    step = dtwpy.symmetric1 if pattern == "symmetric1" else dtwpy.symmetric2
    ref = dtwpy.dtw(x, y, dist_method="cityblock", step_pattern=step, distance_only=True).distance
    got = dtw(x, y, step_pattern=pattern, return_path=False).distance
    assert got == pytest.approx(ref, rel=1e-12, abs=1e-9)


@pytest.mark.parametrize("rows", [1, 2, 3, 10])
def test_banded_register_strips_equal_the_anti_diagonal_kernel_inside_the_band(rows: int) -> None:
    # The masked kernel: cells outside each row's Sakoe–Chiba columns must act as +inf.
    rng = np.random.default_rng(100 + rows)
    compared = 0
    for t in range(150):
        n = int(rng.integers(2, 70))
        m = int(rng.integers(max(1, n - 25), n + 25))
        w = abs(n - m) + int(rng.integers(0, 20))
        c = 1 + t % 3
        x = rng.normal(size=(n, c)).cumsum(0)
        y = rng.normal(size=(m, c)).cumsum(0)
        if t % 3 == 0:
            x, y = np.round(x), np.round(y)
        wdiag = 2.0 if t % 2 else 1.0
        i = np.arange(n)
        lo, hi = np.maximum(0, i - w), np.minimum(m - 1, i + w)
        xt, yrt = np.ascontiguousarray(x.T), np.ascontiguousarray(y[::-1].T)
        buf = regs.row_buffer(m, rows)
        row0 = np.full(m, np.inf)
        kern.strip_gen(xt, yrt, 0, 1, m, w, np.full(m, np.inf), row0, kern.METRIC_MANHATTAN, wdiag, False)
        buf[1:m + 1] = row0
        buf[0] = np.inf
        ypad = regs.padded_reference(np.ascontiguousarray(y.T), rows)
        done = regs.sweep(xt, ypad, 1, n - 1, buf, kern.METRIC_MANHATTAN, wdiag == 2.0, lo, hi, rows)
        want = np.full(m, np.inf)
        kern.strip_gen(xt, yrt, 0, 1 + done, m, w, np.full(m, np.inf), want, kern.METRIC_MANHATTAN, wdiag,
                       False)
        band = slice(lo[done], hi[done] + 1)  # outside it the buffer may hold older rows
        np.testing.assert_array_equal(buf[1:m + 1][band], want[band], err_msg=f"case {t}")
        compared += done > 0
    assert compared > 100


@pytest.mark.parametrize("vectors", [1, 2, 3, 4])
def test_wide_register_strips_equal_the_anti_diagonal_kernel_bit_for_bit(vectors: int) -> None:
    # 4-lane strips of 4 * vectors rows (symmetric1, whole rows): every channel count, metric, odd and
    # even step counts (M + R - 1), tie-heavy integers; row 0 from the anti-diagonal kernel.
    rows = wide.LANES * vectors
    rng = np.random.default_rng(200 + vectors)
    compared = 0
    for t in range(80):
        c = 1 + t % regs.MAX_CHANNELS
        n, m = int(rng.integers(2, 4 * rows)), int(rng.integers(1, 70))
        x = rng.normal(size=(n, c)).cumsum(0)
        y = rng.normal(size=(m, c)).cumsum(0)
        if t % 3 == 0:
            x, y = np.round(x), np.round(y)
        metric = (kern.METRIC_MANHATTAN, kern.METRIC_EUCLIDEAN, kern.METRIC_SQEUCLIDEAN)[t % 3]
        ob = t % 5 == 0
        xt, yrt = np.ascontiguousarray(x.T), np.ascontiguousarray(y[::-1].T)
        buf = wide.row_buffer(m, rows)
        row0 = np.full(m, np.inf)
        kern.strip_gen(xt, yrt, 0, 1, m, -1, np.full(m, np.inf), row0, metric, 1.0, ob)
        buf[1:m + 1] = row0  # buf[0], column -1 of row 0, stays +inf (open begin too: only row 0 is open)
        done = wide.sweep(xt, wide.wide_reference(np.ascontiguousarray(y.T), rows), 1, n - 1, buf, metric,
                          rows)
        assert done == (n - 1) // rows * rows
        want = np.full(m, np.inf)
        kern.strip_gen(xt, yrt, 0, 1 + done, m, -1, np.full(m, np.inf), want, metric, 1.0, ob)
        np.testing.assert_array_equal(buf[1:m + 1], want, err_msg=f"case {t}")
        assert np.isinf(buf[m + 1:]).all()
        compared += done > 0
    assert compared > 40


def test_dtw_distances_take_the_wide_strips_and_keep_their_bits() -> None:
    # Through dtw() (at least 4 M cells): wide strips (16 rows for 1 channel, 12 for 3, 8 for 4), then
    # 10-row and remainder strips for the rows left over (2093 = 130 * 16 + 10 + 3; 2029 = 169 * 12 + 1;
    # 2103 = 262 * 8 + 7).
    rng = np.random.default_rng(7)
    for n, m, c in ((2093, 1950, 1), (2029, 1990, 3), (2103, 1960, 4)):
        x = rng.normal(size=(n, c)).cumsum(0)
        y = rng.normal(size=(m, c)).cumsum(0)
        want = np.full(m, np.inf)
        kern.strip_gen(np.ascontiguousarray(x.T), np.ascontiguousarray(y[::-1].T), 0, n, m, -1,
                       np.full(m, np.inf), want, kern.METRIC_MANHATTAN, 1.0, False)
        calls = wide._compiled.cache_info()
        assert dtw(x, y, return_path=False).distance == want[-1]
        after = wide._compiled.cache_info()
        assert after.hits + after.misses > calls.hits + calls.misses  # the wide kernel ran
        # open begin: row 0 (and the corner) of zeros above the first wide strip; open end: last row's min
        open_rows = np.full(m, np.inf)
        kern.strip_gen(np.ascontiguousarray(x.T), np.ascontiguousarray(y[::-1].T), 0, n, m, -1,
                       np.full(m, np.inf), open_rows, kern.METRIC_MANHATTAN, 1.0, True)
        got = dtw(x, y, open_begin=True, open_end=True, return_path=False).distance
        assert got == open_rows.min()
