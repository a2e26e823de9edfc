"""The anti-diagonal strips (``_kernels``) against the simple row kernel and dtw-python, bit for bit.

These tests once checked the register-strip kernels (LLVM IR, removed in issue 17) against the strips;
their assertions now hold the strips, chained at every height, to the row kernel of ``reference_rows``.
"""

from __future__ import annotations

import dtw as dtwpy
import numpy as np
import pytest
import xcski.engines.dtw.core as core
from reference_rows import last_row
from xcski.engines.dtw import _kernels as kern
from xcski.engines.dtw import dtw

MAX_CHANNELS = 4
METRICS = (kern.METRIC_MANHATTAN, kern.METRIC_EUCLIDEAN, kern.METRIC_SQEUCLIDEAN)


def _strip_rows(x: np.ndarray, y: np.ndarray, metric: int, wdiag: float, open_begin: bool, rows: int,
                window: int = -1) -> np.ndarray:
    """Strips of ``rows`` rows chained through their last rows (the distance route); the last row.  The
    univariate L1 strip where it applies, else the generic one."""
    xt = np.ascontiguousarray(x.T)
    yrt = np.ascontiguousarray(y[::-1].T)
    n, m = x.shape[0], y.shape[0]
    strip = kern.strip_uni if metric == kern.METRIC_MANHATTAN and x.shape[1] == 1 else kern.strip_gen
    a = np.full(m, np.inf)
    for r0 in range(0, n, rows):
        b = np.full(m, np.inf)
        strip(xt, yrt, r0, min(n, r0 + rows), m, window, a, b, metric, wdiag, open_begin)
        a = b
    return a


@pytest.mark.parametrize("banded", [False, True])
@pytest.mark.parametrize("rows", [1, 2, 3, 4, 7, 10, 16])
def test_chained_strips_equal_the_row_kernel_bit_for_bit(rows: int, banded: bool) -> None:
    rng = np.random.default_rng(rows)
    compared = 0
    for t in range(120):
        c = 1 + t % MAX_CHANNELS
        n, m = int(rng.integers(2, 70)), int(rng.integers(1, 70))
        x = rng.normal(size=(n, c)).cumsum(0)
        y = rng.normal(size=(m, c)).cumsum(0)
        if t % 3 == 0:  # ties everywhere
            x, y = np.round(x), np.round(y)
        metric = METRICS[t % 3]
        wdiag = 2.0 if t % 4 >= 2 else 1.0
        ob = t % 5 == 0
        w = max(0, n - m) + int(rng.integers(0, 20)) if banded else -1
        got = _strip_rows(x, y, metric, wdiag, ob, rows, w)
        want = last_row(x, y, metric, "symmetric2" if wdiag == 2.0 else "symmetric1",
                        None if w < 0 else w, ob)
        np.testing.assert_array_equal(got, want, err_msg=f"case {t}")
        compared += n > rows  # more than one strip chained
    assert compared > 60


def test_strips_keep_inf_left_of_the_band_edge_and_big_values() -> None:
    # Huge samples must not turn into NaN; cells outside the matrix stay +inf.
    x = np.array([1e300, -1e300, 0.0, 1e300] * 6)[:, None]
    y = np.array([0.0, 1e300, -1e300])[:, None]
    for rows in (1, 10):
        got = _strip_rows(x, y, kern.METRIC_MANHATTAN, 1.0, False, rows)
        ref = dtwpy.dtw(x[:, 0], y[:, 0], dist_method="cityblock", step_pattern=dtwpy.symmetric1,
                        distance_only=True).distance
        assert got[-1] == ref
        assert not np.isnan(got).any()


@pytest.mark.parametrize("pattern", ["symmetric1", "symmetric2"])
@pytest.mark.parametrize("channels", [1, 3])
def test_distances_through_strips_match_dtw_python(pattern: str, channels: int) -> None:
    rng = np.random.default_rng(channels)
    x = rng.normal(size=(1234, channels)).cumsum(0)
    y = rng.normal(size=(987, channels)).cumsum(0)
    step = dtwpy.symmetric1 if pattern == "symmetric1" else dtwpy.symmetric2
    ref = dtwpy.dtw(x, y, dist_method="cityblock", step_pattern=step, distance_only=True).distance
    got = dtw(x, y, step_pattern=pattern, return_path=False).distance
    assert got == pytest.approx(ref, rel=1e-12, abs=1e-9)


@pytest.mark.parametrize("rows", [1, 2, 3, 10])
def test_banded_strips_equal_the_row_kernel_inside_the_band(rows: int) -> None:
    # Cells outside each row's Sakoe–Chiba columns must act as +inf (and read +inf in the last row).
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
        pattern = "symmetric2" if t % 2 else "symmetric1"
        got = _strip_rows(x, y, kern.METRIC_MANHATTAN, 2.0 if t % 2 else 1.0, False, rows, w)
        want = last_row(x, y, "manhattan", pattern, w)
        lo, hi = max(0, n - 1 - w), min(m - 1, n - 1 + w)
        np.testing.assert_array_equal(got[lo:hi + 1], want[lo:hi + 1], err_msg=f"case {t}")
        assert np.isinf(got[:lo]).all() and np.isinf(got[hi + 1:]).all()
        compared += n > rows
    assert compared > 100


def test_dtw_distances_over_many_strips_keep_their_bits(monkeypatch: pytest.MonkeyPatch) -> None:
    # Through dtw(): 2093 rows are one strip of 2048 and one of 45; with strips of 16 rows, 131 strips.
    # Closed, and open begin + open end (the last row's minimum).
    rng = np.random.default_rng(7)
    default = core._STRIP_ROWS
    for n, m, c in ((2093, 1950, 1), (2029, 1990, 3), (2103, 1960, 4)):
        x = rng.normal(size=(n, c)).cumsum(0)
        y = rng.normal(size=(m, c)).cumsum(0)
        want = last_row(x, y)
        open_rows = last_row(x, y, open_begin=True)
        for rows in (default, 16):
            monkeypatch.setattr(core, "_STRIP_ROWS", rows)
            assert dtw(x, y, return_path=False).distance == want[-1]
            got = dtw(x, y, open_begin=True, open_end=True, return_path=False).distance
            assert got == open_rows.min()
