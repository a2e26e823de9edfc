"""Compiled Dormand–Prince 5(4) integrator for one stroke of eq. 2.29 (no Python in the time loop).

Tableau: Dormand & Prince (1980), "A family of embedded Runge–Kutta formulae", J Comput Appl Math
6:19–26; step-size control and the continuous (dense) 4th-order extension as in Hairer, Nørsett &
Wanner, *Solving Ordinary Differential Equations I* (2nd ed.), §II.4–II.6 (DOPRI5).  Error norm: RMS of
``err_i / (atol + rtol·max(|y0_i|, |y1_i|))``; a step is accepted when the norm is ≤ 1, the next step is
``h·min(10, max(0.2, 0.9·err^(−1/5)))`` (never above ``max_step``).  Output values at the requested times
come from the dense extension, so output density does not shorten steps.

numba's on-disk cache of this module is keyed by this file only, not by dynamics.py, whose right-hand
side it compiles in: a change to dynamics.rhs must come with a change here (this note came with the
Schur-complement solve of eq. 2.29), or a checkout with an old cache integrates with the old equations.
"""

from __future__ import annotations

import numba as nb
import numpy as np
from numpy.typing import NDArray

from xcski.engines.simulation import dynamics as dyn

FloatArray = NDArray[np.float64]

# Dormand–Prince 5(4) coefficients
C2, C3, C4, C5 = 1 / 5, 3 / 10, 4 / 5, 8 / 9
A21 = 1 / 5
A31, A32 = 3 / 40, 9 / 40
A41, A42, A43 = 44 / 45, -56 / 15, 32 / 9
A51, A52, A53, A54 = 19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729
A61, A62, A63, A64, A65 = 9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656
B1, B3, B4, B5, B6 = 35 / 384, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84
# error estimate = 5th-order minus embedded 4th-order weights
E1, E3, E4, E5, E6, E7 = 71 / 57600, -71 / 16695, 71 / 1920, -17253 / 339200, 22 / 525, -1 / 40
# dense output (Hairer's DOPRI5 "contd5")
D1, D3, D4 = -12715105075 / 11282082432, 87487479700 / 32700410799, -10690763975 / 1880347072
D5, D6, D7 = 701980252875 / 199316789632, -1453857185 / 822651844, 69997945 / 29380423


@nb.njit(cache=True)
def _f(
    model: int,
    t: float,
    y: FloatArray,
    masses: FloatArray,
    inertias: FloatArray,
    laws: FloatArray,
    push_laws: FloatArray,
    p: FloatArray,
    scal: FloatArray,
) -> FloatArray:
    return dyn.rhs(model, t, y, masses, inertias, laws, push_laws, p, scal)


@nb.njit(cache=True)
def dopri5(
    model: int,
    t0: float,
    t1: float,
    y0: FloatArray,
    t_out: FloatArray,
    rtol: float,
    atol: float,
    max_step: float,
    masses: FloatArray,
    inertias: FloatArray,
    laws: FloatArray,
    push_laws: FloatArray,
    p: FloatArray,
    scal: FloatArray,
) -> tuple[FloatArray, int, int]:
    """Integrate from t0 to t1; returns (y at t_out (n×m), function evaluations, status 0 = ok)."""
    m = y0.size
    out = np.empty((t_out.size, m))
    y = y0.copy()
    t = t0
    k1 = _f(model, t, y, masses, inertias, laws, push_laws, p, scal)
    nfev = 1
    # initial step (Hairer & Wanner II.4): h = 0.01 ‖y‖/‖f‖ in the scaled norm, then bounded
    sc = atol + rtol * np.abs(y)
    d0 = np.sqrt(np.mean((y / sc) ** 2))
    d1 = np.sqrt(np.mean((k1 / sc) ** 2))
    h = 1e-6 if d0 < 1e-5 or d1 < 1e-5 else 0.01 * d0 / d1
    h = min(h, max_step, t1 - t0)
    j = 0
    while j < t_out.size and t_out[j] <= t0:
        out[j] = y0
        j += 1
    n_reject = 0
    while t < t1:
        if t + h > t1:
            h = t1 - t
        y2 = y + h * A21 * k1
        k2 = _f(model, t + C2 * h, y2, masses, inertias, laws, push_laws, p, scal)
        y3 = y + h * (A31 * k1 + A32 * k2)
        k3 = _f(model, t + C3 * h, y3, masses, inertias, laws, push_laws, p, scal)
        y4 = y + h * (A41 * k1 + A42 * k2 + A43 * k3)
        k4 = _f(model, t + C4 * h, y4, masses, inertias, laws, push_laws, p, scal)
        y5 = y + h * (A51 * k1 + A52 * k2 + A53 * k3 + A54 * k4)
        k5 = _f(model, t + C5 * h, y5, masses, inertias, laws, push_laws, p, scal)
        y6 = y + h * (A61 * k1 + A62 * k2 + A63 * k3 + A64 * k4 + A65 * k5)
        k6 = _f(model, t + h, y6, masses, inertias, laws, push_laws, p, scal)
        y_new = y + h * (B1 * k1 + B3 * k3 + B4 * k4 + B5 * k5 + B6 * k6)
        k7 = _f(model, t + h, y_new, masses, inertias, laws, push_laws, p, scal)
        nfev += 6
        err_vec = h * (E1 * k1 + E3 * k3 + E4 * k4 + E5 * k5 + E6 * k6 + E7 * k7)
        sc = atol + rtol * np.maximum(np.abs(y), np.abs(y_new))
        err = np.sqrt(np.mean((err_vec / sc) ** 2))
        if not np.isfinite(err):
            return out, nfev, 2
        if err <= 1.0:
            t_new = t + h
            # dense output on [t, t_new]
            r2 = y_new - y
            r3 = h * k1 - r2
            r4 = r2 - h * k7 - r3
            r5 = h * (D1 * k1 + D3 * k3 + D4 * k4 + D5 * k5 + D6 * k6 + D7 * k7)
            while j < t_out.size and t_out[j] <= t_new:
                th = (t_out[j] - t) / h
                th1 = 1.0 - th
                out[j] = y + th * (r2 + th1 * (r3 + th * (r4 + th1 * r5)))
                j += 1
            t = t_new
            y = y_new
            k1 = k7
            fac = 10.0 if err == 0.0 else min(10.0, max(0.2, 0.9 * err**-0.2))
            if n_reject > 0:
                fac = min(fac, 1.0)  # no growth right after a rejection (Hairer's rule)
            n_reject = 0
        else:
            fac = max(0.2, 0.9 * err**-0.2)
            n_reject += 1
            if n_reject > 50:
                return out, nfev, 1
        h = min(h * fac, max_step)
        if h < 1e-14 * max(1.0, abs(t)):
            return out, nfev, 1
    while j < t_out.size:
        out[j] = y
        j += 1
    return out, nfev, 0
