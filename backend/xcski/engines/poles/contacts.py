"""Pole plant and pole lift from a grip IMU (thesis §5.2, §5.5; notes §1.2–§1.4).

``"pendulum"`` (ours, thesis hypothesis 2)
    The tip's own acceleration is the residual between the measured grip acceleration and the
    inverted-pendulum prediction ω̇ × r + ω × (ω × r) (eq. 5.3, rigid body: a_grip = a_tip + both terms).
    A contact is a *core* where that residual stays small, preceded by the snow's upward stopping pulse.
    Plant = the touch-down: the pulse's rising edge (20–50 % of its height) extrapolated back to the trough
    before it; this holds for a hard 2-ms impact and for a tip that stops over tens of ms in soft snow,
    where the thesis's "highest ‖f‖ peak" (§5.5) is no peak at all (0 of 40 plants at a 20-ms stop).
    Lift = the residual's rise after the core (its crossings of 1× and 2× the threshold) extrapolated to
    zero, which also times a gentle lift. Sharp ‖f‖ peaks outside every plant's impact are rejected (the
    pole hitting the body, thesis §5.5). Issue 23 grid (0.5–1.5 Hz, 25–60 % contact, 10–30 ms stops,
    30–60 ms lifts, 100/200 Hz): ≥ 95 % found everywhere, pooled |median| ≤ 5 ms and SD ≤ 10 ms per rate;
    the lift leads the truth by 8–17 ms at the fastest corner (1.5 Hz, 60 % contact: a 0.27-s
    swing starts with tip accelerations of 10 g, and the low-passed ω̇ smears it backwards).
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

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.ndimage import maximum_filter1d, minimum_filter1d

from ._kernels import (
    contact_state,
    impact_onset,
    impact_onsets,
    measured_and_residual,
    myklebust_events,
    pendulum_kernel,
    quiet_cores,
    rotate_roll_pitch,
    row_norm,
    snow_events,
    velocity_ratio_lifts,
)
from .filtering import G, as_vectors, check_rate, lowpass, prominent_peaks
from .orientation import Orientation, estimate_orientation
from .pendulum import as_offset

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
    # ω̇ needs a low-passed ω; 25 Hz (2nd order, zero-phase) keeps ω̇ × r noise ≲ 0.3 m/s² at the thesis
    # noise floor while not smearing the fast change of ω̇ at lift backwards in time (10 Hz does, by ~10 ms).
    # Filtered in place (w is ours), then ω̇ × r + ω × (ω × r) in one compiled pass (pendulum.py).
    lowpass(w, rate, min(pendulum_cutoff, 0.45 * rate), order=2, out=w)
    a_pred = pendulum_kernel(w, float(rate), np.ascontiguousarray(r, dtype=float))
    # eq. 5.3 left side: specific force minus gravity (sensor axes), and its distance to the prediction
    a_meas, resid = measured_and_residual(acc, np.ascontiguousarray(orientation.up), a_pred, G)
    return ContactInputs(r, w if keep_omega else None, a_pred, a_meas, resid, row_norm(acc))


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
    preceded by the snow's upward stopping pulse (:func:`._kernels.snow_events`). This finds a tip that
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
    # the touch-down and the start of the contact core
    first = np.floor(plant_s).astype(np.int64)
    plants_idx = np.array(
        [a + int(np.argmax(mag[a : max(a + 1, c)])) for a, c in zip(first, core, strict=True)], dtype=np.int64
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
