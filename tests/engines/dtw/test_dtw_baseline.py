"""Baselines (DBA template, envelope, features), comparisons and evolution."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from tslearn.barycenters import dtw_barycenter_averaging
from xcski.engines.dtw import dtw
from xcski.engines.technique import (
    Baseline,
    Comparison,
    build_baseline,
    compare_to_baseline,
    cycle_features,
    dba,
    evolution,
    split_cycles,
)

GAITMAP_FS = 204.8


def bump_cycle(n: int, warp: float = 0.0, peak_at: float = 0.7) -> np.ndarray:
    """A knee-flexion-like cycle (stance bump + swing peak of 65°) with a smooth time warp."""
    u = np.arange(n) / n
    w = u + warp * np.sin(np.pi * u) ** 2 * np.sin(2 * np.pi * u)
    return 5 + 15 * np.exp(-((w - 0.15) / 0.07) ** 2) + 60 * np.exp(-((w - peak_at) / 0.08) ** 2)


def gaitmap_left_strides(external_dir: Path) -> tuple[list[np.ndarray], np.ndarray]:
    data = np.loadtxt(external_dir / "gaitmap" / "imu_sample.csv", delimiter=",", skiprows=2)
    b = np.genfromtxt(external_dir / "gaitmap" / "stride_borders_sample.csv", delimiter=",", skip_header=1,
                      dtype=None, encoding=None)
    se = np.array([(r[2], r[3]) for r in b if r[1] == "left"], dtype=np.int64)
    # gyr_ml of the left foot (deg/s); strides are contiguous within a walking bout, with gaps at turns.
    cycles = [split_cycles(-data[:, 9], [a, b])[0] for a, b in se]
    return cycles, se


def test_features_closed_form() -> None:
    tri = np.array([0.0, 1.0, 4.0, 2.0, -1.0])  # peak 4 at index 2 of 5, min -1
    f = cycle_features([tri], fs=50.0)
    assert f["peak"][0] == 4.0 and f["peak_timing"][0] == pytest.approx(0.4)
    assert f["range_of_motion"][0] == 5.0 and f["cycle_time"][0] == pytest.approx(0.1)
    g = cycle_features([tri], fs=50.0, peak="min")
    assert g["peak"][0] == -1.0 and g["peak_timing"][0] == pytest.approx(0.8)


def test_dba_of_identical_cycles_is_that_cycle() -> None:
    c = bump_cycle(90)
    b = build_baseline([c, c, c], fs=100.0)
    np.testing.assert_array_equal(b.template, c)
    np.testing.assert_allclose(b.envelope_sd, 0.0, atol=1e-12)
    np.testing.assert_array_equal(b.member_distances, np.zeros(3))


def test_dba_keeps_the_peak_that_a_plain_mean_smears() -> None:
    rng = np.random.default_rng(2)
    members = [bump_cycle(int(n), warp=float(w)) for n, w in zip(rng.integers(95, 125, 12),
                                                                  rng.uniform(-0.12, 0.12, 12), strict=True)]
    tpl, history = dba(members)
    assert np.all(np.diff(history) <= 1e-9)  # the summed DTW cost never increases (see module docstring)
    # Plain mean after resampling every member to 100 samples (the naive template).
    grid = np.linspace(0, 1, 100)
    naive = np.mean([np.interp(grid, np.linspace(0, 1, m.size), m) for m in members], axis=0)
    true_peak = 65.0
    assert abs(tpl.max() - true_peak) < 0.5
    assert abs(naive.max() - true_peak) > 3 * abs(tpl.max() - true_peak)
    # Range of motion preserved as well: the true curve spans 5 .. 65.
    assert np.ptp(tpl) == pytest.approx(60.0, abs=0.6)


def test_dba_step_matches_tslearn_for_squared_euclidean() -> None:
    # tslearn's DBA (Petitjean's mean update, squared-Euclidean DTW): one update from the same start.
    rng = np.random.default_rng(7)
    members = [np.cumsum(rng.normal(size=int(n))) for n in rng.integers(30, 45, 6)]
    init = members[0].copy()
    ours, _ = dba(members, metric="sqeuclidean", init=init, max_iter=1)
    ref = dtw_barycenter_averaging([m[:, None] for m in members], init_barycenter=init[:, None], max_iter=1)
    np.testing.assert_allclose(ours, ref[:, 0], rtol=1e-10, atol=1e-10)


def test_envelope_and_comparison_z_scores() -> None:
    rng = np.random.default_rng(3)
    members = [bump_cycle(int(n), warp=float(w)) + rng.normal(0, 0.3) for n, w in
               zip(rng.integers(95, 115, 8), rng.uniform(-0.08, 0.08, 8), strict=True)]
    b = build_baseline(members, fs=100.0, member_ids=[f"trial{k}" for k in range(8)], signal="right knee",
                       unit="deg")
    assert b.members_aligned.shape == (8, b.template.size)
    np.testing.assert_allclose(b.envelope_mean, b.members_aligned.mean(axis=0))
    np.testing.assert_allclose(b.envelope_sd, b.members_aligned.std(axis=0, ddof=1))
    # The template itself: distance 0, no local deviation.
    same = compare_to_baseline(b.template, b)
    assert same.distances[0] == 0.0
    np.testing.assert_allclose(same.local_deviation[0], 0.0, atol=1e-12)
    # A stiffer knee (peak 10° lower) that also takes longer.
    trial = bump_cycle(130) - 10 * np.exp(-((np.arange(130) / 130 - 0.7) / 0.08) ** 2)
    cmp = compare_to_baseline(trial, b)
    peaks = np.array([m.max() for m in members])
    assert cmp.feature_delta["peak"] == pytest.approx(trial.max() - peaks.mean())
    # Effect size: delta in SDs of a single member cycle (Glass's Δ).
    assert cmp.feature_effect["peak"] == pytest.approx((trial.max() - peaks.mean()) / peaks.std(ddof=1))
    times = np.array([m.size for m in members]) / 100.0
    assert cmp.feature_effect["cycle_time"] == pytest.approx((1.3 - times.mean()) / times.std(ddof=1))
    # Session-level score of one new cycle: a prediction t, delta / (s·√(1 + 1/n)).
    assert cmp.feature_z["peak"] == pytest.approx((trial.max() - peaks.mean())
                                                  / (peaks.std(ddof=1) * np.sqrt(1 + 1 / 8)))
    # The deviation is largest around the swing peak (70 % of the template), about -10°.
    k = int(np.argmin(cmp.local_deviation[0]))
    assert abs(k / b.template.size - 0.7) < 0.05
    assert cmp.local_deviation[0, k] == pytest.approx(-10.0, abs=1.5)
    assert cmp.distance_z > 3
    many = compare_to_baseline([members[0], trial], b)
    assert many.n_cycles == 2 and many.distances[1] == pytest.approx(cmp.distances[0])
    assert many.distances[0] == pytest.approx(dtw(b.template, members[0]).distance)


def test_serialisation_round_trip() -> None:
    members = [bump_cycle(n) for n in (96, 100, 104)]
    b = build_baseline(members, fs=100.0, member_ids=["a", "b", "c"], window_fraction=0.2)
    b2 = Baseline.from_dict(json.loads(json.dumps(b.to_dict())))
    np.testing.assert_array_equal(b2.template, b.template)
    np.testing.assert_array_equal(b2.members_aligned, b.members_aligned)
    assert b2.member_ids == ["a", "b", "c"] and b2.window_fraction == 0.2
    for k, v in b.member_features.items():
        np.testing.assert_array_equal(b2.member_features[k], v)
    c = compare_to_baseline(members[1], b)
    d = json.loads(json.dumps(c.to_dict(include_paths=True), allow_nan=False))
    c2 = Comparison.from_dict(d)
    np.testing.assert_array_equal(c2.aligned, c.aligned)
    np.testing.assert_array_equal(c2.paths[0], c.paths[0])
    with pytest.raises(ValueError, match="not a serialised Baseline"):
        Baseline.from_dict({"kind": "other"})


def test_evolution_orders_sessions_and_tracks_features() -> None:
    members = [bump_cycle(n) for n in (96, 100, 104, 100)]
    b = build_baseline(members, fs=100.0)
    later = compare_to_baseline([bump_cycle(100, peak_at=0.75), bump_cycle(102, peak_at=0.75)], b)
    earlier = compare_to_baseline([bump_cycle(100)], b)
    ev = evolution([("2026-02-10", later), ("2026-01-05", earlier)])
    assert ev.dates == ["2026-01-05", "2026-02-10"]
    np.testing.assert_allclose(ev.distance_mean, [earlier.distance_mean, later.distance_mean])
    # The swing peak moved later by 5 % of the cycle in the second session.
    assert ev.feature_delta["peak_timing"][1] == pytest.approx(0.05 + ev.feature_delta["peak_timing"][0],
                                                               abs=0.011)
    rows = ev.to_rows()
    assert rows[1]["n_cycles"] == 2 and json.dumps(rows, allow_nan=False)
    with pytest.raises(ValueError, match="ISO date"):
        evolution([("last tuesday", earlier)])


def test_baseline_from_real_strides(external_dir: Path) -> None:
    cycles, se = gaitmap_left_strides(external_dir)
    ref, rest = cycles[2:12], cycles[12:-1]  # steady-state strides; the last one is the stopping stride
    b = build_baseline(ref, fs=GAITMAP_FS, window_fraction=0.2)
    # Cycle time straight from the hand-labelled borders.
    np.testing.assert_allclose(b.member_features["cycle_time"], (se[2:12, 1] - se[2:12, 0]) / GAITMAP_FS)
    assert np.all(np.diff(b.dba_cost) <= 1e-9)
    cmp = compare_to_baseline(rest, b)
    np.testing.assert_allclose(cmp.features["peak"], [c.max() for c in rest])
    # Held-out strides of the same walk look like the members; the same stride played backwards does not
    # (gait is not time-reversible: swing ends in a heel strike, it does not start with one).
    member_d = b.member_distances
    assert np.median(cmp.distances) < member_d.mean() + 3 * member_d.std(ddof=1)
    backwards = compare_to_baseline([c[::-1] for c in rest], b)
    assert np.all(backwards.distances > cmp.distances)


def test_pooled_comparisons_equal_one_comparison_of_all_cycles() -> None:
    """Pooling per-recording comparisons of a session gives the same distances and feature means as
    comparing all its cycles at once."""
    from xcski.engines.technique import build_baseline, compare_to_baseline, pool_comparisons

    t = np.linspace(0.0, 1.0, 100, endpoint=False)
    rng = np.random.default_rng(5)
    members = [np.sin(2 * np.pi * t) + 0.05 * rng.standard_normal(t.size) for _ in range(4)]
    baseline = build_baseline(members, 100.0)
    def cycle() -> np.ndarray:
        return 1.2 * np.sin(2 * np.pi * t) + 0.05 * rng.standard_normal(t.size)

    trials = [[cycle() for _ in range(k)] for k in (2, 3)]
    pooled = pool_comparisons([compare_to_baseline(c, baseline) for c in trials])
    together = compare_to_baseline(trials[0] + trials[1], baseline)
    np.testing.assert_allclose(pooled.distances, together.distances, rtol=1e-12)
    assert pooled.distance_mean == pytest.approx(together.distance_mean, rel=1e-12)
    for k in together.feature_mean:
        assert pooled.feature_mean[k] == pytest.approx(together.feature_mean[k], rel=1e-12)
        assert pooled.feature_delta[k] == pytest.approx(together.feature_delta[k], rel=1e-12)
    assert pool_comparisons([together]) is together
