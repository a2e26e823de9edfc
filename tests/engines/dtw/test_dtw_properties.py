"""Property tests of the §4.1 path conditions (boundary, monotonicity, step size) and of the cost."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from xcski.engines.dtw import dtw

values = st.floats(-100, 100, allow_nan=False, allow_infinity=False)
series = st.integers(1, 40).flatmap(lambda n: arrays(np.float64, n, elements=values))
ties = st.integers(0, 2).map(float)
small_ints = st.integers(1, 30).flatmap(lambda n: arrays(np.float64, n, elements=ties))


def local(x: np.ndarray, y: np.ndarray, path: np.ndarray) -> np.ndarray:
    return np.abs(x[path[:, 0]] - y[path[:, 1]])


def check_steps(path: np.ndarray) -> None:
    steps = np.diff(path, axis=0)
    # Monotonicity and step size: each step is (1,1), (0,1) or (1,0).
    assert np.all((steps >= 0) & (steps <= 1))
    assert np.all(steps.sum(axis=1) >= 1)


@settings(max_examples=150, deadline=None)
@given(x=st.one_of(series, small_ints), y=st.one_of(series, small_ints),
       pattern=st.sampled_from(["symmetric1", "symmetric2"]))
def test_closed_path_conditions(x: np.ndarray, y: np.ndarray, pattern: str) -> None:
    r = dtw(x, y, step_pattern=pattern)
    p = r.path
    n, m = x.size, y.size
    # Boundary condition.
    assert tuple(p[0]) == (0, 0) and tuple(p[-1]) == (n - 1, m - 1)
    check_steps(p)
    # Length L ∈ [max(N, M), N + M - 1] (§4.1).
    assert max(n, m) <= len(p) <= n + m - 1
    # The distance is the path's weighted local cost (diagonal steps weigh 2 in symmetric2).
    c = local(x, y, p)
    w = np.ones(len(p))
    if pattern == "symmetric2" and len(p) > 1:
        w[1:][np.all(np.diff(p, axis=0) == 1, axis=1)] = 2.0
    assert np.isclose(r.distance, float((w * c).sum()), rtol=1e-9, atol=1e-9)
    # Optimality against two simple feasible paths: diagonal-then-edge, and edge-then-diagonal.
    for alt in (_corner_path(n, m, first=True), _corner_path(n, m, first=False)):
        wa = np.ones(len(alt))
        if pattern == "symmetric2" and len(alt) > 1:
            wa[1:][np.all(np.diff(alt, axis=0) == 1, axis=1)] = 2.0
        assert r.distance <= float((wa * local(x, y, alt)).sum()) + 1e-9


def _corner_path(n: int, m: int, first: bool) -> np.ndarray:
    if first:
        pts = [(0, j) for j in range(m)] + [(i, m - 1) for i in range(1, n)]
    else:
        pts = [(i, 0) for i in range(n)] + [(n - 1, j) for j in range(1, m)]
    return np.array(pts)


@settings(max_examples=100, deadline=None)
@given(x=series, y=series, extra=st.integers(0, 10))
def test_window_paths_stay_in_the_band(x: np.ndarray, y: np.ndarray, extra: int) -> None:
    w = abs(x.size - y.size) + extra
    r = dtw(x, y, window=w)
    assert np.all(np.abs(r.path[:, 0] - r.path[:, 1]) <= w)
    check_steps(r.path)
    # A band can only remove paths: never cheaper than the unconstrained optimum.
    assert r.distance >= dtw(x, y, return_path=False).distance - 1e-9


@settings(max_examples=100, deadline=None)
@given(x=series, y=series)
def test_open_ends_relax_only_the_boundary(x: np.ndarray, y: np.ndarray) -> None:
    r = dtw(x, y, open_begin=True, open_end=True)
    p = r.path
    assert p[0, 0] == 0 and p[-1, 0] == x.size - 1
    check_steps(p)
    assert np.isclose(r.distance, local(x, y, p).sum(), rtol=1e-9, atol=1e-9)
    assert r.distance <= dtw(x, y, open_end=True).distance + 1e-9
    assert dtw(x, y, open_end=True).distance <= dtw(x, y).distance + 1e-9


@settings(max_examples=60, deadline=None)
@given(x=series, y=series)
def test_symmetric1_is_symmetric_in_its_arguments(x: np.ndarray, y: np.ndarray) -> None:
    assert np.isclose(dtw(x, y).distance, dtw(y, x).distance, rtol=1e-12, atol=1e-9)
