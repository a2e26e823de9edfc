"""Statistics of aligned sequences (thesis §4.4): mean ± SD per cycle (Fig. 4.4), one-way ANOVA of a
feature across groups (Table 4.1, kept as :func:`thesis_anova`), Bland–Altman between systems, and the
cross-system comparison of one joint angle measured by two systems (§4.3–4.4: orient, correct offset, align,
compare).  For repeated cycles: :func:`repeated_measures_anova` (a factor within a trial) and
:func:`session_test` (did a session differ from the reference sessions, cycles nested in sessions).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import stats as sst

from ..dtw import dtw
from ..fitting import BlandAltman, bland_altman, pearson_r, rmse
from .preprocess import lowpass, offset_correction, resample

__all__ = [
    "Anova",
    "BlandAltman",
    "MeanSD",
    "RepeatedMeasuresAnova",
    "SessionTest",
    "SystemComparison",
    "VarianceComponents",
    "anova_table",
    "bland_altman",
    "compare_systems",
    "group_mean_sd",
    "mean_sd",
    "one_way_anova",
    "repeated_measures_anova",
    "session_test",
    "thesis_anova",
    "variance_components",
]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class MeanSD:
    mean: float
    sd: float  # sample SD (ddof = 1); NaN for a single value
    n: int


def _values(name: str, v: ArrayLike) -> FloatArray:
    a = np.asarray(v, dtype=np.float64).reshape(-1)
    if a.size == 0:
        raise ValueError(f"{name}: no values")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: non-finite value at position {int(np.argmax(~np.isfinite(a)))}")
    return a


def mean_sd(values: ArrayLike) -> MeanSD:
    """Mean ± sample SD of a feature over cycles (e.g. maximum knee flexion per gait cycle, Fig. 4.4)."""
    a = _values("values", values)
    return MeanSD(float(a.mean()), float(a.std(ddof=1)) if a.size > 1 else math.nan, int(a.size))


def group_mean_sd(groups: Mapping[str, ArrayLike]) -> dict[str, MeanSD]:
    """:func:`mean_sd` per named group (left/right, Vicon/Xsens, cycle 1/2/3 …)."""
    return {str(k): mean_sd(v) for k, v in groups.items()}


@dataclass(frozen=True)
class Anova:
    """One-way ANOVA: ``f = MS_between / MS_within`` with ``df_between = k − 1``, ``df_within = N − k``;
    ``p = P(F > f)``."""

    f: float
    df_between: int
    df_within: int
    p: float
    ss_between: float
    ss_within: float

    def to_dict(self) -> dict[str, Any]:
        return {"f": self.f, "df_between": self.df_between, "df_within": self.df_within, "p": self.p,
                "ss_between": self.ss_between, "ss_within": self.ss_within}


def one_way_anova(*groups: ArrayLike) -> Anova:
    """One-way analysis of variance across ``k ≥ 2`` groups (Table 4.1 of the thesis)."""
    gs = [_values(f"groups[{k}]", g) for k, g in enumerate(groups)]
    k = len(gs)
    if k < 2:
        raise ValueError(f"one_way_anova: need at least 2 groups, got {k}")
    n = sum(g.size for g in gs)
    if n <= k:
        raise ValueError(f"one_way_anova: {n} values in {k} groups leave no within-group degrees of freedom")
    grand = float(np.concatenate(gs).mean())
    ssb = float(sum(g.size * (g.mean() - grand) ** 2 for g in gs))
    ssw = float(sum(((g - g.mean()) ** 2).sum() for g in gs))
    dfb, dfw = k - 1, n - k
    # Identical values within every group: F is infinite (or undefined if all groups are equal too).
    f = (math.inf if ssb > 0 else math.nan) if ssw == 0.0 else (ssb / dfb) / (ssw / dfw)
    p = float(sst.f.sf(f, dfb, dfw)) if math.isfinite(f) else (0.0 if f == math.inf else math.nan)
    return Anova(f=float(f), df_between=dfb, df_within=dfw, p=p, ss_between=ssb, ss_within=ssw)


@dataclass(frozen=True)
class SystemComparison:
    """Same signal from two systems after resampling, offset correction and DTW alignment.

    ``a`` and ``b`` are the corrected signals at ``fs``; ``b_on_a`` is ``b`` warped onto ``a``'s time axis
    (mean of the ``b`` samples aligned to each ``a`` sample); agreement statistics compare ``a`` with
    ``b_on_a`` sample by sample (Bland–Altman difference = a − b).
    """

    fs: float
    a: FloatArray
    b: FloatArray
    b_on_a: FloatArray
    path: NDArray[np.int64]
    distance: float
    normalized_distance: float
    reference: str | None
    offset_a: float
    offset_b: float
    bland_altman: BlandAltman
    pearson_r: float
    rmse: float

    def to_dict(self) -> dict[str, Any]:
        ba = self.bland_altman
        return {
            "fs": self.fs, "distance": self.distance, "normalized_distance": self.normalized_distance,
            "reference": self.reference, "offset_a": self.offset_a, "offset_b": self.offset_b,
            "bias": ba.bias, "sd": ba.sd, "lower": ba.lower, "upper": ba.upper, "n": ba.n,
            "pearson_r": self.pearson_r, "rmse": self.rmse,
            "a": self.a.tolist(), "b": self.b.tolist(), "b_on_a": self.b_on_a.tolist(),
        }


def compare_systems(
    a: ArrayLike,
    b: ArrayLike,
    *,
    fs_a: float,
    fs_b: float,
    fs: float | None = None,
    offset: Literal["anatomical", "mean", "none"] = "anatomical",
    anatomical: float | None = None,
    standing_s: float = 1.0,
    cutoff: float | None = None,
    metric: str = "manhattan",
    window_fraction: float | None = None,
) -> SystemComparison:
    """The §4.3–4.4 pipeline for one joint angle from two systems (e.g. Vicon c3d and Xsens MVNX),
    both already mapped to the same axis and sign (:func:`~.preprocess.map_axes`):

    1. resample both to ``fs`` (default: the higher of the two rates);
    2. optional zero-phase low-pass at ``cutoff`` Hz;
    3. offset correction (``anatomical``: towards the system standing closest to ``anatomical``;
       ``mean``: mean removal; ``none``);
    4. DTW alignment of ``b`` to ``a`` (Manhattan by default, §4.6);
    5. Bland–Altman, Pearson r and RMSE of ``a`` against the warped ``b``.
    """
    fs_out = float(fs) if fs is not None else float(max(fs_a, fs_b))
    xa = resample(np.asarray(a, dtype=np.float64), fs_a, fs_out)
    xb = resample(np.asarray(b, dtype=np.float64), fs_b, fs_out)
    if xa.ndim != 1 or xb.ndim != 1:
        raise ValueError("compare_systems: a and b must be 1-D signals (one joint angle)")
    if cutoff is not None:
        xa = lowpass(xa, fs_out, cutoff)
        xb = lowpass(xb, fs_out, cutoff)
    if offset == "none":
        ref, oa, ob = None, 0.0, 0.0
    else:
        oc = offset_correction(xa, xb, fs_a=fs_out, fs_b=fs_out, method=offset, anatomical=anatomical,
                               standing_s=standing_s)
        xa, xb, ref, oa, ob = oc.a, oc.b, oc.reference, oc.offset_a, oc.offset_b
    w = None
    if window_fraction is not None:
        w = max(abs(xa.size - xb.size), int(math.ceil(window_fraction * max(xa.size, xb.size))))
    res = dtw(xa, xb, metric=metric, window=w)
    path = res.path
    assert path is not None
    s = np.bincount(path[:, 0], weights=xb[path[:, 1]], minlength=xa.size)
    b_on_a = s / np.bincount(path[:, 0], minlength=xa.size)
    ba = bland_altman(xa, b_on_a)
    r = pearson_r(xa, b_on_a) if np.ptp(xa) > 0 and np.ptp(b_on_a) > 0 else math.nan
    return SystemComparison(
        fs=fs_out, a=xa, b=xb, b_on_a=b_on_a, path=path, distance=res.distance,
        normalized_distance=res.normalized_distance, reference=ref, offset_a=oa, offset_b=ob,
        bland_altman=ba, pearson_r=float(r), rmse=rmse(xa, b_on_a),
    )


def anova_table(features: Mapping[str, Sequence[ArrayLike]]) -> dict[str, Anova]:
    """Table 4.1 layout: for each variable name, the ANOVA across its groups."""
    return {name: one_way_anova(*groups) for name, groups in features.items()}



# --- Repeated cycles: tests that respect cycles nested in sessions ------------------------------------------
#
# A session's cycles are repeated measures of one technique on one day: they share that day's snow, fatigue
# and sensor placement, so they are not independent draws.  Testing "did this session differ?" on pooled
# cycles (one_way_anova of cycles, a t-test of cycles) treats n cycles as n independent sessions and rejects
# far too often (pseudo-replication; Hurlbert 1984, *Ecol. Monogr.* 54:187).  The model behind the tests
# below is the random-intercept model of cycles nested in sessions
#
#     x_gi = μ + b_g + e_gi,   b_g ~ N(0, σ_b²) (session),   e_gi ~ N(0, σ_w²) (cycle within session),
#
# for which a session mean has variance σ_b² + σ_w²/n_g.  For a balanced design the restricted-maximum-
# likelihood (REML) fit of this linear mixed model and the nested ANOVA give the same variance components
# (σ_w² = MS_within, σ_b² = (MS_between − MS_within)/n when that is ≥ 0; Searle, Casella & McCulloch 1992,
# *Variance Components*, §4.7), and the mixed model's test of a between-session contrast reduces to a
# t-test on session means with G − 1 degrees of freedom.  That exact small-sample form is what is used
# here (the large-sample Wald z of a mixed model is anti-conservative with the 2–6 sessions a coach has).


@dataclass(frozen=True)
class VarianceComponents:
    """Random-intercept model of cycles nested in sessions (see above), ANOVA estimators."""

    mean: float  # grand mean (mean of the session means)
    sd_within: float  # σ̂_w: cycle-to-cycle SD inside a session
    sd_between: float  # σ̂_b: session-to-session SD of the true session level (0 when not detectable)
    n_sessions: int
    n_cycles: int
    session_means: FloatArray


def variance_components(sessions: Sequence[ArrayLike]) -> VarianceComponents:
    """ANOVA (method-of-moments) estimates of σ_w and σ_b from the cycles of each session.

    σ̂_w² = Σ_g Σ_i (x_gi − x̄_g)² / (N − G);  σ̂_b² = max(0, s²(x̄_g) − σ̂_w² / ñ) with ñ the harmonic mean
    of the session sizes.  Balanced data: equal to the REML estimates of the mixed model whenever σ̂_b² > 0.
    """
    gs = [_values(f"sessions[{k}]", s) for k, s in enumerate(sessions)]
    if not gs:
        raise ValueError("variance_components: no sessions given")
    means = np.array([g.mean() for g in gs])
    n = sum(g.size for g in gs)
    ssw = float(sum(((g - g.mean()) ** 2).sum() for g in gs))
    sw2 = ssw / (n - len(gs)) if n > len(gs) else 0.0
    sb2 = 0.0
    if len(gs) > 1:
        n_h = len(gs) / float(sum(1.0 / g.size for g in gs))
        sb2 = max(0.0, float(means.var(ddof=1)) - sw2 / n_h)
    return VarianceComponents(mean=float(means.mean()), sd_within=math.sqrt(sw2), sd_between=math.sqrt(sb2),
                              n_sessions=len(gs), n_cycles=n, session_means=means)


Alternative = Literal["two-sided", "greater", "less"]


@dataclass(frozen=True)
class SessionTest:
    """Did one session differ from the reference sessions?  ``changed`` is ``p < alpha``.

    ``delta`` = session mean − reference mean (signal units); ``effect_size`` = delta / SD of a single
    reference cycle (Glass's Δ, with the SD across sessions when there are several); ``statistic`` = delta /
    ``se`` (Student t with ``df`` degrees of freedom; see :func:`session_test` for the formulas).
    """

    delta: float
    effect_size: float
    statistic: float
    se: float
    df: float
    p: float
    alpha: float
    alternative: str
    method: str
    n_cycles: int
    n_reference_cycles: int
    n_reference_sessions: int
    sd_within: float
    sd_between: float

    @property
    def changed(self) -> bool:
        return bool(np.isfinite(self.p) and self.p < self.alpha)

    def verdict(self) -> str:
        """In words, e.g. ``"changed (p = 0.003)"`` or ``"not changed (p = 0.41)"``."""
        if not np.isfinite(self.p):
            return "not testable (too few cycles)"
        p = "p < 0.001" if self.p < 0.001 else f"p = {self.p:.2g}" if self.p < 0.01 else f"p = {self.p:.2f}"
        return f"{'changed' if self.changed else 'not changed'} ({p})"

    def to_dict(self) -> dict[str, Any]:
        return {"delta": self.delta, "effect_size": self.effect_size, "statistic": self.statistic,
                "se": self.se, "df": self.df, "p": self.p, "alpha": self.alpha,
                "alternative": self.alternative, "method": self.method, "n_cycles": self.n_cycles,
                "n_reference_cycles": self.n_reference_cycles,
                "n_reference_sessions": self.n_reference_sessions, "sd_within": self.sd_within,
                "sd_between": self.sd_between, "changed": self.changed, "verdict": self.verdict()}


def _t_p(t: float, df: float, alternative: str) -> float:
    if not (np.isfinite(t) and np.isfinite(df) and df > 0):
        return math.nan
    if alternative == "greater":
        return float(sst.t.sf(t, df))
    if alternative == "less":
        return float(sst.t.cdf(t, df))
    return float(2.0 * sst.t.sf(abs(t), df))


def session_test(reference_sessions: Sequence[ArrayLike], session: ArrayLike, *,
                 alternative: Alternative = "two-sided", alpha: float = 0.05) -> SessionTest:
    """Test one session's cycles against the cycles of the reference sessions (e.g. a baseline built from
    G recordings on different days).  Cycles are nested in sessions (see the section comment above).

    ``G ≥ 2`` reference sessions — the session mean ȳ (m cycles) against the reference session means:

        δ = ȳ − mean_g(x̄_g),   SE² = σ̂_b² + σ̂_w²/m + s²(x̄_g)/G,   t = δ / SE,   df = G − 1,

    (for m = n_g and σ̂_b² > 0 this is s(x̄_g)·√(1 + 1/G): the new session mean is one more draw from the
    distribution of session means).  ``G = 1`` — day-to-day variation cannot be estimated from one day, so
    only the cycles can be compared: Welch's t, SE² = s_x²/n + s_y²/m with Welch–Satterthwaite df (for a
    single cycle, m = 1: SE = s_x·√(1 + 1/n), df = n − 1).  ``method`` says which was used.
    """
    if alternative not in ("two-sided", "greater", "less"):
        raise ValueError(f"session_test: alternative must be two-sided, greater or less, got {alternative!r}")
    if not 0 < alpha < 1:
        raise ValueError(f"session_test: alpha must be in (0, 1), got {alpha}")
    y = _values("session", session)
    vc = variance_components(reference_sessions)
    g, m = vc.n_sessions, y.size
    delta = float(y.mean()) - vc.mean
    if g >= 2:
        se = math.sqrt(vc.sd_between ** 2 + vc.sd_within ** 2 / m + float(vc.session_means.var(ddof=1)) / g)
        df: float = g - 1.0
        sd_cycle = math.hypot(vc.sd_between, vc.sd_within)
        method = f"session means ({g} reference sessions, t with {g - 1} df)"
    else:
        x = _values("reference_sessions[0]", reference_sessions[0])
        n = x.size
        sx2 = float(x.var(ddof=1)) if n > 1 else math.nan
        sd_cycle = math.sqrt(sx2)
        if m > 1:
            sy2 = float(y.var(ddof=1))
            a, b = sx2 / n, sy2 / m
            se = math.sqrt(a + b)
            df = (a + b) ** 2 / (a ** 2 / (n - 1) + b ** 2 / (m - 1)) if (a + b) > 0 and n > 1 else math.nan
            method = "cycles of one reference session (Welch t; day-to-day variation not yet known)"
        else:
            se = math.sqrt(sx2 * (1.0 + 1.0 / n))
            df = n - 1.0
            method = "one cycle against the reference cycles (prediction t; day-to-day variation unknown)"
    t = delta / se if se > 0 else (math.copysign(math.inf, delta) if delta != 0 else math.nan)
    p = _t_p(t, df, alternative) if np.isfinite(t) else (0.0 if np.isinf(t) else math.nan)
    es = delta / sd_cycle if sd_cycle > 0 else math.nan
    return SessionTest(delta=delta, effect_size=float(es), statistic=float(t), se=float(se), df=float(df),
                       p=float(p), alpha=alpha, alternative=alternative, method=method, n_cycles=m,
                       n_reference_cycles=vc.n_cycles, n_reference_sessions=g, sd_within=vc.sd_within,
                       sd_between=vc.sd_between)


@dataclass(frozen=True)
class RepeatedMeasuresAnova:
    """One-way repeated-measures ANOVA: ``f = MS_condition / MS_error`` with ``df = (k − 1, (k − 1)(s − 1))``
    for s subjects (here: trials) measured under k conditions (here: cycle 1, 2, 3 of each trial)."""

    f: float
    df_condition: int
    df_error: int
    p: float

    def to_dict(self) -> dict[str, Any]:
        return {"f": self.f, "df_condition": self.df_condition, "df_error": self.df_error, "p": self.p}


def repeated_measures_anova(values: ArrayLike) -> RepeatedMeasuresAnova:
    """``values[s, c]``: the feature of trial ``s`` under condition ``c`` (e.g. maximum knee flexion of the
    c-th gait cycle of trial s).  The trial-to-trial level is removed before the condition is tested, which
    is what a within-trial factor needs (Winer, Brown & Michels 1991, *Statistical Principles in
    Experimental Design*, ch. 4): SS_total = SS_subject + SS_condition + SS_error."""
    a = np.asarray(values, dtype=np.float64)
    if a.ndim != 2 or a.shape[0] < 2 or a.shape[1] < 2:
        raise ValueError(f"repeated_measures_anova: need a trials × conditions table (≥ 2 × 2), got {a.shape}"
                         )
    if not np.all(np.isfinite(a)):
        r, c = np.argwhere(~np.isfinite(a))[0]
        raise ValueError(f"repeated_measures_anova: non-finite value at trial {int(r)}, condition {int(c)}")
    s, k = a.shape
    grand = a.mean()
    ss_cond = s * float(((a.mean(axis=0) - grand) ** 2).sum())
    ss_subj = k * float(((a.mean(axis=1) - grand) ** 2).sum())
    ss_err = float(((a - grand) ** 2).sum()) - ss_cond - ss_subj
    dfc, dfe = k - 1, (k - 1) * (s - 1)
    f = (ss_cond / dfc) / (ss_err / dfe) if ss_err > 0 else (math.inf if ss_cond > 0 else math.nan)
    p = float(sst.f.sf(f, dfc, dfe)) if math.isfinite(f) else (0.0 if f == math.inf else math.nan)
    return RepeatedMeasuresAnova(f=float(f), df_condition=dfc, df_error=dfe, p=p)


def thesis_anova(*cycle_groups: ArrayLike) -> Anova:
    """The thesis's Table 4.1 analysis, kept reproducible under its own name: a one-way ANOVA across the
    groups "cycle 1, cycle 2, cycle 3" with every cycle of every trial as an independent value (the table's
    p-values reproduce with df = (2, 45), i.e. 16 trials × 3 cycles).

    What it tests: whether the mean over trials differs between cycle positions, *ignoring* that the three
    cycles of a trial belong together.  The trial-to-trial spread stays in the error term, so a real
    within-trial effect is nearly never found (use :func:`repeated_measures_anova`), and it is not a test
    of a change between sessions either (use :func:`session_test`).  At α = 0.05, p = 0.062 and 0.187 do
    not reject the null hypothesis (the thesis text reads them the other way).
    """
    return one_way_anova(*cycle_groups)
