"""DTW core against dtw-python (the reference implementation of the step patterns and the tie rule)."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import dtw as dtwpy
import numpy as np
import pytest
import xcski.engines.dtw.core as core
from reference_rows import last_row
from scipy.spatial.distance import cdist
from xcski.engines.dtw import dtw, dtw_many

SCIPY_METRIC = {"manhattan": "cityblock", "euclidean": "euclidean", "sqeuclidean": "sqeuclidean"}
PATTERN = {"symmetric1": dtwpy.symmetric1, "symmetric2": dtwpy.symmetric2}


def reference(x: np.ndarray, y: np.ndarray, metric: str, pattern: str, window: int | None = None,
              open_end: bool = False) -> dtwpy.DTW:
    """dtw-python on scipy's local-cost matrix (so 1-sample multichannel series are not transposed)."""
    x2 = x[:, None] if x.ndim == 1 else x
    y2 = y[:, None] if y.ndim == 1 else y
    kw = {} if window is None else {"window_type": "sakoechiba", "window_args": {"window_size": window}}
    return dtwpy.dtw(cdist(x2, y2, SCIPY_METRIC[metric]), step_pattern=PATTERN[pattern], keep_internals=True,
                     open_end=open_end, **kw)


def assert_matches(x: np.ndarray, y: np.ndarray, metric: str, pattern: str,
                   window: int | None = None) -> None:
    ref = reference(x, y, metric, pattern, window)
    ours = dtw(x, y, metric=metric, step_pattern=pattern, window=window, return_cost_matrix=True)
    only = dtw(x, y, metric=metric, step_pattern=pattern, window=window, return_path=False)
    assert ours.distance == pytest.approx(ref.distance, rel=1e-12, abs=1e-9)
    assert only.distance == pytest.approx(ref.distance, rel=1e-12, abs=1e-9)
    np.testing.assert_array_equal(ours.path, np.column_stack((ref.index1, ref.index2)))
    cm = np.where(np.isnan(ref.costMatrix), np.inf, ref.costMatrix)
    np.testing.assert_allclose(ours.cost_matrix, cm, rtol=1e-12, atol=1e-9)
    if pattern == "symmetric2":
        assert ours.normalized_distance == pytest.approx(ref.normalizedDistance, rel=1e-12)
        assert only.normalized_distance == pytest.approx(ref.normalizedDistance, rel=1e-12)
    else:
        assert ours.normalized_distance == pytest.approx(ours.distance / len(ours.path))


@pytest.mark.parametrize("metric", ["manhattan", "euclidean", "sqeuclidean"])
@pytest.mark.parametrize("pattern", ["symmetric1", "symmetric2"])
def test_random_walks_match_dtw_python(metric: str, pattern: str) -> None:
    rng = np.random.default_rng(11)
    for _ in range(12):
        n, m = rng.integers(1, 70, size=2)
        x, y = np.cumsum(rng.normal(size=n)), np.cumsum(rng.normal(size=m))
        assert_matches(x, y, metric, pattern)


@pytest.mark.parametrize("pattern", ["symmetric1", "symmetric2"])
def test_tie_heavy_integer_series_give_identical_paths(pattern: str) -> None:
    # Values in {0, 1, 2}: many equal candidates, so only the same tie rule gives the same path.
    rng = np.random.default_rng(5)
    for _ in range(40):
        n, m = rng.integers(1, 45, size=2)
        assert_matches(rng.integers(0, 3, n).astype(float), rng.integers(0, 3, m).astype(float),
                       "manhattan", pattern)


@pytest.mark.parametrize("pattern", ["symmetric1", "symmetric2"])
def test_sakoe_chiba_window_matches_dtw_python(pattern: str) -> None:
    rng = np.random.default_rng(8)
    for _ in range(20):
        n, m = rng.integers(2, 60, size=2)
        w = int(abs(n - m) + rng.integers(0, 8))
        assert_matches(rng.integers(0, 4, n).astype(float), rng.integers(0, 4, m).astype(float),
                       "manhattan", pattern, window=w)
    # A zero-width band (only the diagonal; every other anti-diagonal is empty) and a one-wide band.
    for n, w in ((1, 0), (17, 0), (17, 1)):
        assert_matches(rng.normal(size=n), rng.normal(size=n), "manhattan", pattern, window=w)
        assert_matches(rng.normal(size=(n, 2)), rng.normal(size=(n, 2)), "euclidean", pattern, window=w)


@pytest.mark.parametrize("metric", ["manhattan", "euclidean", "sqeuclidean"])
def test_multivariate_matches_dtw_python(metric: str) -> None:
    rng = np.random.default_rng(3)
    for _ in range(10):
        n, m = rng.integers(1, 40, size=2)
        assert_matches(rng.normal(size=(n, 3)), rng.normal(size=(m, 3)), metric, "symmetric1")
        assert_matches(rng.integers(0, 2, (n, 2)).astype(float), rng.integers(0, 2, (m, 2)).astype(float),
                       metric, "symmetric2")


def test_edge_cases_match_dtw_python() -> None:
    assert_matches(np.array([3.0]), np.array([5.0]), "manhattan", "symmetric1")
    assert_matches(np.array([3.0]), np.arange(7.0), "manhattan", "symmetric2")
    assert_matches(np.arange(7.0), np.array([3.0]), "manhattan", "symmetric1")
    assert_matches(np.full(20, 2.0), np.full(13, 2.0), "manhattan", "symmetric1")  # constant: all ties
    assert_matches(np.full(9, 1.0), np.full(30, -1.0), "manhattan", "symmetric2")


def test_closed_form_values() -> None:
    # Identical series: zero distance along the diagonal.
    x = np.sin(np.linspace(0, 6, 50))
    r = dtw(x, x)
    assert r.distance == 0.0
    np.testing.assert_array_equal(r.path, np.column_stack((np.arange(50), np.arange(50))))
    # A constant against a constant: every cell costs |a - b|; the shortest path has max(N, M) cells.
    r = dtw(np.zeros(4), np.full(10, 2.0))
    assert r.distance == 20.0 and len(r.path) == 10
    # symmetric2 on constants: every path costs (N + M - 1)|a - b|... minus nothing: diagonal steps
    # weigh 2 and cover two index advances, so g(N-1, M-1) = (N + M - 1)|a - b| for any path.
    r = dtw(np.zeros(4), np.full(10, 2.0), step_pattern="symmetric2")
    assert r.distance == pytest.approx(13 * 2.0)
    assert r.normalized_distance == pytest.approx(26.0 / 14)


def test_open_end_symmetric2_matches_dtw_python() -> None:
    rng = np.random.default_rng(21)
    for _ in range(30):
        n, m = rng.integers(1, 25), rng.integers(1, 50)
        x, y = rng.integers(0, 3, n).astype(float), rng.integers(0, 3, m).astype(float)
        ref = reference(x, y, "manhattan", "symmetric2", open_end=True)
        ours = dtw(x, y, step_pattern="symmetric2", open_end=True)
        assert ours.distance == pytest.approx(ref.distance, abs=1e-12)
        assert ours.normalized_distance == pytest.approx(ref.normalizedDistance)
        np.testing.assert_array_equal(ours.path, np.column_stack((ref.index1, ref.index2)))


def test_open_begin_and_end_find_the_best_subsequence() -> None:
    # Brute force: the best closed alignment of x with any contiguous piece y[a:b+1] (dtw-python).
    rng = np.random.default_rng(4)
    for _ in range(15):
        n, m = rng.integers(1, 10), rng.integers(1, 22)
        x, y = rng.normal(size=n), rng.normal(size=m)
        best = min(reference(x, y[a:b + 1], "manhattan", "symmetric1").distance
                   for a in range(m) for b in range(a, m))
        best_end = min(reference(x, y[:b + 1], "manhattan", "symmetric1").distance for b in range(m))
        best_begin = min(reference(x, y[a:], "manhattan", "symmetric1").distance for a in range(m))
        r = dtw(x, y, open_begin=True, open_end=True)
        assert r.distance == pytest.approx(best, abs=1e-12)
        assert dtw(x, y, open_end=True).distance == pytest.approx(best_end, abs=1e-12)
        assert dtw(x, y, open_begin=True).distance == pytest.approx(best_begin, abs=1e-12)
        a, b = r.path[0, 1], r.path[-1, 1]
        assert r.path[0, 0] == 0 and r.path[-1, 0] == n - 1 and r.end_index == b
        assert reference(x, y[a:b + 1], "manhattan", "symmetric1").distance == pytest.approx(r.distance)


def test_cycle_found_inside_a_longer_recording() -> None:
    t = np.arange(300) / 100.0
    rec = np.sin(2 * np.pi * 1.0 * t) * np.exp(-((t - 1.6) / 0.4) ** 2)
    cycle = rec[140:190]
    r = dtw(cycle, rec, open_begin=True, open_end=True)
    assert r.distance == 0.0
    assert (r.path[0, 1], r.path[-1, 1]) == (140, 189)


def test_checkpointed_path_equals_single_block(monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(9)
    cases = [(rng.integers(0, 3, n).astype(float), rng.integers(0, 3, m).astype(float), w)
             for n, m, w in [(400, 350, None), (333, 300, 40), (257, 999, None), (1, 50, None),
                             (500, 500, 0)]]
    full = [dtw(x, y, window=w) for x, y, w in cases]
    monkeypatch.setattr(core, "_DIRECT_CELLS", 16)  # no single-strip shortcut
    for rows in (1024, 37, 16):  # one strip, and many checkpointed strips
        monkeypatch.setattr(core, "_PATH_ROWS", rows)
        for (x, y, w), f in zip(cases, full, strict=True):
            r = dtw(x, y, window=w)
            assert r.distance == f.distance
            np.testing.assert_array_equal(r.path, f.path)
    monkeypatch.setattr(core, "_STRIP_ROWS", 7)  # distance strips chained through many boundaries
    for x, y, w in cases:
        assert dtw(x, y, window=w, return_path=False).distance == dtw(x, y, window=w).distance


def test_pruned_checkpointed_path_equals_single_block_for_every_kernel(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # The back-tracking pass recomputes only the columns each strip's path can touch (right of the
    # first cell of the row above that is no dearer than the exit).  Ties (small integers), open ends,
    # windows, both step patterns and the kernels (univariate L1, the generic cost for 1-5 channels) must
    # give the same path as one strip holding every step code.
    rng = np.random.default_rng(21)
    cases = []
    for t in range(75):
        n, m = int(rng.integers(2, 160)), int(rng.integers(2, 160))
        ch = (1, 2, 3, 4, 5)[(t // 2) % 5]
        x = rng.integers(0, 3, (n, ch)).astype(float) if t % 3 else rng.normal(size=(n, ch)).cumsum(0)
        y = rng.integers(0, 3, (m, ch)).astype(float) if t % 3 else rng.normal(size=(m, ch)).cumsum(0)
        ob, oe = bool(t % 5 == 1), bool(t % 7 == 2)
        w = None if t % 2 else abs(n - m) + int(rng.integers(0, 30))
        metric = ("manhattan", "euclidean", "sqeuclidean")[t % 3] if t % 4 else "manhattan"
        pattern = "symmetric2" if t % 6 == 5 else "symmetric1"
        if oe and w is not None and n - 1 - w > m - 1:
            w = None
        cases.append((x, y, dict(window=w, open_begin=ob, open_end=oe, metric=metric, step_pattern=pattern)))
    full = [dtw(x, y, **kw) for x, y, kw in cases]
    monkeypatch.setattr(core, "_DIRECT_CELLS", 16)
    monkeypatch.setattr(core, "_PATH_ROWS", 16)
    for (x, y, kw), f in zip(cases, full, strict=True):
        r = dtw(x, y, **kw)
        assert r.distance == f.distance, kw
        np.testing.assert_array_equal(r.path, f.path)


def test_long_series_path_without_full_matrix(monkeypatch: pytest.MonkeyPatch) -> None:
    # 3e7 cells: with the one-strip limit of 4 MB of step codes (the limit before issue 17) the
    # checkpointed path runs.  Its end cost must equal the simple row kernel's (independent of the strips),
    # the banded strips' (a window as wide as the matrix), and the summed local costs along the path.
    monkeypatch.setattr(core, "_DIRECT_CELLS", 4_000_000)
    rng = np.random.default_rng(0)
    x = np.cumsum(rng.normal(size=6000))
    y = np.cumsum(rng.normal(size=5000))
    r = dtw(x, y)
    assert r.distance == last_row(x, y)[-1]
    d = dtw(x, y, window=6000, return_path=False).distance
    assert r.distance == d
    assert dtw(x, y, return_path=False).distance == d
    cost = np.abs(x[r.path[:, 0]] - y[r.path[:, 1]]).sum()
    assert cost == pytest.approx(r.distance, rel=1e-9)
    seen: list[tuple[float, str]] = []
    dtw(x, y, progress=lambda f, stage: seen.append((f, stage)))
    fractions = [f for f, _ in seen]
    assert fractions == sorted(fractions) and fractions[-1] == pytest.approx(1.0)
    assert {stage for _, stage in seen} == {"distance", "path"}


@pytest.mark.parametrize("pattern", ["symmetric1", "symmetric2"])
@pytest.mark.parametrize("ties", [False, True])
def test_checkpointed_path_matches_dtw_python(
    pattern: str, ties: bool, monkeypatch: pytest.MonkeyPatch
) -> None:
    # 2500 x 2300 with at most 4 MB of step codes per strip: checkpointed strips, each recomputed on the
    # pruned columns and followed back through its step codes; dtw-python's full matrix must give the
    # same path.
    monkeypatch.setattr(core, "_DIRECT_CELLS", 4_000_000)
    rng = np.random.default_rng(3 + ties)
    if ties:
        x, y = rng.integers(0, 3, 2500).astype(float), rng.integers(0, 3, 2300).astype(float)
    else:
        x, y = np.cumsum(rng.normal(size=2500)), np.cumsum(rng.normal(size=2300))
    ref = dtwpy.dtw(x, y, dist_method="cityblock", step_pattern=PATTERN[pattern])
    ours = dtw(x, y, step_pattern=pattern)
    assert ours.distance == pytest.approx(ref.distance, rel=1e-12)
    np.testing.assert_array_equal(ours.path, np.column_stack((ref.index1, ref.index2)))


@pytest.mark.parametrize("n", [300, 2500])  # one strip of step codes, and checkpointed strips
def test_cost_overflow_is_a_clear_error_not_a_hang(n: int, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(core, "_DIRECT_CELLS", 4_000_000)
    rng = np.random.default_rng(n)
    x = rng.choice([1e307, -1e307, 0.0], size=n)
    y = rng.choice([1e307, -1e307, 2.0], size=n - 100)
    for return_path in (False, True):
        with pytest.raises(ValueError, match="overflows float64"):
            dtw(x, y, return_path=return_path)


def test_bad_input_is_rejected_with_clear_errors() -> None:
    with pytest.raises(ValueError, match="NaN at sample 2"):
        dtw([1.0, 2.0, np.nan], [1.0, 2.0])
    with pytest.raises(ValueError, match="infinite"):
        dtw([1.0, 2.0], [np.inf])
    with pytest.raises(ValueError, match="empty"):
        dtw([], [1.0])
    with pytest.raises(ValueError, match="channels"):
        dtw(np.zeros((3, 2)), np.zeros((3, 3)))
    with pytest.raises(ValueError, match="metric"):
        dtw([1.0], [1.0], metric="cosine")
    with pytest.raises(ValueError, match="step_pattern"):
        dtw([1.0], [1.0], step_pattern="asymmetric")
    with pytest.raises(ValueError, match=r"\|N - M\| = 5"):
        dtw(np.zeros(5), np.zeros(10), window=3)
    with pytest.raises(ValueError, match="rows without any cell"):
        dtw(np.zeros(10), np.zeros(5), window=3)
    with pytest.raises(ValueError, match="window"):
        dtw(np.zeros(10), np.zeros(5), window=-1)
    with pytest.raises(ValueError, match="shape"):
        dtw(np.zeros((2, 2, 2)), np.zeros(3))
    with pytest.raises(ValueError, match="not computed"):
        _ = dtw([1.0], [2.0], return_path=False).index1


def test_batch_on_all_cores_matches_sequential() -> None:
    rng = np.random.default_rng(1)
    query = np.sin(np.linspace(0, 2 * np.pi, 120))
    refs = [np.sin(np.linspace(0, 2 * np.pi, int(n))) + 0.1 * rng.normal(size=int(n))
            for n in rng.integers(80, 160, 25)]
    seq = [dtw(query, r) for r in refs]
    seen: list[float] = []
    par = dtw_many(query, refs, max_workers=2, progress=lambda f, stage: seen.append(f))  # threads
    assert [p.distance for p in par] == [s.distance for s in seq]
    assert all(np.array_equal(p.path, s.path) for p, s in zip(par, seq, strict=True))
    assert seen[-1] == 1.0
    with ThreadPoolExecutor(max_workers=2) as ex:
        par2 = dtw_many(query, refs, executor=ex, return_path=False)
    assert [p.distance for p in par2] == [s.distance for s in seq]
    # Small batches run in the caller's thread by default, distances in one compiled call: same
    # results, and the progress reaches 1.
    seen.clear()
    inline = dtw_many(query, refs, return_path=False, progress=lambda f, stage: seen.append(f))
    assert [p.distance for p in inline] == [s.distance for s in seq]
    assert seen == [1.0]
    assert dtw_many(query, []) == []


def test_checkpointed_path_memory_is_linear() -> None:
    # 15 000 x 15 000 (2.25e8 cells, beyond one strip of step codes): the path must not hold a byte per
    # cell (225 MB) but one strip of 1024 rows of step codes (16 MB) and a row per strip (1.8 MB).
    import tracemalloc

    rng = np.random.default_rng(12)
    x, y = rng.normal(size=15_000).cumsum(), rng.normal(size=15_000).cumsum()
    assert core._DIRECT_CELLS < 15_000 * 15_000
    tracemalloc.start()
    try:
        r = dtw(x, y)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 24 * 2**20, peak
    assert r.distance == last_row(x, y)[-1]
    assert tuple(r.path[0]) == (0, 0) and tuple(r.path[-1]) == (14_999, 14_999)
