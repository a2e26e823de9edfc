"""Pole plant and pole lift from a grip IMU (thesis §5.2, §5.5; notes §1.2–§1.4).

``"pendulum"`` (ours, thesis hypothesis 2)
    The tip's own acceleration is the residual between the measured grip acceleration and the
    inverted-pendulum prediction ω̇ × r + ω × (ω × r) (eq. 5.3, rigid body: a_grip = a_tip + both terms).
    A contact is a *core* where that residual stays small, preceded by the snow's upward stopping pulse.
    Plant = the touch-down: the pulse's rising edge (20–50 % of its height) extrapolated back to the trough
    before it; this holds for a hard 2-ms impact and for a tip that stops over tens of milliseconds in soft
    snow, where the thesis's "highest ‖f‖ peak" (§5.5) is no peak at all (0 of 40 plants at a 20-ms stop).
    Where the swing brakes the tip right up to the touch-down the "trough" is a V and the touch-down its
    vertex (the line of the braking meets the line of the stop's rise); a stop pulse the braking hides (no
    trough at 100 Hz) is found where the rise steepens again going back; an under-sampled rise is the chord
    after the trough, not the one across the kink.
    Lift = the residual's rise after the core (its crossings of 1× and 2× the threshold) extrapolated to
    zero, which also times a gentle lift — read on the zero-phase residual, on one whose ω is low-passed
    causally and on the residual along the pole (which no error of ω̇ reaches: ω̇ × r ⊥ r), the latest of
    them within 25 ms: at the fastest corner (1.5 Hz, 60 % contact: a 0.27-s swing starts with tip
    accelerations of 10 g) the zero-phase ω̇ smears the swing backwards and the lift came 8–17 ms early, and
    at 100 Hz the central difference of ω still reached one sample into the swing (−6 ms). Sharp ‖f‖ peaks
    outside every plant's impact are rejected (the pole hitting the body, thesis §5.5). Issue 23 grid
    (0.5–1.5 Hz, 25–60 % contact, 10–30 ms stops, 30–60 ms lifts, 100/200 Hz, ``benchmarks/
    poles_snow_grid.py``): ≥ 95 % found at every point; worst point plant |median| 4.3 ms, SD 4.6 ms; lift
    |median| 3.7 ms, SD 7.1 ms.
``"velocity_ratio"`` (thesis hypothesis 1, eq. 5.5; needs the tip IMU)
    Lift where ‖v_grip‖/‖v_tip‖ leaves ‖r_grip‖/‖r_tip‖; velocities are integrated from each plant in
    the lab frame, starting from the planted-pendulum velocity ω × r.
``"fasel"``
    As far as the thesis describes Fasel et al. (2015): plant at the acceleration peak, lift at "the peak at
    the end of the contact phase" (thesis §5.6) — the first local maximum of the low-passed ‖f‖ after the
    minimum contact time. The exact published rules were not available (notes §1.2).
``"myklebust"``
    The jerk/span family the thesis attributes to Myklebust et al. (thesis §5.1, notes §1.3 template):
    hit = first sample before the peak where the jerk exceeds a fraction of its peak value; leave = where
    the sliding-window span of the pole-axis acceleration exceeds a multiple of its contact-phase level.
    A baseline to compare against, not a verified re-implementation.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.ndimage import maximum_filter1d, minimum_filter1d

from .filtering import G, as_vectors, check_rate, lowpass, prominent_peaks, row_norm, true_runs
from .orientation import Orientation, estimate_orientation
from .pendulum import as_offset, pendulum_kernel

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

CONTACT_METHODS = ("pendulum", "velocity_ratio", "fasel", "myklebust")


@dataclass(frozen=True)
class Contacts:
    """Detected events (s, on the time base of the input samples) and the per-sample criterion."""

    method: str
    rate: float
    plant_times: FloatArray
    lift_times: FloatArray  # NaN where no lift was found before the next plant
    contact: BoolArray
    criterion: FloatArray  # the signal the lift rule thresholds (m/s², ratio, …)
    rejected_times: FloatArray  # peaks rejected as not being a pole plant (e.g. pole hitting the body)
    measured: FloatArray  # grip linear acceleration, gravity removed (sensor axes, m/s²)
    predicted: FloatArray  # inverted-pendulum prediction (eq. 5.3)

    def to_arrays(self) -> dict[str, np.ndarray]:
        return {
            "plant_times": self.plant_times,
            "lift_times": self.lift_times,
            "contact": self.contact,
            "criterion": self.criterion,
            "rejected_times": self.rejected_times,
        }

    def summary(self) -> dict[str, Any]:
        lt = self.lift_times
        return {
            "method": self.method,
            "n_plants": int(self.plant_times.size),
            "n_lifts": int(np.isfinite(lt).sum()),
            "n_rejected": int(self.rejected_times.size),
            "contact_fraction": float(self.contact.mean()) if self.contact.size else 0.0,
        }


def _onset(mag: FloatArray, k: int, rate: float, lookback: float = 0.06) -> float:
    """Sub-sample time (in samples) of the half-height crossing on the rise before peak ``k``.

    The baseline is the median magnitude 10–60 ms before the peak; the crossing is linearly interpolated.
    An impact peak lags the touch-down by the pulse rise time; its half-height point sits much closer.
    """
    lo = max(0, k - int(round(lookback * rate)))
    hi = max(lo + 1, k - int(round(0.01 * rate)))
    return float(impact_onset(mag, int(k), int(lo), int(min(hi, k))))


def onsets(mag: FloatArray, peaks: IntArray, rate: float, lookback: float = 0.06) -> FloatArray:
    """:func:`_onset` of every peak in one compiled loop (samples, sub-sample resolution)."""
    return impact_onsets(
        mag, np.asarray(peaks, dtype=np.int64), int(round(lookback * rate)), int(round(0.01 * rate))
    )


def plant_candidates(
    acc: FloatArray,
    rate: float,
    prominence: float,
    min_separation: float,
    wlen: float = 0.15,
    magnitude: FloatArray | None = None,
) -> IntArray:
    """Indices of sharp ‖f‖ peaks (raw signal) with local ``prominence`` (m/s²) within ``wlen`` s
    (``magnitude``: ‖f‖ when the caller has it already)."""
    mag = row_norm(np.ascontiguousarray(acc)) if magnitude is None else magnitude
    pk = prominent_peaks(
        mag,
        prominence,
        distance=max(1, int(round(min_separation * rate))),
        wlen=max(3, int(round(wlen * rate)) | 1),
    )
    return pk


@dataclass(eq=False)
class ContactInputs:
    """Signals every contact method shares (compute once with :func:`contact_inputs`, reuse per method)."""

    r: FloatArray
    omega: FloatArray | None  # low-passed, debiased gyro (rad/s); only hypothesis 1 reads it (None: dropped)
    predicted: FloatArray  # eq. 5.3 with a_O = 0
    measured: FloatArray  # f − g·up
    residual: FloatArray  # ‖measured − predicted‖
    magnitude: FloatArray  # ‖f‖ (raw)
    # the residual with ω low-passed causally (forward only): the lift's departure is read on it (None: on
    # ``residual``)
    lift_residual: FloatArray | None = None
    # |(a_meas − a_pred)·r̂|, the residual along the pole (None: not used): ω̇ × r is perpendicular to r, so an
    # error in ω̇ — the derivative of a sampled, filtered gyro — cannot reach it (eq. 5.3)
    axial_residual: FloatArray | None = None
    # plant candidates are the same for every method: remembered per option set (not part of equality)
    plant_cache: dict[tuple[float, ...], tuple[IntArray, IntArray, FloatArray, FloatArray]] = field(
        default_factory=dict, repr=False, compare=False
    )
    # derived signals shared by several methods (e.g. the 10-Hz low-passed ‖f‖ and pole-axis f)
    feature_cache: dict[tuple[Any, ...], Any] = field(default_factory=dict, repr=False, compare=False)


def contact_inputs(
    acc: FloatArray,
    gyro: FloatArray,
    rate: float,
    r: FloatArray,
    orientation: Orientation,
    pendulum_cutoff: float = 25.0,
    keep_omega: bool = True,
) -> ContactInputs:
    """Pendulum prediction and residual on the grip samples (thesis hypothesis 2, eq. 5.3).

    ``keep_omega=False`` drops the low-passed gyro once the prediction is made (only ``"velocity_ratio"``
    reads it)."""
    w = gyro - orientation.gyro_bias
    cut = min(pendulum_cutoff, 0.45 * rate)
    r = np.ascontiguousarray(r, dtype=float)
    up = np.ascontiguousarray(orientation.up)
    # The lift is where the residual departs from zero after the contact. A zero-phase low-pass spreads the
    # swing's sudden angular acceleration just after the lift backwards into the contact, so the residual
    # rises early — by 8–16 ms when a fast cycle (1.5 Hz) leaves a short swing (40 %): the pole must swing
    # back quickly. The same prediction from a causal (forward-only) low-pass of ω sees no future samples:
    # its residual stays at zero until the tip moves (eq. 5.3 with a_O = 0 while planted).
    w_causal = np.ascontiguousarray(lowpass(w, rate, cut, order=2, zero_phase=False))
    _, lift_resid = measured_and_residual(acc, up, pendulum_kernel(w_causal, float(rate), r), G)
    del w_causal
    # ω̇ needs a low-passed ω; 25 Hz (2nd order, zero-phase) keeps ω̇ × r noise ≲ 0.3 m/s² at the thesis
    # noise floor while not smearing the fast change of ω̇ at lift backwards in time (10 Hz does, by ~10 ms).
    # Filtered in place (w is ours), then ω̇ × r + ω × (ω × r) in one compiled pass (pendulum.py).
    lowpass(w, rate, cut, order=2, out=w)
    a_pred = pendulum_kernel(w, float(rate), r)
    # eq. 5.3 left side: specific force minus gravity (sensor axes), and its distance to the prediction
    a_meas, resid = measured_and_residual(acc, up, a_pred, G)
    # the same residual along the pole axis r̂: at 100 Hz the swing's angular acceleration after a fast
    # lift grows by ~60 m/s² per sample at the grip, and the one-sample reach of the central difference of ω
    # (and its filters) leaks a few m/s² of that into ‖residual‖ before the tip moves — 6 ms early lifts at
    # the fast corner; along r̂ that term is zero (ω̇ × r ⊥ r) and only ω × (ω × r), from ω itself, remains
    axial = axial_residual(a_meas, a_pred, r / np.linalg.norm(r))
    return ContactInputs(
        r, w if keep_omega else None, a_pred, a_meas, resid, row_norm(acc), lift_resid, axial
    )


def _lowpassed_features(
    prepared: ContactInputs, acc: FloatArray, rate: float
) -> tuple[FloatArray, FloatArray]:
    """‖f‖ and the pole-axis (z) specific force after the 1st-order 10-Hz zero-phase low-pass (thesis
    §5.3), shared by the Fasel and Myklebust baselines: filtered axis by axis into one buffer, so the
    n×3 filtered signal never exists."""
    key = ("lp10", rate)
    if key not in prepared.feature_cache:
        cut = min(10.0, 0.45 * rate)
        col = lowpass(acc[:, 0], rate, cut)
        mag2 = col * col
        lowpass(acc[:, 1], rate, cut, out=col)
        mag2 += np.square(col, out=col)
        axial = lowpass(acc[:, 2], rate, cut)
        mag2 += np.multiply(axial, axial, out=col)
        prepared.feature_cache[key] = (np.sqrt(mag2, out=mag2), axial)
    return prepared.feature_cache[key]


def _state(n: int, plants: FloatArray, lifts: FloatArray, rate: float) -> BoolArray:
    return contact_state(n, np.asarray(plants, dtype=float), np.asarray(lifts, dtype=float), float(rate))


def _plants(
    acc: FloatArray,
    rate: float,
    prepared: ContactInputs,
    up: FloatArray,
    prominence: float,
    lift_threshold: float,
    lift_low: float,
    min_quiet: float,
    quiet_gap: float,
    impact_min: float,
    lookback: float,
) -> tuple[IntArray, IntArray, FloatArray, FloatArray]:
    """Pole plants (impact-peak indices), rejected peaks, the plants' touch-down times and the pendulum
    lifts (samples; NaN where no lift was found).

    A contact is a *core* where the tip-acceleration residual ‖a_meas − a_pred‖ (eq. 5.3) stays below
    ``lift_threshold`` for ``min_quiet`` s (excursions shorter than ``quiet_gap`` s are noise, not a lift),
    preceded by the snow's upward stopping pulse (:func:`snow_events`). This finds a tip that
    stops over tens of ms on soft snow as well as a hard 2-ms impact, where an ‖f‖-peak rule sees no peak
    at all. Sharp ‖f‖ peaks (``prominence``) outside every plant's impact are reported as rejected (the
    pole hitting the body, thesis §5.5)."""
    resid, mag = prepared.residual, prepared.magnitude
    a_up = np.einsum("ij,ij->i", prepared.measured - prepared.predicted, up)
    qs, qe = quiet_cores(
        resid,
        float(lift_threshold),
        max(1, int(round(quiet_gap * rate))),
        2.0 * float(lift_threshold),
        max(2, int(round(min_quiet * rate))),
    )
    plant_s, lift_s, peak = snow_events(
        resid,
        prepared.lift_residual if prepared.lift_residual is not None else resid,
        prepared.axial_residual if prepared.axial_residual is not None else resid,
        a_up,
        qs.astype(np.int64),
        qe.astype(np.int64),
        float(rate),
        float(lift_threshold),
        float(lift_low),
        float(impact_min),
        max(4, int(round(lookback * rate))),
        max(4, int(round(0.15 * rate))),
    )
    ok = peak >= 0
    plant_s, lift_s, core = plant_s[ok], lift_s[ok], qs[ok]
    # the acceleration peak of each plant (Fasel's plant, the reference of the baselines): max ‖f‖ between
    # the touch-down and the start of the contact core — from the first sample at or after the touch-down: a
    # touch-down timed inside the V after a hard braking of the swing has the braking's samples before it
    first = np.floor(plant_s).astype(np.int64)
    after = np.minimum(np.ceil(plant_s).astype(np.int64), np.maximum(core - 1, first))
    plants_idx = np.array(
        [a + int(np.argmax(mag[a : max(a + 1, c)])) for a, c in zip(after, core, strict=True)], dtype=np.int64
    )
    cand = plant_candidates(acc, rate, prominence, min_separation=0.05, magnitude=mag)
    if plant_s.size:
        j = np.searchsorted(first, cand, side="right") - 1
        inside = (j >= 0) & (cand >= first[np.maximum(j, 0)] - int(round(0.02 * rate)))
        inside &= cand <= core[np.maximum(j, 0)]
        rejected = cand[~inside]
    else:
        rejected = cand
    return plants_idx, rejected.astype(np.int64), plant_s, lift_s


def detect_contacts(
    grip_acc: ArrayLike,
    grip_gyro: ArrayLike,
    rate: float,
    pole_length: float,
    grip_offset: ArrayLike | None = None,
    method: str = "pendulum",
    *,
    orientation: Orientation | None = None,
    tip_acc: ArrayLike | None = None,
    tip_gyro: ArrayLike | None = None,
    tip_offset: ArrayLike | None = None,
    tip_time: ArrayLike | None = None,
    grip_time: ArrayLike | None = None,
    prominence: float = 1.5 * G,
    min_contact: float = 0.12,
    blank: float = 0.03,
    lift_threshold: float = 3.0,
    lift_low: float = 1.0,
    hold: float = 0.005,
    ratio_tolerance: float = 0.5,
    jerk_fraction: float = 0.25,
    span_window: float = 0.02,
    span_factor: float = 4.0,
    pendulum_cutoff: float = 25.0,
    min_quiet: float = 0.04,
    quiet_gap: float = 0.015,
    impact_min: float = 1.5,
    impact_lookback: float = 0.25,
    prepared: ContactInputs | None = None,
) -> Contacts:
    """Pole plant and lift times (s, sample 0 at t = 0) from the grip IMU.

    ``grip_acc`` m/s² and ``grip_gyro`` rad/s (n×3, sensor axes, gyro bias removed or not — the bias is
    taken from ``orientation``); ``pole_length`` is the tip → grip-sensor distance (m); ``grip_offset``
    the tip → sensor vector in sensor axes (default ``[0, 0, pole_length]``: z along the pole). The tip
    IMU's accelerometer ``tip_acc`` (same time base, same axes) is needed for ``"velocity_ratio"``; the
    start velocities come from the grip gyro (planted pendulum, ω × r), so ``tip_gyro`` is optional.
    With ``tip_time`` (s, the tip samples on the grip clock, increasing) ``tip_acc`` stays on its own
    samples and is interpolated at the grip sample times ``grip_time`` (default k/rate) on the fly.
    """
    rate = check_rate(rate)
    if method not in CONTACT_METHODS:
        raise ValueError(f"unknown contact method {method!r}; choose one of {', '.join(CONTACT_METHODS)}")
    acc = as_vectors("grip_acc", grip_acc)
    gyro = as_vectors("grip_gyro", grip_gyro, acc.shape[0])
    if not np.isfinite(pole_length) or not 0.3 <= pole_length <= 3.0:
        raise ValueError(f"pole_length {pole_length!r} m is not a plausible tip → grip distance (0.3–3 m)")
    r = as_offset(grip_offset) if grip_offset is not None else np.array([0.0, 0.0, float(pole_length)])
    n = acc.shape[0]
    if orientation is None:
        orientation = estimate_orientation(acc, gyro, rate, method="pole", grip_offset=r)
    elif orientation.roll.size != n:
        raise ValueError(f"orientation has {orientation.roll.size} samples, the grip IMU {n}")
    if prepared is None:
        prepared = contact_inputs(acc, gyro, rate, r, orientation, pendulum_cutoff)
    elif prepared.residual.size != n:
        raise ValueError(f"prepared inputs have {prepared.residual.size} samples, the grip IMU {n}")
    a_pred, w_lp, a_meas = prepared.predicted, prepared.omega, prepared.measured
    resid = prepared.residual

    nb, nv = int(round(blank * rate)), max(2, int(round(min_contact * rate)))
    key = (rate, prominence, lift_threshold, lift_low, min_quiet, quiet_gap, impact_min, impact_lookback)
    if key not in prepared.plant_cache:
        prepared.plant_cache[key] = _plants(
            acc,
            rate,
            prepared,
            np.ascontiguousarray(orientation.up),
            prominence,
            lift_threshold,
            lift_low,
            min_quiet,
            quiet_gap,
            impact_min,
            impact_lookback,
        )
    plants_idx, rejected_idx, plant_onsets, pendulum_lift = prepared.plant_cache[key]
    nh = max(1, int(round(hold * rate)))
    criterion: FloatArray = resid

    if method == "pendulum":
        plant_t = plant_onsets / rate
        lift_t = pendulum_lift / rate
    elif method == "velocity_ratio":
        if tip_acc is None:
            raise ValueError("velocity_ratio needs tip_acc (the tip accelerometer on the grip time base)")
        resample_tip = tip_time is not None
        ta = as_vectors("tip_acc", tip_acc, None if resample_tip else n)
        if tip_gyro is not None:  # accepted for a 6-axis tip IMU; eq. 5.5 as implemented needs only f_tip
            as_vectors("tip_gyro", tip_gyro, ta.shape[0])
        if resample_tip:
            tt = np.ascontiguousarray(tip_time, dtype=float).reshape(-1)
            tg = (
                np.arange(n) / rate
                if grip_time is None
                else np.ascontiguousarray(grip_time, dtype=float).reshape(-1)
            )
            if tt.size != ta.shape[0] or tg.size != n:
                raise ValueError(
                    f"tip_time has {tt.size} samples for {ta.shape[0]} tip samples, "
                    f"grip_time {tg.size} for {n} grip samples"
                )
            if tt.size < 2 or not (np.all(tt[1:] > tt[:-1]) and np.all(tg[1:] >= tg[:-1])):
                # repeated or unordered time stamps (real logs have them): resample up front with np.interp,
                # as sync.resample does for such streams, instead of the merge pass that needs order
                ta = np.column_stack([np.interp(tg, tt, ta[:, i]) for i in range(3)])
                resample_tip = False
        if not resample_tip:
            tt = tg = np.zeros(1)
        r2 = as_offset(tip_offset) if tip_offset is not None else np.array([0.0, 0.0, 0.1])
        if w_lp is None:
            raise ValueError("velocity_ratio: the prepared contact inputs were built without omega")
        plant_t = plant_onsets / rate
        # eq. 5.1–5.2 with v_O = 0 at the start of the contact: v = ω × r in the lab, then integrate
        s0 = np.minimum(plants_idx + nb, n - 1)
        rs, ps = orientation.roll[s0], orientation.pitch[s0]
        v1_0 = rotate_roll_pitch(rs, ps, np.ascontiguousarray(np.cross(w_lp[s0], r)))
        v2_0 = rotate_roll_pitch(rs, ps, np.ascontiguousarray(np.cross(w_lp[s0], r2)))
        expected = float(np.linalg.norm(r) / np.linalg.norm(r2))
        lift_t, criterion = velocity_ratio_lifts(
            plants_idx,
            n,
            nb,
            nh,
            rate,
            a_meas,
            ta,
            np.ascontiguousarray(orientation.up),
            G,
            v1_0,
            v2_0,
            expected * (1.0 - ratio_tolerance),
            tg,
            tt,
            resample_tip,
        )
    elif method == "fasel":
        mag_lp, _ = _lowpassed_features(prepared, acc, rate)
        criterion = mag_lp
        fkey = ("fasel_peaks", rate)
        if fkey not in prepared.feature_cache:
            prepared.feature_cache[fkey] = prominent_peaks(mag_lp, 0.5)
        pk = prepared.feature_cache[fkey]
        plant_t = plants_idx / rate  # Fasel: the acceleration peak itself
        # lift: the first low-passed peak after the minimum contact time, before the next plant
        ends = np.concatenate([plants_idx[1:], [n]])
        q = np.searchsorted(pk, plants_idx + nv)
        qc = np.minimum(q, max(pk.size - 1, 0))
        ok = (q < pk.size) & (pk[qc] < ends) if pk.size else np.zeros(plants_idx.size, dtype=bool)
        lift_t = np.where(ok, pk[qc] / rate if pk.size else 0.0, np.nan)
    else:  # myklebust
        _, axial = _lowpassed_features(prepared, acc, rate)
        nw = max(2, int(round(span_window * rate)))
        span = maximum_filter1d(axial, nw, origin=-(nw // 2))
        span -= minimum_filter1d(axial, nw, origin=-(nw // 2))
        criterion = span
        plant_t, lift_t = myklebust_events(
            acc,
            span,
            plants_idx,
            n,
            nb,
            nv,
            nh,
            rate,
            int(round(0.05 * rate)),
            float(jerk_fraction),
            float(span_factor),
        )

    return Contacts(
        method=method,
        rate=rate,
        plant_times=plant_t,
        lift_times=lift_t,
        contact=_state(n, plant_t, lift_t, rate),
        criterion=np.asarray(criterion, dtype=float),
        rejected_times=rejected_idx.astype(float) / rate,
        measured=a_meas,
        predicted=a_pred,
    )


# ---- compiled kernels (numba, cache=True): the inner loops of this module's functions ----------


@nb.njit(cache=True)
def impact_onset(mag: FloatArray, k: int, lo: int, hi: int) -> float:
    """Sub-sample half-height crossing before peak k; baseline = median of mag[lo:hi] (contacts._onset)."""
    base = np.median(mag[lo:hi]) if hi > lo else mag[lo]
    half = base + 0.5 * (mag[k] - base)
    j = k
    while j > lo and mag[j - 1] > half:
        j -= 1
    if j == 0 or mag[j] == mag[j - 1]:
        return float(j)
    return (j - 1) + (half - mag[j - 1]) / (mag[j] - mag[j - 1])


@nb.njit(cache=True)
def rotate_roll_pitch(roll: FloatArray, pitch: FloatArray, v: FloatArray) -> FloatArray:
    """Ry(pitch)·Rx(roll)·v per row (sensor → heading-free lab) without building the DCMs."""
    n = v.shape[0]
    out = np.empty((n, 3))
    for k in range(n):
        cr, sr, cp, sp = np.cos(roll[k]), np.sin(roll[k]), np.cos(pitch[k]), np.sin(pitch[k])
        a, b, c = v[k, 0], v[k, 1], v[k, 2]
        y = cr * b - sr * c
        z = sr * b + cr * c
        out[k, 0] = cp * a + sp * z
        out[k, 1] = y
        out[k, 2] = -sp * a + cp * z
    return out


@nb.njit(cache=True)
def measured_and_residual(
    acc: FloatArray, up: FloatArray, a_pred: FloatArray, g: float
) -> tuple[FloatArray, FloatArray]:
    """a_meas = f − g·up (grip linear acceleration, sensor axes) and ‖a_meas − a_pred‖ (eq. 5.3)."""
    n = acc.shape[0]
    meas = np.empty((n, 3))
    resid = np.empty(n)
    for k in range(n):
        x = acc[k, 0] - g * up[k, 0]
        y = acc[k, 1] - g * up[k, 1]
        z = acc[k, 2] - g * up[k, 2]
        meas[k, 0], meas[k, 1], meas[k, 2] = x, y, z
        x -= a_pred[k, 0]
        y -= a_pred[k, 1]
        z -= a_pred[k, 2]
        resid[k] = np.sqrt(x * x + y * y + z * z)
    return meas, resid


@nb.njit(cache=True)
def axial_residual(a_meas: FloatArray, a_pred: FloatArray, axis: FloatArray) -> FloatArray:
    """|(a_meas − a_pred)·axis| per sample in one pass (no n×3 temporary)."""
    n = a_meas.shape[0]
    out = np.empty(n)
    ux, uy, uz = axis[0], axis[1], axis[2]
    for k in range(n):
        out[k] = abs(
            (a_meas[k, 0] - a_pred[k, 0]) * ux
            + (a_meas[k, 1] - a_pred[k, 1]) * uy
            + (a_meas[k, 2] - a_pred[k, 2]) * uz
        )
    return out


@nb.njit(cache=True)
def impact_onsets(mag: FloatArray, peaks: NDArray[np.int64], lookback: int, skip: int) -> FloatArray:
    """impact_onset for every peak k with the baseline window [k − lookback, k − skip) (contacts._onset)."""
    out = np.empty(peaks.shape[0])
    for i in range(peaks.shape[0]):
        k = peaks[i]
        lo = max(0, k - lookback)
        hi = max(lo + 1, k - skip)
        out[i] = impact_onset(mag, k, lo, min(hi, k))
    return out


@nb.njit(cache=True)
def first_run_above(x: FloatArray, threshold: float, start: int, stop: int, hold: int) -> int:
    """First i in [start, stop − hold] with x[i:i+hold] > threshold everywhere, or −1."""
    if stop - start < hold:
        return -1
    run = 0
    for i in range(start, stop):
        if x[i] > threshold:
            run += 1
            if run >= hold:
                return i - hold + 1
        else:
            run = 0
    return -1


@nb.njit(cache=True)
def velocity_ratio_lifts(
    plants: NDArray[np.int64],
    n: int,
    nb: int,
    hold: int,
    rate: float,
    a_meas: FloatArray,
    tip_acc: FloatArray,
    up: FloatArray,
    g: float,
    v1_0: FloatArray,
    v2_0: FloatArray,
    limit: float,
    grip_time: FloatArray,
    tip_time: FloatArray,
    resample_tip: bool,
) -> tuple[FloatArray, FloatArray]:
    """Hypothesis 1 (eq. 5.5): from each plant (+ blanking) integrate the lab-frame linear accelerations of
    grip (a_meas) and tip (f_tip − g·up) with the trapezoid rule, starting from the planted-pendulum
    velocities v1_0, v2_0 (ω × r in the lab, per plant), rotating to the heading-free lab with
    R = Ry(pitch)·Rx(roll) rebuilt from the vertical ``up`` (no trigonometry); lift where
    ‖v_grip‖/‖v_tip‖ stays below ``limit`` for ``hold`` samples. Returns (lift times s, the ratio per
    sample — NaN outside the contact windows). With ``resample_tip`` the tip samples are at ``tip_time``
    (grip clock, increasing) and are interpolated linearly at ``grip_time`` on the fly (np.interp, ends
    held) instead of being resampled onto the grip time base beforehand; else tip_acc row k is grip
    sample k."""
    m = plants.shape[0]
    lift = np.full(m, np.nan)
    crit = np.full(n, np.nan)
    for i in range(m):
        s = plants[i] + nb
        e = plants[i + 1] if i + 1 < m else n
        if e - s < 3:
            continue
        v1x, v1y, v1z = v1_0[i, 0], v1_0[i, 1], v1_0[i, 2]
        v2x, v2y, v2z = v2_0[i, 0], v2_0[i, 1], v2_0[i, 2]
        p1x = p1y = p1z = p2x = p2y = p2z = 0.0
        run = 0
        found = False
        j = 0
        mt = tip_time.shape[0]
        if resample_tip:
            j = max(0, min(np.searchsorted(tip_time, grip_time[s], "right") - 1, mt - 2))
        for k in range(s, e):
            # R = Ry(pitch)·Rx(roll) from its third row up = [−sin p, cos p·sin r, cos p·cos r]
            h = np.hypot(up[k, 1], up[k, 2])
            u = np.sqrt(up[k, 0] * up[k, 0] + h * h)
            sp, cp = -up[k, 0] / u, h / u
            sr, cr = (up[k, 1] / h, up[k, 2] / h) if h > 0.0 else (0.0, 1.0)
            a, b_, c = a_meas[k, 0], a_meas[k, 1], a_meas[k, 2]
            yy = cr * b_ - sr * c
            zz = sr * b_ + cr * c
            l1x, l1y, l1z = cp * a + sp * zz, yy, -sp * a + cp * zz
            if resample_tip:
                x = grip_time[k]
                if x <= tip_time[0]:
                    tx, ty, tz = tip_acc[0, 0], tip_acc[0, 1], tip_acc[0, 2]
                elif x >= tip_time[mt - 1]:
                    tx, ty, tz = tip_acc[mt - 1, 0], tip_acc[mt - 1, 1], tip_acc[mt - 1, 2]
                else:
                    while tip_time[j + 1] <= x:
                        j += 1
                    f = (x - tip_time[j]) / (tip_time[j + 1] - tip_time[j])
                    tx = tip_acc[j, 0] + f * (tip_acc[j + 1, 0] - tip_acc[j, 0])
                    ty = tip_acc[j, 1] + f * (tip_acc[j + 1, 1] - tip_acc[j, 1])
                    tz = tip_acc[j, 2] + f * (tip_acc[j + 1, 2] - tip_acc[j, 2])
            else:
                tx, ty, tz = tip_acc[k, 0], tip_acc[k, 1], tip_acc[k, 2]
            a = tx - g * up[k, 0]
            b_ = ty - g * up[k, 1]
            c = tz - g * up[k, 2]
            yy = cr * b_ - sr * c
            zz = sr * b_ + cr * c
            l2x, l2y, l2z = cp * a + sp * zz, yy, -sp * a + cp * zz
            if k > s:
                v1x += 0.5 * (l1x + p1x) / rate
                v1y += 0.5 * (l1y + p1y) / rate
                v1z += 0.5 * (l1z + p1z) / rate
                v2x += 0.5 * (l2x + p2x) / rate
                v2y += 0.5 * (l2y + p2y) / rate
                v2z += 0.5 * (l2z + p2z) / rate
            p1x, p1y, p1z, p2x, p2y, p2z = l1x, l1y, l1z, l2x, l2y, l2z
            ratio = np.sqrt(v1x * v1x + v1y * v1y + v1z * v1z) / max(
                np.sqrt(v2x * v2x + v2y * v2y + v2z * v2z), 1e-6
            )
            crit[k] = ratio
            if not found:
                if ratio < limit:
                    run += 1
                    if run >= hold:
                        lift[i] = (k - hold + 1) / rate
                        found = True
                else:
                    run = 0
    return lift, crit


@nb.njit(cache=True)
def myklebust_events(
    acc: FloatArray,
    span: FloatArray,
    plants: NDArray[np.int64],
    n: int,
    nb: int,
    nv: int,
    hold: int,
    rate: float,
    lookback: int,
    jerk_fraction: float,
    span_factor: float,
) -> tuple[FloatArray, FloatArray]:
    """The jerk/span template (notes §1.3): hit = first sample in the ``lookback`` before the peak where the
    jerk ‖Δa‖·rate exceeds ``jerk_fraction`` of its maximum there; leave = first sustained
    ``span > span_factor·max(level, 0.1)`` after the minimum contact, level = median span over the contact's
    start. The jerk is evaluated only inside those windows."""
    m = plants.shape[0]
    plant = np.empty(m)
    lift = np.full(m, np.nan)
    for i in range(m):
        k = plants[i]
        lo = max(0, k - lookback)
        jmax = -1.0
        for p in range(lo, k + 1):
            jp = 0.0
            if p > 0:
                dx, dy, dz = acc[p, 0] - acc[p - 1, 0], acc[p, 1] - acc[p - 1, 1], acc[p, 2] - acc[p - 1, 2]
                jp = np.sqrt(dx * dx + dy * dy + dz * dz) * rate
            jmax = max(jmax, jp)
        hit = -1
        for p in range(lo, k + 1):
            jp = 0.0
            if p > 0:
                dx, dy, dz = acc[p, 0] - acc[p - 1, 0], acc[p, 1] - acc[p - 1, 1], acc[p, 2] - acc[p - 1, 2]
                jp = np.sqrt(dx * dx + dy * dy + dz * dz) * rate
            if jp > jerk_fraction * jmax:
                hit = p
                break
        plant[i] = (hit if hit >= 0 else k) / rate
        s = k + nv
        e = plants[i + 1] if i + 1 < m else n
        if e - s < 2:
            continue
        level = np.median(span[k + nb : s]) if s > k + nb else span[s]
        j = first_run_above(span, span_factor * max(level, 0.1), s, e, hold)
        if j >= 0:
            lift[i] = j / rate
    return plant, lift


@nb.njit(cache=True)
def contact_state(n: int, plants: FloatArray, lifts: FloatArray, rate: float) -> NDArray[np.bool_]:
    """Contact mask: True from ceil(plant·rate) to ceil(lift·rate) (exclusive) where the lift exists."""
    st = np.zeros(n, dtype=np.bool_)
    for i in range(plants.shape[0]):
        if np.isfinite(lifts[i]):
            a = max(0, int(np.ceil(plants[i] * rate)))
            b = min(n, int(np.ceil(lifts[i] * rate)))
            for k in range(a, b):
                st[k] = True
    return st


@nb.njit(cache=True)
def _crossing_up(x: FloatArray, level: float, start: int, stop: int) -> float:
    """First sub-sample index in [start, stop) where x rises through ``level`` (linear interpolation);
    −1 if it does not."""
    for j in range(max(start, 1), stop):
        if x[j] >= level and x[j - 1] < level:
            return (j - 1) + (level - x[j - 1]) / (x[j] - x[j - 1])
    return -1.0


@nb.njit(cache=True)
def _vertex(s_f: float, y_f: float, s_r: float, y_r: float, lo: float, hi: float) -> float:
    """Where the line y_f + s_f·u meets y_r + s_r·u (u in samples from a reference sample), clipped to
    [lo, hi]; NaN if the rising line is not steeper than the falling one (no vertex)."""
    if s_r <= s_f:
        return np.nan
    return min(max((y_f - y_r) / (s_r - s_f), lo), hi)


@nb.njit(cache=True)
def _lift_from(resid: FloatArray, qs: int, qe: int, stop: int, threshold: float, lift_low: float) -> float:
    """Lift after the core [qs, qe) on ``resid`` (samples; NaN if none): the line through the crossings of
    1× and 2× ``threshold`` extrapolated to zero, else the ``threshold`` crossing stepped back to
    ``lift_low`` (see :func:`snow_events`)."""
    n = resid.shape[0]
    c1 = _crossing_up(resid, threshold, qe - 1, stop)
    c2 = _crossing_up(resid, 2.0 * threshold, qe, stop) if c1 >= 0 else -1.0
    if c1 >= 0 and c2 > c1:
        # the line through (c1, thr) and (c2, 2·thr) meets zero at c1 − (c2 − c1)
        return max(c1 - (c2 - c1), float(qs))
    if qe >= n:
        return np.nan
    j = qe
    while j > qs and resid[j - 1] > lift_low:
        j -= 1
    if j > 0 and resid[j] != resid[j - 1]:
        return (j - 1) + (lift_low - resid[j - 1]) / (resid[j] - resid[j - 1])
    return float(j)


@nb.njit(cache=True)
def snow_events(
    resid: FloatArray,
    lift_resid: FloatArray,
    axial_resid: FloatArray,
    a_up: FloatArray,
    quiet_start: NDArray[np.int64],
    quiet_stop: NDArray[np.int64],
    rate: float,
    threshold: float,
    lift_low: float,
    impact_min: float,
    lookback: int,
    lift_search: int,
) -> tuple[FloatArray, FloatArray, NDArray[np.int64]]:
    """Plant and lift per contact core (a run where the tip-acceleration residual ``resid`` stays below
    ``threshold``), for tip stops that take tens of ms and lifts that ease out (thesis §5.2 hypothesis 2).

    Plant: the snow stops the tip with an upward deceleration pulse ``a_up`` (the residual on the lab
    vertical) that ends in the contact core. Walking back from the core: up the pulse to its peak P, then
    down to the trough b before it (the end of the swing); the touch-down is the rising edge's 20–50 %
    line extrapolated to b — unbiased for any pulse whose start is linear in time (a Gamma(2) stop: −0.013
    τ0), where a half-height rule is late by 0.23 τ0. A peak less than 2·``impact_min`` (m/s²) above the
    core is no plant (a pole held still in the air is as quiet as a planted one); a rise of less than
    ``impact_min`` from the trough is a shoulder, and the touch-down is the trough itself. Lift: after the
    core the residual is the tip's own acceleration, growing from zero; the line through its crossings of
    1× and 2× ``threshold`` extrapolated to zero (the asymptote of ‖noise + J·τ‖) gives the departure,
    also for a gentle lift; if the residual never gets that high within ``lift_search`` samples, the
    crossing of ``threshold`` stepped back to ``lift_low`` (hysteresis). Times in samples (NaN where not
    found); the third output is the index of the pulse peak (−1: no plant)."""
    m = quiet_start.shape[0]
    n = resid.shape[0]
    plant = np.full(m, np.nan)
    lift = np.full(m, np.nan)
    peak = np.full(m, -1, dtype=np.int64)
    prev_stop = 0
    for i in range(m):
        qs = quiet_start[i]
        qe = quiet_stop[i]
        lo = max(prev_stop, qs - lookback, 1)
        prev_stop = qe
        if qs - lo < 2:
            continue
        # hysteresis δ from the noise of a_up in the core (MAD of its differences): 4σ, at least 0.2 m/s²
        nq = qe - qs
        if nq >= 3:
            dd = np.abs(np.diff(a_up[qs:qe]))
            sigma = 1.4826 * np.median(dd) / np.sqrt(2.0)
        else:
            sigma = 0.25
        delta = max(4.0 * sigma, 0.2)
        # up the pulse (backwards in time) to its peak, stopping once it has fallen by δ from the best. A
        # rise that suddenly steepens again going back (a step more than 3× the last one, which had halved)
        # is the swing's own braking behind a stop pulse it hides: at 100 Hz a 10-ms stop after a hard
        # braking leaves no trough between them, and the walk would climb the swing's pulse instead
        k = qs
        best = a_up[qs]
        j = qs
        hidden = False
        while j > lo:
            j -= 1
            if a_up[j] > best:
                if j + 3 <= qs:  # three steps seen: a decay tail can start the walk with a jump too
                    d0 = a_up[j] - a_up[j + 1]
                    d1 = a_up[j + 1] - a_up[j + 2]
                    d2 = a_up[j + 2] - a_up[j + 3]
                    if d0 > 3.0 * max(d1, delta) and d1 < 0.5 * d2:
                        hidden = True
                        k = j + 1
                        break
                best = a_up[j]
                k = j
            elif a_up[j] < best - delta:
                break
        if best - a_up[qs] < 2.0 * impact_min:
            # no stopping pulse: a pole held still in the air, or a slow swing drifting below the threshold
            continue
        # down to the trough before it
        kd = k
        low = a_up[k]
        if not hidden:
            j = k
            while j > lo:
                j -= 1
                if a_up[j] < low:
                    low = a_up[j]
                    kd = j
                elif a_up[j] > low + delta:
                    break
            if k == kd:
                continue
        height = best - low if not hidden else 0.0
        if kd >= 2 and kd + 1 < n and a_up[kd - 1] - a_up[kd] > height:
            # a V, not a trough: the swing brakes the tip right up to the touch-down (falling into kd by more
            # than the stop pulse's height), so sample kd already lies on the stop pulse and the touch-down
            # is the V's vertex — the line of the braking (kd − 2, kd − 1) meets the line of the stop's rise
            # (kd, kd + 1) — somewhere in [kd − 1, kd] (eq. 5.3 residual: tip braking, then the snow's pulse)
            s_f = a_up[kd - 1] - a_up[kd - 2]
            u = _vertex(s_f, a_up[kd - 1] + s_f, a_up[kd + 1] - a_up[kd], a_up[kd], -1.0, 0.0)
            plant[i] = kd + (0.0 if np.isnan(u) else u)
            peak[i] = k
        elif height < impact_min:
            # a shoulder, not a pulse: at 100 Hz a 10-ms stop right after a hard braking of the swing is
            # one or two samples, with no trough between them; the touch-down is at the shoulder
            plant[i] = float(kd)
            peak[i] = k
        else:
            c20 = _crossing_up(a_up, low + 0.2 * height, kd + 1, k + 1)
            c50 = _crossing_up(a_up, low + 0.5 * height, kd + 1, k + 1)
            if c20 < 0 or c50 < 0:
                continue
            # the line through (c20, b + 0.2h) and (c50, b + 0.5h) meets b at c20 − (c50 − c20)·0.2/0.3
            plant[i] = max(c20 - (c50 - c20) * (0.2 / 0.3), float(kd))
            if c20 < kd + 1 < c50 and kd + 2 <= k:
                # under-sampled rise (the first sample after the trough is already past 20 %): the chord from
                # the trough to it straddles the touch-down's kink and leans early; the rise itself is the
                # chord from that first risen sample to the next one, extrapolated to the trough level b
                s_r = a_up[kd + 2] - a_up[kd + 1]
                u = _vertex(0.0, a_up[kd], s_r, a_up[kd + 1] - s_r, -1.0, 1.0)
                if not np.isnan(u):
                    plant[i] = kd + u
            peak[i] = k
        # lift
        stop = min(n, qe + lift_search)
        if i + 1 < m:
            stop = min(stop, quiet_start[i + 1])
        # on both residuals; the later departure wins: the zero-phase one rises early where a fast swing
        # follows the lift (its filter leaks the swing backwards), the causal one where the impact's
        # transient, spread forwards by its filter, still lingers at the end of a short contact. The leak is
        # at most the filter's reach (~25 ms at 25 Hz); a causal lift later than that is another event
        la = _lift_from(resid, qs, qe, stop, threshold, lift_low)
        lb = _lift_from(lift_resid, qs, qe, stop, threshold, lift_low)
        # and along the pole (``axial_resid``), which no error of ω̇ reaches: the latest of the three within
        # the 25-ms reach of the earliest usable one (zero-phase, else causal)
        lc = _lift_from(axial_resid, qs, qe, stop, threshold, lift_low)
        base = lb if np.isnan(la) else la
        best_lift = base
        for cand in (lb, lc):
            if cand > best_lift and cand - base <= 0.025 * rate:
                best_lift = cand
        lift[i] = best_lift
    return plant, lift, peak


@nb.njit(cache=True)
def quiet_cores(
    resid: FloatArray, threshold: float, gap: int, spike: float, min_length: int
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Runs where ``resid`` ≤ ``threshold`` at least ``min_length`` samples long, bridging excursions
    above it that are shorter than ``gap`` samples *and* never reach ``spike`` (sensor noise, not a lift
    or an impact: a hard 2-ms impact is as short but far higher). Start and end (exclusive) indices."""
    n = resid.shape[0]
    quiet = np.empty(n, dtype=np.bool_)
    for k in range(n):
        quiet[k] = resid[k] <= threshold
    k = 0
    while k < n:
        if not quiet[k]:
            s = k
            top = resid[k]
            while k < n and not quiet[k]:
                if resid[k] > top:
                    top = resid[k]
                k += 1
            if s > 0 and k < n and k - s < gap and top < spike:
                quiet[s:k] = True
        else:
            k += 1
    return true_runs(quiet, min_length)
