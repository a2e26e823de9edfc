"""Statistics of aligned sequences (thesis §4.4): mean ± SD per cycle (Fig. 4.4), one-way ANOVA of a
feature across groups (Table 4.1), Bland–Altman between systems, and the cross-system comparison of one
joint angle measured by two systems (§4.3–4.4: orient, correct offset, align, compare).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import stats as sst

from ..fitting import BlandAltman, bland_altman, pearson_r, rmse
from .core import dtw
from .preprocess import lowpass, offset_correction, resample

__all__ = [
    "Anova",
    "BlandAltman",
    "MeanSD",
    "SystemComparison",
    "anova_table",
    "bland_altman",
    "compare_systems",
    "group_mean_sd",
    "mean_sd",
    "one_way_anova",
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

