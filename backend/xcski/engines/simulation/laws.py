"""Time laws: ``f(τ) = c0 + c1·τ + c2·τ² + c3·τ³ + Σ_k a_k cos(kωτ) + b_k sin(kωτ)``.

One form covers the thesis's linear laws (eqs. 2.13, 2.15, 2.16, 2.20: c0 + slope·τ), constants
(eqs. 2.3–2.5, 2.19) and Fourier-fitted measured signals (eqs. 3.3–3.6): a cubic Hermite trend that
matches the stroke's end values and end slopes, plus a Fourier series of the remainder.  The remainder then
vanishes with its slope at both ends, so its periodic extension is C¹ and the fitted series does not ring
at the stroke ends in the second derivative that drives the inverse dynamics (notes §5).
τ is the time since the stroke started.  Rows are stored in a fixed-width float array so the
compiled right-hand side can evaluate them with analytic first and second derivatives.
"""

from __future__ import annotations

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray

from xcski.engines.fitting import FourierSeries, fourier_fit, nested_fit_residuals

FloatArray = NDArray[np.float64]
N_HARMONICS_MAX = 12
LAW_WIDTH = 5 + 2 * N_HARMONICS_MAX  # c0, c1, ω, a(N), b(N), c2, c3
C2 = 3 + 2 * N_HARMONICS_MAX
C3 = C2 + 1


def law_constant(value: float) -> FloatArray:
    row = np.zeros(LAW_WIDTH)
    row[0] = value
    return row


def law_linear(start: float, end: float, duration: float) -> FloatArray:
    """Linear law from ``start`` to ``end`` over ``duration`` (eqs. 2.13, 2.15, 2.16, 2.20)."""
    if not duration > 0:
        raise ValueError(f"law duration must be positive, got {duration!r}")
    row = np.zeros(LAW_WIDTH)
    row[0] = start
    row[1] = (end - start) / duration
    return row


def law_from_fourier(series: FourierSeries, c1: float = 0.0) -> FloatArray:
    n = series.n_harmonics
    if n > N_HARMONICS_MAX:
        raise ValueError(f"at most {N_HARMONICS_MAX} harmonics are supported, got {n}")
    row = np.zeros(LAW_WIDTH)
    row[0] = series.a0
    row[1] = c1
    row[2] = series.omega
    row[3 : 3 + n] = series.a
    row[3 + N_HARMONICS_MAX : 3 + N_HARMONICS_MAX + n] = series.b
    return row


def law_fit(
    tau: ArrayLike,
    y: ArrayLike,
    duration: float,
    max_harmonics: int = 6,
    r2_target: float = 0.999,
    n_harmonics: int | None = None,
) -> tuple[FloatArray, int]:
    """Fit a cubic-trend + Fourier law to one stroke of samples; returns (law row, harmonics used).

    The Fourier series (fundamental = stroke duration, Fintelman's approach) is fitted to the remainder
    after the Hermite trend; the harmonic count is the fewest reaching ``r2_target`` (R² of the whole
    signal) unless ``n_harmonics`` fixes it.
    """
    tt = np.asarray(tau, dtype=float)
    yy = np.asarray(y, dtype=float)
    if tt.ndim != 1 or tt.shape != yy.shape or tt.size < 5:
        raise ValueError(
            f"law_fit: need matching 1-D tau and y with ≥ 5 samples, got {tt.shape} and {yy.shape}"
        )
    T = float(duration)
    k = max(3, tt.size // 20)
    # end values and slopes from local least-squares lines over 5 % of the stroke at each end
    s0, y0 = np.polyfit(tt[:k], yy[:k], 1)
    s1, i1 = np.polyfit(tt[-k:], yy[-k:], 1)
    y1 = s1 * T + i1
    # Hermite cubic through (0, y0, s0) and (T, y1, s1)
    c2 = (3 * (y1 - y0) / T - 2 * s0 - s1) / T
    c3 = (s0 + s1 - 2 * (y1 - y0) / T) / T**2
    trend = y0 + s0 * tt + c2 * tt**2 + c3 * tt**3
    rem = yy - trend
    cap = min(max_harmonics, N_HARMONICS_MAX)
    if n_harmonics is not None:
        series = fourier_fit(tt, rem, duration, min(n_harmonics, N_HARMONICS_MAX))
    elif np.ptp(yy) == 0 or np.ptp(rem) == 0:
        series = fourier_fit(tt, rem, duration, 0)
    else:
        # fewest harmonics whose trend + series reaches the R² target on the signal itself: the signal's
        # residual is the remainder's, so R² of every count comes from one QR of the remainder's fits
        cap = min(cap, (tt.size - 1) // 2)
        r2 = 1.0 - nested_fit_residuals(tt, rem, duration, cap) / float(np.sum((yy - yy.mean()) ** 2))
        reached = np.flatnonzero(r2 >= r2_target)
        series = fourier_fit(tt, rem, duration, int(reached[0]) if reached.size else cap)
    row = law_from_fourier(series, c1=s0)
    row[0] += y0
    row[C2] = c2
    row[C3] = c3
    return row, series.n_harmonics


def scale_law(row: FloatArray, factor: float) -> FloatArray:
    """The law ``factor · f(τ)`` (every coefficient scales, the frequency does not)."""
    out = np.asarray(row, dtype=float) * factor
    out[2] = row[2]
    return out


@nb.njit(cache=True)
def eval_law(row: FloatArray, tau: float) -> tuple[float, float, float]:
    """Value, first and second derivative of one law at τ."""
    c2 = row[C2]
    c3 = row[C3]
    v = row[0] + row[1] * tau + c2 * tau * tau + c3 * tau * tau * tau
    dv = row[1] + 2.0 * c2 * tau + 3.0 * c3 * tau * tau
    ddv = 2.0 * c2 + 6.0 * c3 * tau
    w = row[2]
    if w != 0.0:
        for k in range(N_HARMONICS_MAX):
            a = row[3 + k]
            b = row[3 + N_HARMONICS_MAX + k]
            if a == 0.0 and b == 0.0:
                continue
            kw = (k + 1) * w
            c = np.cos(kw * tau)
            s = np.sin(kw * tau)
            v += a * c + b * s
            dv += kw * (-a * s + b * c)
            ddv += -kw * kw * (a * c + b * s)
    return v, dv, ddv


@nb.njit(cache=True)
def law_values(rows: FloatArray, tau: FloatArray) -> FloatArray:
    """Values only of several law rows (m × LAW_WIDTH) at times τ (n) → (n × m), by :func:`eval_law`
    (the integrator's own evaluation; a harmonic with no amplitude costs nothing)."""
    out = np.empty((tau.size, rows.shape[0]))
    for k in range(tau.size):
        for j in range(rows.shape[0]):
            out[k, j] = eval_law(rows[j], tau[k])[0]
    return out


def eval_laws(rows: ArrayLike, tau: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Vectorised evaluation of several law rows (m × LAW_WIDTH) at times τ (n) → three (n × m) arrays."""
    r = np.atleast_2d(np.asarray(rows, dtype=float))
    tt = np.asarray(tau, dtype=float).reshape(-1)
    k = np.arange(1, N_HARMONICS_MAX + 1)
    kw = r[:, 2:3] * k  # (m, N)
    # (n, m, N); (n, 1, N) when the rows share one fundamental (a stroke's laws): one cos/sin table
    arg = tt[:, None, None] * (kw[None, :1] if np.all(r[:, 2] == r[0, 2]) else kw[None])
    c, s = np.cos(arg), np.sin(arg)
    a = r[:, 3 : 3 + N_HARMONICS_MAX][None]
    b = r[:, 3 + N_HARMONICS_MAX : C2][None]
    c2, c3 = r[:, C2], r[:, C3]
    t1 = tt[:, None]
    v = r[:, 0] + r[:, 1] * t1 + c2 * t1**2 + c3 * t1**3 + np.sum(a * c + b * s, axis=-1)
    dv = r[:, 1] + 2 * c2 * t1 + 3 * c3 * t1**2 + np.sum(kw * (-a * s + b * c), axis=-1)
    ddv = 2 * c2 + 6 * c3 * t1 - np.sum(kw**2 * (a * c + b * s), axis=-1)
    return v, dv, ddv
