"""Time laws that drive the models: ``f(τ) = c0 + c1·τ + Σ_k a_k cos(kωτ) + b_k sin(kωτ)``.

One form covers the thesis's linear laws (eqs. 2.13, 2.15, 2.16, 2.20: c0 + slope·τ), constants
(eqs. 2.3–2.5, 2.19) and Fourier-fitted measured signals (eqs. 3.3–3.6; a linear trend through the stroke's
end values plus a Fourier series of the remainder, so a non-periodic stroke does not ring at its ends —
notes §5).  τ is the time since the stroke started.  Rows are stored in a fixed-width float array so the
compiled right-hand side can evaluate them with analytic first and second derivatives.
"""

from __future__ import annotations

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray

from xcski.engines.fitting import FourierSeries, fit_fourier_auto

FloatArray = NDArray[np.float64]
N_HARMONICS_MAX = 12
LAW_WIDTH = 3 + 2 * N_HARMONICS_MAX  # c0, c1, ω, a(N), b(N)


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
    """Fit a trend + Fourier law to one stroke of samples; returns (law row, harmonics used).

    The linear trend joins the mean of the first and last 2 % of samples, the Fourier series (fundamental =
    stroke duration, Fintelman's approach) is fitted to the remainder; the harmonic count is the fewest
    reaching ``r2_target`` unless ``n_harmonics`` fixes it.
    """
    from xcski.engines.fitting import fourier_fit

    tt = np.asarray(tau, dtype=float)
    yy = np.asarray(y, dtype=float)
    if tt.ndim != 1 or tt.shape != yy.shape or tt.size < 5:
        raise ValueError(
            f"law_fit: need matching 1-D tau and y with ≥ 5 samples, got {tt.shape} and {yy.shape}"
        )
    k = max(1, tt.size // 50)
    y0, y1 = float(np.mean(yy[:k])), float(np.mean(yy[-k:]))
    t0, t1 = float(np.mean(tt[:k])), float(np.mean(tt[-k:]))
    slope = (y1 - y0) / (t1 - t0)
    rem = yy - slope * tt
    cap = min(max_harmonics, N_HARMONICS_MAX)
    if n_harmonics is not None:
        series = fourier_fit(tt, rem, duration, min(n_harmonics, N_HARMONICS_MAX))
    elif np.ptp(rem) == 0:
        series = fourier_fit(tt, rem, duration, 0)
    else:
        series = fit_fourier_auto(tt, rem, duration, max_harmonics=cap, r2_target=r2_target)
    return law_from_fourier(series, c1=slope), series.n_harmonics


@nb.njit(cache=True)
def eval_law(row: FloatArray, tau: float) -> tuple[float, float, float]:
    """Value, first and second derivative of one law at τ."""
    v = row[0] + row[1] * tau
    dv = row[1]
    ddv = 0.0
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


def eval_laws(rows: ArrayLike, tau: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Vectorised evaluation of several law rows (m × LAW_WIDTH) at times τ (n) → three (n × m) arrays."""
    r = np.atleast_2d(np.asarray(rows, dtype=float))
    tt = np.asarray(tau, dtype=float).reshape(-1)
    k = np.arange(1, N_HARMONICS_MAX + 1)
    kw = r[:, 2:3] * k  # (m, N)
    arg = tt[:, None, None] * kw[None]  # (n, m, N)
    c, s = np.cos(arg), np.sin(arg)
    a = r[:, 3 : 3 + N_HARMONICS_MAX][None]
    b = r[:, 3 + N_HARMONICS_MAX :][None]
    v = r[:, 0] + r[:, 1] * tt[:, None] + np.sum(a * c + b * s, axis=-1)
    dv = r[:, 1] + np.sum(kw * (-a * s + b * c), axis=-1)
    ddv = -np.sum(kw**2 * (a * c + b * s), axis=-1)
    return v, np.broadcast_to(dv, v.shape).copy(), ddv
