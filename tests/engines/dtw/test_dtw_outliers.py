"""Outlier cycles on real strides: a missed heel strike (two strides as one), a marker-swap spike and the
walk's real stopping stride are marked with the reason; the ordinary strides are not."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from dtw_real_strides import FS, foot_pitch_strides
from xcski.engines.technique import build_baseline, compare_to_baseline, cycle_outliers


def test_missed_event_and_spike_are_marked_with_why(external_dir: Path) -> None:
    cycles, _ = foot_pitch_strides(external_dir)
    b = build_baseline(cycles[0::2], FS, window_fraction=0.2, max_iter=5, held_out=False, registration=None)
    session = list(cycles[1::2])
    session[3] = np.concatenate((session[3], session[4]))  # the heel strike between them was missed
    spiky = session[7].copy()
    spiky[60:66] += 40.0  # 30 ms marker swap / sensor glitch in stance
    session[7] = spiky
    comp = compare_to_baseline(session, b)
    out = cycle_outliers([c.size for c in session], comp.distances, fs=FS)
    # 12 is real: the walk's last stride, where the subject slows down to stop (see test_dtw_baseline).
    assert np.flatnonzero(out.flagged).tolist() == [3, 7, 12]
    assert out.reasons[3].startswith("longer than the others") and " s against a median of " in out.reasons[3]
    assert "shape unlike the others" in out.reasons[7]
    assert "shape unlike the others" in out.reasons[12]
    assert all(r == "" for k, r in enumerate(out.reasons) if k not in (3, 7, 12))
    # The real strides alone: only the stopping stride is marked.
    clean = compare_to_baseline(cycles[1::2], b)
    marked = cycle_outliers([c.size for c in cycles[1::2]], clean.distances).flagged
    assert np.flatnonzero(marked).tolist() == [12]


def test_outlier_input_errors_and_small_sets() -> None:
    assert not cycle_outliers([100, 300, 100]).flagged.any()  # fewer than 4: not judged
    z = cycle_outliers([100, 100, 100, 100, 130]).length_z  # MAD = 0: mean-absolute-deviation fallback
    assert z[-1] == pytest.approx(30 / (1.253314 * 6.0))
    with pytest.raises(ValueError, match="positive"):
        cycle_outliers([100, 0, 100, 100])
    with pytest.raises(ValueError, match="3 distances for 4 cycles"):
        cycle_outliers([100, 100, 100, 100], [1.0, 2.0, 3.0])
