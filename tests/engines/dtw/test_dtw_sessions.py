"""Repeated cycles nested in sessions: the session test's type-I error and power in a simulation built on
real strides, agreement of the variance components with statsmodels' MixedLM (REML), of the
repeated-measures ANOVA with statsmodels' AnovaRM, and the thesis's Table 4.1 reproduced with df = (2, 45).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import statsmodels.formula.api as smf
from dtw_real_strides import FS, foot_pitch_strides
from scipy import stats
from statsmodels.stats.anova import AnovaRM
from xcski.engines.technique import (
    cycle_features,
    one_way_anova,
    repeated_measures_anova,
    session_test,
    thesis_anova,
    variance_components,
)


def _peak_residuals(external_dir: Path) -> np.ndarray:
    cycles, _ = foot_pitch_strides(external_dir)
    peaks = cycle_features(cycles, FS)["peak"]
    return peaks - peaks.mean()


def _simulate(resid: np.ndarray, rng: np.random.Generator, *, sessions: int, cycles: int, sd_between: float,
              shift: float) -> tuple[list[np.ndarray], np.ndarray]:
    """Reference sessions and one new session: real stride-to-stride variation (drawn from the real peak
    residuals) plus a day-to-day level per session, and ``shift`` added to the new session."""
    ref = [rng.choice(resid, cycles) + rng.normal(0.0, sd_between) for _ in range(sessions)]
    new = rng.choice(resid, cycles) + rng.normal(0.0, sd_between) + shift
    return ref, new


def test_session_test_holds_its_level_where_pooled_cycles_do_not(external_dir: Path) -> None:
    resid = _peak_residuals(external_dir)
    sw = float(resid.std(ddof=1))
    rng = np.random.default_rng(4)
    reps = 2000
    for sessions, cycles in ((3, 20), (4, 10)):
        ours, pooled = np.empty(reps, bool), np.empty(reps, bool)
        for r in range(reps):
            ref, new = _simulate(resid, rng, sessions=sessions, cycles=cycles, sd_between=sw, shift=0.0)
            ours[r] = session_test(ref, new).p < 0.05
            pooled[r] = one_way_anova(*ref, new).p < 0.05  # pseudo-replication: cycles as if independent
        assert ours.mean() <= 0.06, (sessions, cycles, ours.mean())
        assert pooled.mean() > 0.5, (sessions, cycles, pooled.mean())


def test_session_test_power_follows_the_noncentral_t(external_dir: Path) -> None:
    # Balanced design with a clear day-to-day level: SE² ≈ (σ_b² + σ_w²/m)(1 + 1/G), so the power of the
    # two-sided t with G − 1 df is the noncentral-t tail with ncp = shift / SE.
    resid = _peak_residuals(external_dir)
    sw = float(resid.std(ddof=1))
    g, m, sb = 4, 10, sw
    tau = np.sqrt(sb ** 2 + sw ** 2 / m)
    rng = np.random.default_rng(5)
    for k in (2.0, 4.0):
        shift = k * tau
        p = np.array([session_test(*_simulate(resid, rng, sessions=g, cycles=m, sd_between=sb, shift=shift)).p
                      for _ in range(2000)])
        ncp = shift / (tau * np.sqrt(1 + 1 / g))
        crit = stats.t.ppf(0.975, g - 1)
        expected = stats.nct.sf(crit, g - 1, ncp) + stats.nct.cdf(-crit, g - 1, ncp)
        assert np.mean(p < 0.05) == pytest.approx(expected, abs=0.06), k
    # A single session of real strides against one reference session: the cycles are all there is.
    one = session_test([resid[:12]], resid[12:] + 3 * sw)
    assert one.n_reference_sessions == 1 and "Welch" in one.method and one.changed
    assert one.verdict().startswith("changed (p")


def test_variance_components_agree_with_statsmodels_mixedlm(external_dir: Path) -> None:
    resid = _peak_residuals(external_dir)
    rng = np.random.default_rng(6)
    ref, new = _simulate(resid, rng, sessions=6, cycles=8, sd_between=2.0 * float(resid.std()), shift=1.5)
    vc = variance_components(ref)
    frame = pd.DataFrame({"y": np.concatenate(ref), "session": np.repeat(np.arange(6), 8)})
    fit = smf.mixedlm("y ~ 1", frame, groups=frame["session"]).fit(reml=True)
    assert vc.sd_between > 0
    assert vc.sd_within ** 2 == pytest.approx(fit.scale, rel=1e-4)
    assert vc.sd_between ** 2 == pytest.approx(float(fit.cov_re.iloc[0, 0]), rel=1e-3)
    assert vc.mean == pytest.approx(float(fit.fe_params.iloc[0]), rel=1e-6, abs=1e-9)
    # The new session's fixed effect in the mixed model is the session test's delta (balanced design).
    both = pd.DataFrame({"y": np.concatenate([*ref, new]), "session": np.repeat(np.arange(7), 8),
                         "new": np.repeat([0.0] * 6 + [1.0], 8)})
    fit2 = smf.mixedlm("y ~ new", both, groups=both["session"]).fit(reml=True)
    assert session_test(ref, new).delta == pytest.approx(float(fit2.fe_params["new"]), rel=1e-6)


def test_repeated_measures_anova_agrees_with_statsmodels_and_finds_what_the_thesis_anova_misses(
        external_dir: Path) -> None:
    resid = _peak_residuals(external_dir)
    sw = float(resid.std(ddof=1))
    rng = np.random.default_rng(7)
    trials, conditions = 16, 3
    # Trial-to-trial level ≫ the cycle-position effect (cycle 3 slightly higher, e.g. fatigue).
    table = (rng.normal(0, 4 * sw, (trials, 1)) + rng.choice(resid, (trials, conditions)) * 0.3
             + np.array([0.0, 0.0, 0.6 * sw]))
    ours = repeated_measures_anova(table)
    frame = pd.DataFrame({"y": table.ravel(), "trial": np.repeat(np.arange(trials), conditions),
                          "cycle": np.tile(np.arange(conditions), trials)})
    ref = AnovaRM(frame, "y", "trial", within=["cycle"]).fit().anova_table
    assert ours.f == pytest.approx(float(ref["F Value"].iloc[0]), rel=1e-9)
    assert ours.p == pytest.approx(float(ref["Pr > F"].iloc[0]), rel=1e-6, abs=1e-12)
    assert (ours.df_condition, ours.df_error) == (2, 30)
    # Power over repetitions: the repeated-measures test sees the within-trial effect, the pooled one-way
    # ANOVA (the thesis's analysis) drowns it in the trial-to-trial spread.
    rm, ow = [], []
    for _ in range(300):
        t = (rng.normal(0, 4 * sw, (trials, 1)) + rng.choice(resid, (trials, conditions)) * 0.3
             + np.array([0.0, 0.0, 0.6 * sw]))
        rm.append(repeated_measures_anova(t).p < 0.05)
        ow.append(thesis_anova(*t.T).p < 0.05)
    assert np.mean(rm) > 0.8 and np.mean(ow) < 0.2


def test_thesis_table_4_1_reproduces_with_cycle_position_as_the_factor(external_dir: Path) -> None:
    # Table 4.1: F = 2.964 (left) and 1.743 (right) with p = 0.061787 and 0.186568.  Build 3 groups of 16
    # real peak values whose between-group spread gives exactly those F values: the p-values follow only
    # with df = (2, 45), i.e. 3 cycle positions × 16 trials.
    resid = _peak_residuals(external_dir)
    rng = np.random.default_rng(8)
    within = [rng.choice(resid, 16) for _ in range(3)]
    within = [w - w.mean() for w in within]
    ssw = sum(float((w ** 2).sum()) for w in within)
    direction = np.array([-1.0, 0.2, 0.8])
    for f_table, p_table in ((2.964, 0.061787), (1.743, 0.186568)):
        # SSB = 16 Σ (a·dᵢ − mean)²; choose a so that (SSB / 2) / (SSW / 45) = F.
        d = direction - direction.mean()
        a = np.sqrt(f_table * 2 * ssw / 45 / (16 * float((d ** 2).sum())))
        groups = [w + a * di for w, di in zip(within, d, strict=True)]
        res = thesis_anova(*groups)
        assert (res.df_between, res.df_within) == (2, 45)
        assert res.f == pytest.approx(f_table, rel=1e-9)
        # The table's F is rounded to 3 decimals: its p must lie within the p of F ± 0.0005 at df (2, 45).
        assert stats.f.sf(f_table + 5e-4, 2, 45) <= p_table <= stats.f.sf(f_table - 5e-4, 2, 45)
        assert res.p == pytest.approx(p_table, abs=5e-5)
        # Any other reading of the degrees of freedom misses the table (e.g. 2 sessions × 24, or 3 × 8).
        assert abs(stats.f.sf(f_table, 1, 46) - p_table) > 1e-3
        assert abs(stats.f.sf(f_table, 2, 21) - p_table) > 1e-3
        assert res.p > 0.05  # not "low enough to reject" at 0.05
        assert res.f == pytest.approx(stats.f_oneway(*groups).statistic, rel=1e-10)
