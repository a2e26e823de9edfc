"""Statistics (§4.4): mean ± SD, one-way ANOVA against scipy, Bland–Altman, cross-system comparison."""

from __future__ import annotations

from pathlib import Path

import ezc3d
import numpy as np
import pytest
from scipy import stats
from xcski.engines.technique import anova_table, compare_systems, group_mean_sd, mean_sd, one_way_anova


def test_mean_sd() -> None:
    m = mean_sd([60.0, 62.0, 64.0])
    assert (m.mean, m.sd, m.n) == (62.0, 2.0, 3)
    g = group_mean_sd({"left": [1.0, 3.0], "right": [2.0]})
    assert g["left"].sd == pytest.approx(np.sqrt(2.0)) and np.isnan(g["right"].sd)
    with pytest.raises(ValueError, match="non-finite"):
        mean_sd([1.0, np.nan])


def test_anova_matches_scipy_f_oneway() -> None:
    rng = np.random.default_rng(0)
    for _ in range(10):
        k = int(rng.integers(2, 6))
        groups = [rng.normal(60 + rng.normal(), 2.0, int(rng.integers(2, 12))) for _ in range(k)]
        ours = one_way_anova(*groups)
        ref = stats.f_oneway(*groups)
        assert ours.f == pytest.approx(ref.statistic, rel=1e-10)
        assert ours.p == pytest.approx(ref.pvalue, rel=1e-9, abs=1e-300)
        assert ours.df_between == k - 1 and ours.df_within == sum(g.size for g in groups) - k
    t = anova_table({"left knee": [[1.0, 2.0, 3.0], [2.0, 3.0, 4.0]]})
    assert t["left knee"].f == pytest.approx(stats.f_oneway([1, 2, 3], [2, 3, 4]).statistic)
    with pytest.raises(ValueError, match="at least 2 groups"):
        one_way_anova([1.0, 2.0])
    with pytest.raises(ValueError, match="degrees of freedom"):
        one_way_anova([1.0], [2.0])


def test_cross_system_on_a_real_knee_angle(external_dir: Path) -> None:
    # System A: Plug-in-Gait-like knee flexion from a real Vicon c3d (100 Hz).  System B: the same angle
    # as a second system would see it — sampled at 120 Hz, timing nonlinearly distorted, +5° offset.
    c = ezc3d.c3d(str(external_dir / "kineticstoolkit" / "walk.c3d"))
    labels = c["parameters"]["POINT"]["LABELS"]["value"]
    a = c["data"]["points"][0, labels.index("RKneeAngles"), :]
    fs_a, fs_b = 100.0, 120.0
    duration = (a.size - 1) / fs_a
    tb = np.arange(int(duration * fs_b) + 1) / fs_b
    warp = tb + 0.04 * np.sin(np.pi * tb / duration)  # up to 40 ms of lag mid-trial, none at the ends
    b = np.interp(warp, np.arange(a.size) / fs_a, a) + 5.0
    res = compare_systems(a, b, fs_a=fs_a, fs_b=fs_b, fs=fs_a, anatomical=0.0, standing_s=0.01)
    # a starts closer to 0° (extended knee in Plug-in Gait), so it is the reference; b moves by -5°.
    assert res.reference == "a"
    assert res.offset_b == pytest.approx(-5.0, abs=1e-9)
    ba = res.bland_altman
    # After offset correction and alignment only interpolation error is left (≪ 1°).
    assert abs(ba.bias) < 0.2 and ba.sd < 1.0
    assert res.pearson_r > 0.995
    # Without alignment the 40 ms lag alone leaves several degrees of disagreement on this signal.
    b_plain = np.interp(np.arange(a.size) / fs_a, tb, b) - 5.0
    assert np.sqrt(np.mean((a - b_plain) ** 2)) > 3 * res.rmse
    d = res.to_dict()
    assert d["reference"] == "a" and len(d["b_on_a"]) == a.size
