"""The baseline's null on real strides: unchanged held-out strides land at z ≈ 0 and are flagged as changed
no more often than the nominal level says (random splits of gaitmap's walk, foot pitch angle)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from dtw_real_strides import FS, foot_pitch_strides
from xcski.engines.technique import build_baseline, compare_to_baseline, session_test


def test_unchanged_strides_are_calibrated_over_random_splits(external_dir: Path) -> None:
    cycles, _ = foot_pitch_strides(external_dir)
    assert len(cycles) >= 24
    rng = np.random.default_rng(22)
    z, z_in_sample, flags, in_sample, held, new = [], [], [], [], [], []
    for _ in range(20):
        order = rng.permutation(len(cycles))
        ref = [cycles[i] for i in order[:12]]
        session = [cycles[i] for i in order[12:18]]
        b = build_baseline(ref, FS, window_fraction=0.2, max_iter=5)
        c = compare_to_baseline(session, b)
        assert c.distance_reference.startswith("held-out")
        z.append(c.distance_z)
        z_in_sample.append(session_test([b.member_distances], c.distances, alternative="greater").statistic)
        flags += [c.tests[k]["changed"] for k in c.tests]  # distance and the four features
        in_sample.append(b.member_distances.mean())
        held.append(b.held_out_distances.mean())
        new.append(c.distance_mean)
    # The in-sample member distances are biased low against new unchanged strides; the held-out are not.
    assert np.mean(in_sample) < 0.9 * np.mean(new)
    assert abs(np.mean(held) / np.mean(new) - 1.0) < 0.1
    assert abs(np.mean(z)) <= 0.2
    assert np.mean(z_in_sample) > 0.5  # what the in-sample spread would have said about unchanged strides
    # 20 splits × 5 tests at a nominal 5 %.
    assert len(flags) == 100 and np.mean(flags) <= 0.10
