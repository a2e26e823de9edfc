"""Fourier-series fits and goodness-of-fit statistics shared by the engines.

The thesis (§2.4, following Fintelman et al. 2011) drives the skier models with measured signals
(pushing-leg binding force, leg Euler angles, knee angle) that must be "smooth, continuous and
differentiable up to the second degree"; a truncated Fourier series over one stroke gives exactly that,
with analytic first and second time derivatives.  Agreement between simulation and measurement is
reported as Pearson r, residual histograms and Bland–Altman bias with 95 % limits of agreement
(thesis §3.4, Bland & Altman 1986).

Pure numerics: arrays in, arrays or frozen dataclasses out.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "BlandAltman",
    "FourierSeries",
    "bland_altman",
    "fit_fourier_auto",
    "fourier_fit",
    "nested_fit_residuals",
    "pearson_r",
    "r_squared",
    "residual_histogram",
    "rmse",
]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class FourierSeries:
    """``y(t) = a0 + Σ_k a_k cos(k ω t) + b_k sin(k ω t)``, ``ω = 2π / period``, ``k = 1..n``.

    ``t`` is measured from the start of the fitted window (the caller subtracts the stroke start).
    """

    period: float
    a0: float
    a: FloatArray
    b: FloatArray

    def __post_init__(self) -> None:
        if not (np.isfinite(self.period) and self.period > 0.0):
            raise ValueError(f"FourierSeries: period must be a positive finite number, got {self.period!r}")
        a = np.asarray(self.a, dtype=float).reshape(-1)
        b = np.asarray(self.b, dtype=float).reshape(-1)
        if a.shape != b.shape:
            raise ValueError(f"FourierSeries: a and b must have the same length, got {a.size} and {b.size}")
        object.__setattr__(self, "a", a)
        object.__setattr__(self, "b", b)
        object.__setattr__(self, "a0", float(self.a0))
        object.__setattr__(self, "period", float(self.period))

    @property
    def n_harmonics(self) -> int:
        return int(self.a.size)

    @property
    def omega(self) -> float:
        return 2.0 * np.pi / self.period

    def _phases(self, t: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        tt = np.asarray(t, dtype=float)
        k = np.arange(1, self.n_harmonics + 1, dtype=float)
        kw = k * self.omega
        arg = np.multiply.outer(tt, kw)
        return kw, np.cos(arg), np.sin(arg)

    def __call__(self, t: ArrayLike) -> FloatArray | float:
        tt = np.asarray(t, dtype=float)
        _, c, s = self._phases(tt)
        out = self.a0 + c @ self.a + s @ self.b
        return float(out) if tt.ndim == 0 else out

    def derivative(self, t: ArrayLike, order: int = 1) -> FloatArray | float:
        """Analytic time derivative of order 1 or 2 (d/dt cos(kωt) = −kω sin(kωt), ...)."""
        if order not in (1, 2):
            raise ValueError(f"FourierSeries.derivative: order must be 1 or 2, got {order!r}")
        tt = np.asarray(t, dtype=float)
        kw, c, s = self._phases(tt)
        if order == 1:
            out = s @ (-kw * self.a) + c @ (kw * self.b)
        else:
            kw2 = kw * kw
            out = c @ (-kw2 * self.a) + s @ (-kw2 * self.b)
        return float(out) if tt.ndim == 0 else out


def _as_1d(name: str, x: ArrayLike) -> FloatArray:
    arr = np.asarray(x, dtype=float)
    if arr.ndim != 1:
        raise ValueError(f"{name} must be one-dimensional, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = int(np.flatnonzero(~np.isfinite(arr))[0])
        raise ValueError(f"{name} contains a non-finite value at index {bad}")
    return arr


def _pair(
    name_a: str, a: ArrayLike, name_b: str, b: ArrayLike, min_n: int = 1
) -> tuple[FloatArray, FloatArray]:
    x = _as_1d(name_a, a)
    y = _as_1d(name_b, b)
    if x.shape != y.shape:
        raise ValueError(f"{name_a} and {name_b} must have the same length, got {x.size} and {y.size}")
    if x.size < min_n:
        raise ValueError(f"need at least {min_n} samples, got {x.size}")
    return x, y


def fourier_fit(t: ArrayLike, y: ArrayLike, period: float, n_harmonics: int) -> FourierSeries:
    """Least-squares Fourier series with ``n_harmonics`` harmonics of the fundamental ``period``."""
    if not isinstance(n_harmonics, (int, np.integer)) or n_harmonics < 0:
        raise ValueError(f"fourier_fit: n_harmonics must be a non-negative integer, got {n_harmonics!r}")
    tt, yy = _pair("t", t, "y", y)
    n_coef = 2 * int(n_harmonics) + 1
    if tt.size < n_coef:
        raise ValueError(
            f"fourier_fit: {n_harmonics} harmonics need at least {n_coef} samples, got {tt.size}"
        )
    if not (np.isfinite(period) and period > 0.0):
        raise ValueError(f"fourier_fit: period must be a positive finite number, got {period!r}")
    w = 2.0 * np.pi / period
    k = np.arange(1, n_harmonics + 1, dtype=float)
    arg = np.multiply.outer(tt, k * w)
    design = np.hstack([np.ones((tt.size, 1)), np.cos(arg), np.sin(arg)])
    coef, *_ = np.linalg.lstsq(design, yy, rcond=None)
    n = int(n_harmonics)
    return FourierSeries(period=float(period), a0=float(coef[0]), a=coef[1 : n + 1], b=coef[n + 1 :])


def nested_fit_residuals(t: ArrayLike, y: ArrayLike, period: float, max_harmonics: int) -> FloatArray:
    """Residual sums of squares of the least-squares Fourier fits of ``y`` with 0, 1, …, max_harmonics
    harmonics (entry n: the residual of :func:`fourier_fit` with n harmonics), from one QR factorisation.

    With the design's columns ordered 1, cos ωt, sin ωt, cos 2ωt, sin 2ωt, …, the n-harmonic design is
    its first p = 2n + 1 columns, and with A = QR the n-harmonic fit's residual is y − Q₍ₚ₎ Q₍ₚ₎ᵀ y
    (Q₍ₚ₎: the first p columns of Q).  A harmonic count search ("fewest reaching an R² target") thus
    costs one factorisation instead of one least-squares solve per count.  The design must have full
    column rank (at least 2·max_harmonics + 1 distinct sample times within a period)."""
    tt, yy = _pair("t", t, "y", y)
    n = int(max_harmonics)
    if n < 0 or tt.size < 2 * n + 1:
        need = 2 * n + 1
        raise ValueError(f"nested_fit_residuals: {n} harmonics need {need} samples, got {tt.size}")
    arg = np.multiply.outer(tt, np.arange(1, n + 1) * (2.0 * np.pi / period))
    design = np.empty((tt.size, 2 * n + 1))
    design[:, 0] = 1.0
    design[:, 1::2] = np.cos(arg)
    design[:, 2::2] = np.sin(arg)
    q, _ = np.linalg.qr(design)
    # residual after each added column, kept for the odd column counts 1, 3, 5, … (n = 0, 1, 2, …)
    res = yy[:, None] - np.cumsum(q * (yy @ q), axis=1)[:, 0::2]
    return np.asarray(np.sum(res * res, axis=0), dtype=float)


def fit_fourier_auto(
    t: ArrayLike,
    y: ArrayLike,
    period: float,
    max_harmonics: int = 10,
    r2_target: float = 0.99,
) -> FourierSeries:
    """Fewest harmonics whose fit reaches ``r2_target`` (Fintelman's "choose by fit quality").

    Fewer harmonics are preferred because a harmonic k is amplified by (kω)² in the second
    derivative that drives the models' inverse dynamics.  If no count up to ``max_harmonics``
    (capped so the least-squares problem stays determined) reaches the target, the best one is
    returned.
    """
    if not isinstance(max_harmonics, (int, np.integer)) or max_harmonics < 0:
        raise ValueError(
            f"fit_fourier_auto: max_harmonics must be a non-negative integer, got {max_harmonics!r}"
        )
    if not (0.0 < r2_target <= 1.0):
        raise ValueError(f"fit_fourier_auto: r2_target must lie in (0, 1], got {r2_target!r}")
    tt, yy = _pair("t", t, "y", y)
    cap = min(int(max_harmonics), (tt.size - 1) // 2)
    best: FourierSeries | None = None
    best_r2 = -np.inf
    for n in range(cap + 1):
        fit = fourier_fit(tt, yy, period, n)
        r2 = r_squared(yy, fit(tt)) if np.ptp(yy) > 0 else 1.0
        if r2 > best_r2:
            best, best_r2 = fit, r2
        if r2 >= r2_target:
            return fit
    assert best is not None
    return best


def pearson_r(a: ArrayLike, b: ArrayLike) -> float:
    """Pearson product-moment correlation coefficient."""
    x, y = _pair("a", a, "b", b, min_n=2)
    dx = x - x.mean()
    dy = y - y.mean()
    sx = float(np.sqrt(dx @ dx))
    sy = float(np.sqrt(dy @ dy))
    if sx == 0.0 or sy == 0.0:
        raise ValueError("pearson_r: an input is constant, the correlation is undefined")
    return float(np.clip((dx @ dy) / (sx * sy), -1.0, 1.0))


def r_squared(y: ArrayLike, y_fit: ArrayLike) -> float:
    """Coefficient of determination ``1 − SS_res / SS_tot``."""
    yy, ff = _pair("y", y, "y_fit", y_fit, min_n=2)
    ss_tot = float(np.sum((yy - yy.mean()) ** 2))
    if ss_tot == 0.0:
        raise ValueError("r_squared: y is constant, R² is undefined")
    return 1.0 - float(np.sum((yy - ff) ** 2)) / ss_tot


def rmse(a: ArrayLike, b: ArrayLike) -> float:
    """Root-mean-square difference."""
    x, y = _pair("a", a, "b", b)
    return float(np.sqrt(np.mean((x - y) ** 2)))


@dataclass(frozen=True)
class BlandAltman:
    """Bland–Altman agreement: ``diff = a − b``, ``mean = (a + b)/2``, limits ``bias ± 1.96 sd``."""

    bias: float
    sd: float
    lower: float
    upper: float
    mean: FloatArray
    diff: FloatArray
    n: int

    def as_dict(self) -> dict[str, float | int]:
        """JSON-friendly scalars (the per-sample arrays are left out)."""
        return {"bias": self.bias, "sd": self.sd, "lower": self.lower, "upper": self.upper, "n": self.n}


def bland_altman(a: ArrayLike, b: ArrayLike) -> BlandAltman:
    """Bias and 95 % limits of agreement of method ``a`` against method ``b`` (sd with ddof = 1)."""
    x, y = _pair("a", a, "b", b, min_n=2)
    diff = x - y
    mean = 0.5 * (x + y)
    bias = float(diff.mean())
    sd = float(diff.std(ddof=1))
    return BlandAltman(
        bias=bias, sd=sd, lower=bias - 1.96 * sd, upper=bias + 1.96 * sd, mean=mean, diff=diff, n=int(x.size)
    )


def residual_histogram(residuals: ArrayLike, bins: int | ArrayLike = 20) -> tuple[FloatArray, FloatArray]:
    """Histogram of residuals: ``(counts, edges)`` with ``len(edges) == len(counts) + 1``."""
    r = _as_1d("residuals", residuals)
    if r.size == 0:
        raise ValueError("residual_histogram: residuals are empty")
    if isinstance(bins, (int, np.integer)) and bins < 1:
        raise ValueError(f"residual_histogram: bins must be at least 1, got {bins!r}")
    counts, edges = np.histogram(r, bins=bins)
    return counts.astype(float), edges.astype(float)
