"""Pole force and power per plant (thesis ch. 5 intro: pole orientation + axial force → propulsion; issue 23).

A force handle logs the axial pole force F (N, compression positive: the ground pushes the pole from the
tip towards the grip) on its own clock. With the pole axis â = R·ẑ in the lab (R the heading-free DCM of
the pole, x the direction of travel) the ground reaction on the pole is F·â, and its propulsive (forward)
component is F·â_x = F·sin(pitch)·cos(roll) (:func:`propulsive_force`, cycles.py). Per plant:

- impulse J = ∫ F_prop dt over [plant, lift] (N·s), trapezoid rule on the samples with the plant and lift
  instants interpolated into the cumulative integral — exact for a piecewise-linear force;
- mean force J / (lift − plant) and the peak force over the contact (N), both for F and for F_prop;
- power P = F_prop·v (W) when the skier's speed v (m/s) is known: the mean over the contact, the peak, and
  the cycle-average power J·v / cycle time that the power meters report.

Synchronisation uses the button's methods (sync.py): the three taps at start and end are force spikes at
the handle (:func:`force_taps`, fitted with :func:`fit_clock`); without usable taps, the lag that best
aligns the force with the IMU's contact phases (cross-correlation, :func:`xcorr_offset`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .contacts import onsets
from .filtering import check_rate, index_to_time, prominent_peaks
from .sync import ClockFit, SyncError, _groups, manual_clock

FloatArray = NDArray[np.float64]


def force_taps(
    time: ArrayLike,
    force: ArrayLike,
    rate: float,
    n_taps: int = 3,
    threshold: float | None = None,
    min_separation: float = 0.2,
    max_gap: float = 1.5,
    name: str = "force",
) -> FloatArray:
    """Tap instants (s, the force logger's clock): half-height onsets of the sharp axial-force spikes.

    A tap is a short spike; a poling push is a broad hump. Prominence is measured within ±75 ms
    (``wlen``), where a push rises by a fraction of its height, and the threshold defaults to 40 % of the
    largest spike above the median but at least 50 N.
    """
    rate = check_rate(rate)
    t = np.asarray(time, dtype=float).reshape(-1)
    f = np.ascontiguousarray(np.asarray(force, dtype=float).reshape(-1))
    if f.size != t.size:
        raise ValueError(f"{name}: time has {t.size} samples, force {f.size}")
    fin = np.nan_to_num(f, nan=float(np.nanmedian(f)) if np.isfinite(f).any() else 0.0)
    thr = max(0.4 * (float(np.max(fin)) - float(np.median(fin))), 50.0) if threshold is None else threshold
    pk = prominent_peaks(
        fin,
        float(thr),
        distance=max(1, int(round(min_separation * rate))),
        wlen=max(3, int(round(0.15 * rate)) | 1),
    )
    if pk.size < 2 * n_taps:
        raise SyncError(f"{name}: found {pk.size} force spikes above {thr:.0f} N, need {2 * n_taps} taps")
    return _groups(index_to_time(onsets(fin, pk, rate), t), name, n_taps, max_gap)


def xcorr_offset(
    ref_time: ArrayLike,
    ref: ArrayLike,
    stream_time: ArrayLike,
    stream: ArrayLike,
    max_lag: float = 10.0,
    grid_rate: float = 200.0,
) -> ClockFit:
    """Offset β (``t_ref = t_stream + β``) maximising the cross-correlation of two signals, |β| ≤ max_lag.

    Both are put on a common ``grid_rate`` grid (linear interpolation, means removed), correlated by FFT,
    and the peak is refined by a parabola through its neighbours. The residual is reported as the grid's
    quantisation SD (dt/√12); the peak's correlation coefficient sits in ``residuals`` of none.
    """
    tr = np.asarray(ref_time, dtype=float).reshape(-1)
    ts = np.asarray(stream_time, dtype=float).reshape(-1)
    xr = np.asarray(ref, dtype=float).reshape(-1)
    xs = np.nan_to_num(np.asarray(stream, dtype=float).reshape(-1))
    dt = 1.0 / float(grid_rate)
    # stream shifted by -max_lag..+max_lag must still overlap: grid over the union
    lo = min(tr[0], ts[0] - max_lag) - max_lag
    hi = max(tr[-1], ts[-1] + max_lag) + max_lag
    g = lo + dt * np.arange(int(np.ceil((hi - lo) / dt)) + 1)
    a = np.interp(g, tr, xr, left=0.0, right=0.0)
    b = np.interp(g, ts, xs, left=0.0, right=0.0)
    a[(g >= tr[0]) & (g <= tr[-1])] -= xr.mean()
    b[(g >= ts[0]) & (g <= ts[-1])] -= xs.mean()
    n = 1 << int(np.ceil(np.log2(2 * g.size)))
    c = np.fft.irfft(np.fft.rfft(a, n) * np.conj(np.fft.rfft(b, n)), n)  # c[k] = Σ a[i+k]·b[i]
    k_max = int(round(max_lag / dt))
    lags = np.concatenate([np.arange(0, k_max + 1), np.arange(-k_max, 0)])
    vals = np.concatenate([c[: k_max + 1], c[n - k_max :]])
    j = int(np.argmax(vals))
    k = int(lags[j])
    if not np.isfinite(vals[j]) or vals[j] <= 0:
        raise SyncError("force: the force does not correlate with the IMU's contact phases")
    y0, y1, y2 = (c[(k + d) % n] for d in (-1, 0, 1))
    den = y0 - 2 * y1 + y2
    frac = 0.5 * (y0 - y2) / den if den < 0 else 0.0
    beta = (k + frac) * dt  # a[i + k] ~ b[i]: the stream's sample at t appears at t + k·dt on the reference
    fit = manual_clock(float(beta))
    return ClockFit(fit.alpha, fit.beta, np.zeros(0), np.zeros(0), np.zeros(0), manual=False)


@dataclass(frozen=True)
class PlantForces:
    """Per plant (one entry per plant/lift pair; NaN where the lift or the force is missing)."""

    axial_impulse: FloatArray  # N·s
    axial_mean: FloatArray  # N, over the contact
    axial_peak: FloatArray  # N
    impulse: FloatArray  # propulsive, N·s
    force_mean: FloatArray  # propulsive, N
    force_peak: FloatArray  # propulsive, N
    power_mean: FloatArray  # W, F_prop·v over the contact (NaN without a speed)
    power_peak: FloatArray  # W

    def to_arrays(self) -> dict[str, np.ndarray]:
        return dict(self.__dict__)


def _between(time: FloatArray, x: FloatArray, a: FloatArray, b: FloatArray) -> tuple[FloatArray, FloatArray]:
    """∫ x dt and max x over each [a_i, b_i] (trapezoid; the end points interpolated), vectorised."""
    # cumulative trapezoid C(t_k); C at any t by linear interpolation of x between the samples: exact for
    # a piecewise-linear x, so the end-point partial intervals are integrated exactly too
    # a NaN sample (force outside the handle's span) must not poison every later contact's integral: it is
    # integrated as 0 and the contacts that touch one are NaN
    bad = np.isnan(x)
    x = np.where(bad, 0.0, x) if bad.any() else x
    seg = 0.5 * (x[1:] + x[:-1]) * np.diff(time)
    cum = np.concatenate([[0.0], np.cumsum(seg)])

    def c_at(s: FloatArray) -> FloatArray:
        i = np.clip(np.searchsorted(time, s, "right") - 1, 0, time.size - 2)
        h = s - time[i]
        xs = x[i] + (x[i + 1] - x[i]) * h / (time[i + 1] - time[i])
        return cum[i] + 0.5 * (x[i] + xs) * h

    integral = c_at(b) - c_at(a)
    xa, xb = np.interp(a, time, x), np.interp(b, time, x)
    lo = np.searchsorted(time, a, "right")
    hi = np.searchsorted(time, b, "left")
    inner = np.full(a.size, -np.inf)
    has = hi > lo
    if has.any():
        # max over the samples strictly inside each contact: reduceat over the (sorted, disjoint) ranges
        idx = np.stack([lo[has], hi[has]], axis=1).reshape(-1)
        inner[has] = np.maximum.reduceat(np.append(x, -np.inf), idx)[::2]
    peak = np.maximum(inner, np.maximum(xa, xb))
    if bad.any():
        n_bad = np.concatenate([[0], np.cumsum(bad)])
        i0 = np.clip(np.searchsorted(time, a, "right") - 1, 0, time.size - 1)  # sample at or before a
        i1 = np.clip(np.searchsorted(time, b, "left"), 0, time.size - 1)  # sample at or after b
        touched = n_bad[i1 + 1] - n_bad[i0] > 0
        integral[touched] = peak[touched] = np.nan
    return integral, peak


def plant_forces(
    time: ArrayLike,
    axial: ArrayLike,
    propulsive: ArrayLike,
    plant_times: ArrayLike,
    lift_times: ArrayLike,
    speed: float | ArrayLike | None = None,
) -> PlantForces:
    """Impulse, mean and peak of the axial and the propulsive force per contact, and the power F_prop·v.

    ``time`` (s, sorted) is the sample base of ``axial`` and ``propulsive`` (N); ``speed`` (m/s) a
    number or one value per sample. Contacts without a finite lift, or reaching outside the force
    samples (or over NaN force), are NaN.
    """
    t = np.asarray(time, dtype=float).reshape(-1)
    fa = np.asarray(axial, dtype=float).reshape(-1)
    fp = np.asarray(propulsive, dtype=float).reshape(-1)
    pl = np.asarray(plant_times, dtype=float).reshape(-1)
    li = np.asarray(lift_times, dtype=float).reshape(-1)
    if not t.size == fa.size == fp.size:
        raise ValueError(f"time ({t.size}), axial ({fa.size}) and propulsive ({fp.size}) force must match")
    if pl.size != li.size:
        raise ValueError(f"plant_times ({pl.size}) and lift_times ({li.size}) must pair up")
    n = pl.size
    nan = np.full(n, np.nan)
    out: dict[str, Any] = {k: nan.copy() for k in PlantForces.__dataclass_fields__}
    if t.size < 2:
        return PlantForces(**out)
    ok = np.isfinite(pl) & np.isfinite(li) & (li > pl) & (pl >= t[0]) & (li <= t[-1])
    if not ok.any():
        return PlantForces(**out)
    a, b = pl[ok], li[ok]
    dur = b - a
    ja, pa = _between(t, fa, a, b)
    jp, pp = _between(t, fp, a, b)
    out["axial_impulse"][ok], out["axial_mean"][ok], out["axial_peak"][ok] = ja, ja / dur, pa
    out["impulse"][ok], out["force_mean"][ok], out["force_peak"][ok] = jp, jp / dur, pp
    if speed is not None:
        v = np.asarray(speed, dtype=float)
        if v.ndim == 0:
            if not np.isfinite(v) or v < 0:
                raise ValueError(f"speed must be a finite speed ≥ 0 m/s, got {float(v)!r}")
            pw = fp * float(v)  # P = F_prop·v
        else:
            v = v.reshape(-1)
            if v.size != t.size:
                raise ValueError(f"speed has {v.size} samples, the force {t.size}")
            pw = fp * v
        jw, pk = _between(t, pw, a, b)
        out["power_mean"][ok], out["power_peak"][ok] = jw / dur, pk
    return PlantForces(**out)


def marker_speed(time: ArrayLike, positions: ArrayLike) -> tuple[float, float, float]:
    """Mean speed of travel of one marker (a pelvis or ski marker from motion capture), for P = F_prop·v.

    ``positions`` is (n, 3) in m with NaN where the marker was hidden. The skier's speed is the net
    travel between the first and the last sample the marker was seen, over the time between them:
    a skating skier's markers zig-zag, and the path length would count that side-to-side motion as
    speed. Returns (speed m/s, net travel m, time s). Raises ValueError with fewer than two seen
    samples or no time between them.
    """
    t = np.asarray(time, dtype=np.float64)
    xyz = np.asarray(positions, dtype=np.float64)
    if xyz.ndim != 2 or xyz.shape[1] != 3 or xyz.shape[0] != t.shape[0]:
        raise ValueError(f"marker_speed: positions must be (n, 3) matching time, got {xyz.shape}")
    seen = np.flatnonzero(np.isfinite(xyz).all(axis=1) & np.isfinite(t))
    if seen.size < 2 or t[seen[-1]] <= t[seen[0]]:
        raise ValueError("the marker is seen in fewer than two samples")
    travel = float(np.linalg.norm(xyz[seen[-1]] - xyz[seen[0]]))
    span = float(t[seen[-1]] - t[seen[0]])
    return travel / span, travel, span
