"""Short alignments (stroke cycles): distances, banded distances, paths and batches agree bit for bit.

A window as wide as the series puts every cell inside it, so the alignment is the same, but ``dtw`` then
runs the banded diagonal ranges of the strips; paths run the step-code strips; the simple row kernel
(``reference_rows``) and dtw-python give reference values and paths on top.  (These tests once checked
the compiled short-alignment calls of ``_whole_rows``, removed in issue 17; their assertions stay.)
"""

from __future__ import annotations

import dtw as dtwpy
import numpy as np
import pytest
from reference_rows import last_row
from xcski.engines.dtw import dtw, dtw_many

METRICS = ["manhattan", "euclidean", "sqeuclidean"]
PATTERNS = ["symmetric1", "symmetric2"]
MAX_CHANNELS = 4  # the channel counts the removed register kernels covered; 5+ in test_dtw_core


def _series(rng: np.random.Generator, n: int, c: int, ties: bool) -> np.ndarray:
    a = rng.integers(0, 3, size=(n, c)).astype(float) if ties else rng.normal(size=(n, c)).cumsum(0)
    return a[:, 0].copy() if c == 1 and rng.random() < 0.5 else a


@pytest.mark.parametrize("pattern", PATTERNS)
def test_short_distances_equal_the_general_sweep_bit_for_bit(pattern: str) -> None:
    rng = np.random.default_rng(7 if pattern == "symmetric1" else 8)
    for t in range(160):
        c = 1 + t % MAX_CHANNELS
        # Lengths across the strip heights: below one strip, whole strips, whole strips and a rest.
        n, m = int(rng.integers(1, 48)), int(rng.integers(1, 48))
        x, y = _series(rng, n, c, t % 3 == 0), _series(rng, m, c, t % 3 == 0)
        metric = METRICS[t % 3]
        ob, oe = bool(t & 4), bool(t & 8)
        fast = dtw(x, y, metric=metric, step_pattern=pattern, open_begin=ob, open_end=oe, return_path=False)
        banded = dtw(x, y, metric=metric, step_pattern=pattern, window=max(n, m), open_begin=ob, open_end=oe,
                     return_path=False)
        path = dtw(x, y, metric=metric, step_pattern=pattern, window=max(n, m), open_begin=ob, open_end=oe)
        assert fast.distance == banded.distance == path.distance, (t, n, m, c, metric, ob, oe)
        ref = last_row(x, y, metric, pattern, open_begin=ob)
        assert fast.distance == ref[fast.end_index]  # the simple row kernel's cost at the end cell
        if oe and pattern == "symmetric1":
            assert fast.end_index == int(np.argmin(ref))
        assert fast.end_index == banded.end_index == path.end_index
        assert fast.path is None and fast.window is None
        if pattern == "symmetric2" and not ob:
            assert fast.normalized_distance == path.normalized_distance
        else:  # needs the path's length (symmetric1) or start (open begin)
            assert np.isnan(fast.normalized_distance)


@pytest.mark.parametrize("pattern", PATTERNS)
def test_short_banded_distances_equal_the_step_code_kernel_bit_for_bit(pattern: str) -> None:
    # Sakoe-Chiba bands from |N - M| (the narrowest a closed alignment allows) to wider than the series.
    rng = np.random.default_rng(27 if pattern == "symmetric1" else 28)
    for t in range(200):
        c = 1 + t % MAX_CHANNELS
        n, m = int(rng.integers(1, 64)), int(rng.integers(1, 64))
        oe = bool(t & 8)
        narrowest = max(0, n - m) if oe else abs(n - m)
        w = int(rng.integers(narrowest, max(n, m) + 2))
        x, y = _series(rng, n, c, t % 3 == 0), _series(rng, m, c, t % 3 == 0)
        kw = dict(metric=METRICS[t % 3], step_pattern=pattern, window=w, open_begin=bool(t & 4), open_end=oe)
        fast = dtw(x, y, return_path=False, **kw)
        codes = dtw(x, y, **kw)
        assert fast.distance == codes.distance, (t, n, m, kw)
        assert fast.end_index == codes.end_index and fast.window == w


def test_short_banded_distance_matches_dtw_python() -> None:
    rng = np.random.default_rng(9)
    x, y = rng.normal(size=900).cumsum(), rng.normal(size=870).cumsum()
    for w in (30, 90, 400):
        ref = dtwpy.dtw(x, y, dist_method="cityblock", step_pattern="symmetric1", window_type="sakoechiba",
                        window_args={"window_size": w}, distance_only=True)
        assert dtw(x, y, window=w, return_path=False).distance == pytest.approx(ref.distance, rel=1e-12)


@pytest.mark.parametrize("c", [1, 2, 3, 4])
def test_a_703_by_640_distance_equals_dtw_python(c: int) -> None:
    # 703 x 640 (0.45 M cells; once the wide register strips' range): one distance strip.
    n, m = 703, 640
    rng = np.random.default_rng(c)
    x, y = rng.normal(size=(n, c)).cumsum(0), rng.normal(size=(m, c)).cumsum(0)
    ref = dtwpy.dtw(x, y, dist_method="cityblock", step_pattern="symmetric1", distance_only=True)
    assert dtw(x, y, return_path=False).distance == pytest.approx(ref.distance, rel=1e-12)
    for ob, oe in [(False, False), (True, False), (False, True), (True, True)]:
        ours = dtw(x, y, open_begin=ob, open_end=oe, return_path=False)
        assert ours.distance == dtw(x, y, window=n, open_begin=ob, open_end=oe, return_path=False).distance


def test_symmetric2_start_that_overflows_takes_the_general_sweep() -> None:
    # 2 d(0, 0) overflows: the overflow of the accumulated cost is reported as a clear error.
    x, y = np.array([1e308, 0.0, 1.0]), np.array([-1e308, 0.0])
    with pytest.raises(ValueError, match="overflows float64"):
        dtw(x, y, step_pattern="symmetric2", return_path=False)


@pytest.mark.parametrize("where", ["x", "y"])
def test_non_finite_samples_are_named(where: str) -> None:
    x, y = np.zeros((30, 3)), np.ones((25, 3))
    (x if where == "x" else y)[17, 2] = np.nan
    with pytest.raises(ValueError, match=f"{where}: NaN at sample 17, channel 2"):
        dtw(x, y, return_path=False)
    (x if where == "x" else y)[17, 2] = -np.inf
    with pytest.raises(ValueError, match=f"{where}: an infinite value at sample 17, channel 2"):
        dtw(x, y, return_path=False)


def test_first_non_finite_is_the_first_in_c_order() -> None:
    a = np.zeros((4, 3))
    assert dtw(a, a, return_path=False).distance == 0.0  # none: no error
    a[2, 1], a[3, 0] = np.inf, np.nan
    with pytest.raises(ValueError, match="an infinite value at sample 2, channel 1"):
        dtw(a, np.zeros((4, 3)), return_path=False)


@pytest.mark.parametrize("pattern", PATTERNS)
def test_short_paths_equal_the_step_code_kernel_bit_for_bit(pattern: str) -> None:
    # Whole rows against a window as wide as the series (the banded diagonal ranges of the step-code strips).
    rng = np.random.default_rng(17 if pattern == "symmetric1" else 18)
    for t in range(200):
        c = 1 + t % MAX_CHANNELS
        n, m = int(rng.integers(1, 64)), int(rng.integers(1, 64))
        x, y = _series(rng, n, c, t % 3 == 0), _series(rng, m, c, t % 3 == 0)
        kw = dict(metric=METRICS[t % 3], step_pattern=pattern, open_begin=bool(t & 4), open_end=bool(t & 8))
        fast = dtw(x, y, **kw)
        codes = dtw(x, y, window=max(n, m), **kw)
        assert fast.distance == codes.distance, (t, n, m, kw)
        np.testing.assert_array_equal(fast.path, codes.path)
        assert fast.end_index == codes.end_index
        assert fast.normalized_distance == codes.normalized_distance


def test_short_path_ties_match_dtw_python() -> None:
    # Integer series with many equal costs: the tie rule (diagonal, then (i, j-1), then (i-1, j)) decides
    # the path; dtw-python's must come out, for lengths on and off the 10-row strips.
    rng = np.random.default_rng(5)
    for n, m in [(10, 10), (20, 13), (37, 41), (300, 271), (999, 1000)]:
        x, y = rng.integers(0, 3, n).astype(float), rng.integers(0, 3, m).astype(float)
        for pattern in PATTERNS:
            ref = dtwpy.dtw(x, y, dist_method="cityblock", step_pattern=pattern)
            ours = dtw(x, y, step_pattern=pattern)
            assert ours.distance == pytest.approx(ref.distance, rel=1e-12)
            np.testing.assert_array_equal(ours.path, np.column_stack((ref.index1, ref.index2)))


def _same(a: object, b: object) -> bool:
    return a == b or (isinstance(a, float) and isinstance(b, float) and np.isnan(a) and np.isnan(b))


@pytest.mark.parametrize("pattern", PATTERNS)
@pytest.mark.parametrize("banded", [False, True])
def test_batches_of_short_distances_equal_dtw_per_reference(pattern: str, banded: bool) -> None:
    # dtw_many in the caller's thread and on two threads.
    rng = np.random.default_rng(40 + banded + 2 * (pattern == "symmetric2"))
    for t in range(16):
        c = 1 + t % MAX_CHANNELS
        n = int(rng.integers(1, 90))
        ties = t % 2 == 0  # small integers: equal costs, and equal candidates for an open end
        q = _series(rng, n, c, ties)
        lengths = rng.integers(1, 90, size=int(rng.integers(1, 9)))
        refs = [_series(rng, int(k), c, ties) for k in lengths]
        kw = dict(metric=METRICS[t % 3], step_pattern=pattern, open_begin=bool(t & 4), open_end=bool(t & 8))
        narrowest = [max(0, n - k) if kw["open_end"] else abs(n - k) for k in lengths]
        windows = [w + int(rng.integers(0, 9)) for w in narrowest] if banded else [None] * len(refs)
        for workers in (None, 2):
            batch = dtw_many(q, refs, window=windows, return_path=False, max_workers=workers, **kw)
            for r, w, got in zip(refs, windows, batch, strict=True):
                one = dtw(q, r, window=w, return_path=False, **kw)
                for field in ("distance", "normalized_distance", "end_index", "n", "m", "metric",
                              "step_pattern", "window", "open_begin", "open_end"):
                    assert _same(getattr(got, field), getattr(one, field)), (t, field, w)
                assert got.path is None


def test_batch_references_the_compiled_loop_cannot_finish_go_through_dtw() -> None:
    q = np.array([1e308, 0.0, 1.0, 2.0])
    fine, start_overflows = np.array([0.0, 1.0, 2.0]), np.array([-1e308, 0.0, 1.0])
    # symmetric2: 2 d(0, 0) overflows for the second reference, so dtw takes its general route, whose
    # accumulated cost overflows: the same clear error as for a single alignment.
    with pytest.raises(ValueError, match="overflows float64"):
        dtw_many(q, [fine, start_overflows], step_pattern="symmetric2", return_path=False)
    # Mixed windows (some None) are aligned one by one; the results are the same.
    refs = [np.arange(5.0), np.arange(7.0) * 0.5]
    mixed = dtw_many(np.arange(6.0), refs, window=[None, 3], return_path=False)
    assert [r.distance for r in mixed] == [dtw(np.arange(6.0), refs[0], return_path=False).distance,
                                           dtw(np.arange(6.0), refs[1], window=3, return_path=False).distance]


@pytest.mark.parametrize("pattern", PATTERNS)
def test_batches_of_short_paths_equal_dtw_per_reference(pattern: str) -> None:
    # dtw_many's paths in the caller's thread and on two threads; references and queries of 1..89 samples.
    rng = np.random.default_rng(60 + (pattern == "symmetric2"))
    for t in range(16):
        c = 1 + t % MAX_CHANNELS
        ties = t % 2 == 0
        n = int(rng.integers(1, 90))
        q = _series(rng, n, c, ties)
        refs = [_series(rng, int(k), c, ties) for k in rng.integers(1, 90, size=int(rng.integers(1, 9)))]
        kw = dict(metric=METRICS[t % 3], step_pattern=pattern, open_begin=bool(t & 4), open_end=bool(t & 8))
        for workers in (None, 2):
            batch = dtw_many(q, refs, max_workers=workers, **kw)
            for r, got in zip(refs, batch, strict=True):
                one = dtw(q, r, **kw)
                np.testing.assert_array_equal(got.path, one.path)
                for field in ("distance", "normalized_distance", "end_index", "n", "m", "metric",
                              "step_pattern", "window", "open_begin", "open_end"):
                    assert _same(getattr(got, field), getattr(one, field)), (t, field)


def test_a_batch_mixing_lengths() -> None:
    # N = 700 against references of 500-650 (once below and above the wide register strips' threshold).
    rng = np.random.default_rng(3)
    q = rng.normal(size=700).cumsum()
    refs = [rng.normal(size=k).cumsum() for k in (500, 600, 500, 650)]
    batch = dtw_many(q, refs, return_path=False)
    assert [r.distance for r in batch] == [dtw(q, r, return_path=False).distance for r in refs]
