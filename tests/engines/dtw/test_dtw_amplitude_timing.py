"""Amplitude and timing apart, on real strides (gaitmap foot pitch, heel strike to heel strike): known
bumps added in stance and in swing are found with their size and place; a slower cycle and a later
toe-off show as timing, not as amplitude."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from dtw_real_strides import FS, foot_pitch_strides
from xcski.engines.technique import (
    Baseline,
    Comparison,
    amplitude_timing,
    build_baseline,
    compare_to_baseline,
    pool_comparisons,
    registration_baseline,
)

STANCE, SWING = 0.35, 0.85  # foot flat (slope ≈ 0) and the steep fall of the pitch angle before contact


def bump(c: np.ndarray, amplitude: float, at: float, width: float = 0.04) -> np.ndarray:
    u = np.arange(c.size) / c.size
    return c + amplitude * np.exp(-0.5 * ((u - at) / width) ** 2)


def rewarp(c: np.ndarray, old: float | None = None, new: float | None = None, stretch: float = 1.0
           ) -> np.ndarray:
    """The same stride with phase ``old`` moved to ``new`` (piecewise linear) and/or ``stretch`` × longer."""
    n = int(round(c.size * stretch))
    g = np.arange(c.size + 1) / c.size
    x = np.append(c, 2 * c[-1] - c[-2])
    u = np.arange(n) / n
    src = u if old is None else np.interp(u, [0.0, new, 1.0], [0.0, old, 1.0])
    return np.interp(src, g, x)


@pytest.fixture(scope="module")
def strides(external_dir: Path) -> tuple[list[np.ndarray], list[np.ndarray], Baseline]:
    cycles, _ = foot_pitch_strides(external_dir)
    ref, held = cycles[0::2], cycles[1::2]
    return ref, held, build_baseline(ref, FS, window_fraction=0.2, max_iter=5)


@pytest.mark.parametrize("where", [STANCE, SWING])
def test_bumps_are_found_with_their_size_and_place(strides: tuple, where: float) -> None:
    _, held, b = strides
    peaks, places = [], []
    for a in (0.0, 2.0, 5.0, 10.0, 20.0):
        at = compare_to_baseline([bump(c, a, where) for c in held], b).amplitude_timing
        mean = np.asarray(at["amplitude_mean"])
        k = int(np.argmax(mean))
        peaks.append(mean[k])
        places.append(at["phase"][k])
        if a >= 10:
            assert abs(mean[k] - a) <= 0.25 * a, (where, a, mean[k])
            assert abs(at["phase"][k] - where) <= 0.05, (where, a, at["phase"][k])
            # Beyond the baseline's own spread there.
            assert mean[k] / at["amplitude_sd"][k] > 2
    assert np.all(np.diff(peaks) > 0), peaks
    # Every single stride, not only the session mean, puts a 20° bump at its place.
    at = compare_to_baseline([bump(c, 20.0, where) for c in held], b).amplitude_timing
    per_cycle = np.asarray(at["phase"])[np.argmax(np.asarray(at["amplitude"]), axis=1)]
    assert np.all(np.abs(per_cycle - where) <= 0.05)


def test_full_dtw_alone_hides_the_swing_bump(strides: tuple) -> None:
    # Why the registration exists: the DTW-aligned local deviation absorbs most of a 20° swing bump.
    _, held, b = strides
    plain = compare_to_baseline(held, b)
    bumped = compare_to_baseline([bump(c, 20.0, SWING) for c in held], b)
    dtw_seen = (bumped.local_deviation.mean(axis=0) - plain.local_deviation.mean(axis=0)).max()
    registered_seen = (np.asarray(bumped.amplitude_timing["amplitude_mean"])
                       - np.asarray(plain.amplitude_timing["amplitude_mean"])).max()
    assert dtw_seen < 0.5 * 20.0 < registered_seen


def test_slower_cycles_and_a_later_toe_off_are_timing_not_amplitude(strides: tuple) -> None:
    _, held, b = strides
    plain = compare_to_baseline(held, b)
    base_amp = float(np.abs(plain.amplitude_timing["amplitude_mean"]).max())
    slow = compare_to_baseline([rewarp(c, stretch=1.1) for c in held], b)
    assert float(np.abs(slow.amplitude_timing["amplitude_mean"]).max()) <= base_amp + 0.3
    assert abs(slow.amplitude_timing["peak_timing"]) < 0.01
    assert slow.feature_delta["cycle_time"] == pytest.approx(0.1 * plain.feature_mean["cycle_time"]
                                                             + plain.feature_delta["cycle_time"], rel=0.05)
    assert slow.tests["cycle_time"]["changed"]
    # Toe-off 5 % of the cycle later (swing starts later, same angles).
    late = compare_to_baseline([rewarp(c, 0.67, 0.72) for c in held], b).amplitude_timing
    assert late["peak_timing"] == pytest.approx(0.05, abs=0.015)
    assert abs(late["peak_timing_phase"] - 0.67) <= 0.05
    # Linear time normalisation alone would have reported it as a large amplitude change.
    ref = strides[0]
    linear = amplitude_timing([rewarp(c, 0.67, 0.72) for c in held],
                              registration_baseline(ref, method="linear"))
    assert np.abs(late["amplitude_mean"]).max() < 0.25 * np.abs(linear.amplitude_mean).max()


def test_amplitude_timing_survives_storage_and_pooling(strides: tuple) -> None:
    _, held, b = strides
    b2 = Baseline.from_dict(json.loads(json.dumps(b.to_dict())))
    assert b2.registration is not None
    np.testing.assert_allclose(b2.registration.template, b.registration.template)
    parts = [compare_to_baseline(held[:6], b2), compare_to_baseline(held[6:], b2)]
    parts = [Comparison.from_dict(json.loads(json.dumps(p.to_dict(), allow_nan=False))) for p in parts]
    pooled = pool_comparisons(parts)
    whole = compare_to_baseline(held, b)
    np.testing.assert_allclose(pooled.amplitude_timing["amplitude_mean"],
                               whole.amplitude_timing["amplitude_mean"], atol=1e-9)
    for k in whole.feature_z:
        assert pooled.feature_z[k] == pytest.approx(whole.feature_z[k], rel=1e-9)
    assert pooled.tests["distance"]["p"] == pytest.approx(whole.tests["distance"]["p"], rel=1e-9)
