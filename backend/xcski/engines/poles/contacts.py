"""Pole plant and pole lift from a grip IMU (thesis §5.2, §5.5; notes §1.2–§1.4).

``"pendulum"`` (ours, thesis hypothesis 2)
    Plant = the highest acceleration-magnitude peak of a cycle on the *raw* signal (thesis §5.5; a 10-Hz
    low-pass would delay or smear it, notes §1.4 a), timed at the impact onset (half-height of the rise).
    A peak counts only if the tip then behaves as a planted pendulum — this rejects the pole hitting the
    body (thesis §5.5). Lift = the first sample after the plant where the measured grip acceleration
    departs from the inverted-pendulum prediction ω̇ × r + ω × (ω × r) (eq. 5.3) by more than a threshold
    for a few ms, refined back to where the difference last crossed a lower (hysteresis) threshold.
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

import bisect
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.ndimage import maximum_filter1d, minimum_filter1d
from scipy.signal import find_peaks

from ._kernels import impact_onset, rotate_roll_pitch, row_norm
from .filtering import G, as_vectors, check_rate, lowpass
from .orientation import Orientation, estimate_orientation
from .pendulum import as_offset, pendulum_acceleration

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


def plant_candidates(
    acc: FloatArray, rate: float, prominence: float, min_separation: float, wlen: float = 0.15
) -> IntArray:
    """Indices of sharp ‖f‖ peaks (raw signal) with local ``prominence`` (m/s²) within ``wlen`` s."""
    mag = row_norm(np.ascontiguousarray(acc))
    pk, _ = find_peaks(
        mag,
        prominence=prominence,
        distance=max(1, int(round(min_separation * rate))),
        wlen=max(3, int(round(wlen * rate)) | 1),
    )
    return pk.astype(np.int64)


@dataclass(frozen=True)
class ContactInputs:
    """Signals every contact method shares (compute once with :func:`contact_inputs`, reuse per method)."""

    r: FloatArray
    omega: FloatArray  # low-passed, debiased gyro (rad/s)
    predicted: FloatArray  # eq. 5.3 with a_O = 0
    measured: FloatArray  # f − g·up
    residual: FloatArray  # ‖measured − predicted‖
    magnitude: FloatArray  # ‖f‖ (raw)
    # plant candidates are the same for every method: remembered per option set (not part of equality)
    plant_cache: dict[tuple[float, ...], tuple[IntArray, IntArray]] = field(
        default_factory=dict, repr=False, compare=False
    )


def contact_inputs(
    acc: FloatArray,
    gyro: FloatArray,
    rate: float,
    r: FloatArray,
    orientation: Orientation,
    pendulum_cutoff: float = 25.0,
) -> ContactInputs:
    """Pendulum prediction and residual on the grip samples (thesis hypothesis 2, eq. 5.3)."""
    w = gyro - orientation.gyro_bias
    # ω̇ needs a low-passed ω; 25 Hz (2nd order, zero-phase) keeps ω̇ × r noise ≲ 0.3 m/s² at the thesis
    # noise floor while not smearing the fast change of ω̇ at lift backwards in time (10 Hz does, by ~10 ms)
    a_pred, w_lp = pendulum_acceleration(w, rate, r, cutoff=min(pendulum_cutoff, 0.45 * rate))
    a_meas = acc - G * orientation.up  # eq. 5.3 left side: specific force minus gravity, sensor axes
    resid = row_norm(np.ascontiguousarray(a_meas - a_pred))
    return ContactInputs(r, w_lp, a_pred, a_meas, resid, row_norm(np.ascontiguousarray(acc)))


def _first_sustained(mask: BoolArray, start: int, stop: int, hold: int) -> int:
    """First index i in [start, stop) with mask[i:i+hold] all True, or −1."""
    if stop - start < hold:
        return -1
    seg = mask[start:stop].astype(np.int32)
    c = np.concatenate(([0], np.cumsum(seg)))
    win = c[hold:] - c[:-hold]
    idx = np.flatnonzero(win == hold)
    return start + int(idx[0]) if idx.size else -1


def _select_plants(
    peaks: IntArray, valid: BoolArray, mag: FloatArray, min_cycle: int
) -> tuple[IntArray, IntArray]:
    """Keep valid peaks, the highest within any ``min_cycle`` samples; return (plants, rejected)."""
    good = peaks[valid]
    rejected = peaks[~valid]
    order = good[np.argsort(-mag[good], kind="stable")]
    taken: list[int] = []  # kept sorted; highest peaks claim their ±min_cycle neighbourhood first
    for k in order:
        pos = bisect.bisect_left(taken, int(k))
        left_ok = pos == 0 or int(k) - taken[pos - 1] >= min_cycle
        right_ok = pos == len(taken) or taken[pos] - int(k) >= min_cycle
        if left_ok and right_ok:
            taken.insert(pos, int(k))
    plants = np.sort(np.asarray(taken, dtype=np.int64))
    dropped = np.setdiff1d(good, plants)
    return plants, np.sort(np.concatenate([rejected, dropped])).astype(np.int64)


def _to_lab(orientation: Orientation, k: int, v: FloatArray) -> FloatArray:
    """One sensor-axes vector at sample k in the heading-free lab frame."""
    return rotate_roll_pitch(orientation.roll[k : k + 1], orientation.pitch[k : k + 1], v[None, :])[0]


def _state(n: int, plants: FloatArray, lifts: FloatArray, rate: float) -> BoolArray:
    st = np.zeros(n, dtype=bool)
    for p, q in zip(plants, lifts, strict=True):
        if np.isfinite(q):
            st[max(0, int(np.ceil(p * rate))) : min(n, int(np.ceil(q * rate)))] = True
    return st


def _plants(
    acc: FloatArray,
    rate: float,
    mag: FloatArray,
    resid: FloatArray,
    prominence: float,
    min_cycle: float,
    nb: int,
    nv: int,
    lift_threshold: float,
    max_rise: float,
) -> tuple[IntArray, IntArray]:
    """Pole plants (peak indices) and rejected peaks."""
    n = mag.size
    peaks = plant_candidates(acc, rate, prominence, min_separation=0.05)
    # a plant is an impact (sharp rise: half-height to peak within max_rise) followed by a planted
    # pendulum (median residual small over the minimum contact time); the pole hitting the body or a jerk
    # of the hand fails one of the two (thesis §5.5: the hypotheses discard extra peaks)
    onsets = np.array([_onset(mag, int(k), rate) for k in peaks], dtype=float)
    # median(resid[window]) < threshold  ⇔  more than half the window is below it (O(1) per peak)
    below = np.concatenate(([0], np.cumsum(resid < lift_threshold)))
    starts = np.minimum(peaks + nb, n)
    frac_below = (below[np.minimum(starts + nv, n)] - below[starts]) / nv
    valid = (peaks + nb + nv <= n) & ((peaks - onsets) <= max_rise * rate) & (frac_below > 0.5)
    return _select_plants(peaks, valid, mag, int(round(min_cycle * rate)))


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
    prominence: float = 1.5 * G,
    min_cycle: float = 0.5,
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
    max_rise: float = 0.015,
    prepared: ContactInputs | None = None,
) -> Contacts:
    """Pole plant and lift times (s, sample 0 at t = 0) from the grip IMU.

    ``grip_acc`` m/s² and ``grip_gyro`` rad/s (n×3, sensor axes, gyro bias removed or not — the bias is
    taken from ``orientation``); ``pole_length`` is the tip → grip-sensor distance (m); ``grip_offset``
    the tip → sensor vector in sensor axes (default ``[0, 0, pole_length]``: z along the pole). Tip IMU
    arrays (same time base, same axes) are needed for ``"velocity_ratio"``.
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
    resid, mag = prepared.residual, prepared.magnitude

    nb, nv = int(round(blank * rate)), max(2, int(round(min_contact * rate)))
    key = (rate, prominence, min_cycle, min_contact, blank, lift_threshold, max_rise)
    if key not in prepared.plant_cache:
        prepared.plant_cache[key] = _plants(
            acc, rate, mag, resid, prominence, min_cycle, nb, nv, lift_threshold, max_rise
        )
    plants_idx, rejected_idx = prepared.plant_cache[key]
    nh = max(1, int(round(hold * rate)))
    plant_t = np.empty(plants_idx.size)
    lift_t = np.full(plants_idx.size, np.nan)
    criterion = resid
    bounds = np.concatenate([plants_idx, [n]])

    if method == "pendulum":
        above = resid > lift_threshold
        for i, k in enumerate(plants_idx):
            plant_t[i] = _onset(mag, int(k), rate) / rate
            j = _first_sustained(above, int(k) + nb, int(bounds[i + 1]), nh)
            if j < 0:
                continue
            while j > k + nb and resid[j - 1] > lift_low:
                j -= 1
            # sub-sample: interpolate the crossing of the low threshold
            if resid[j] != resid[j - 1]:
                lift_t[i] = ((j - 1) + (lift_low - resid[j - 1]) / (resid[j] - resid[j - 1])) / rate
            else:
                lift_t[i] = j / rate
    elif method == "velocity_ratio":
        if tip_acc is None or tip_gyro is None:
            raise ValueError("velocity_ratio needs tip_acc and tip_gyro (the tip IMU on the grip time base)")
        ta = as_vectors("tip_acc", tip_acc, n)
        r2 = as_offset(tip_offset) if tip_offset is not None else np.array([0.0, 0.0, 0.1])
        roll_c = np.ascontiguousarray(orientation.roll)
        pitch_c = np.ascontiguousarray(orientation.pitch)
        lin1 = rotate_roll_pitch(roll_c, pitch_c, np.ascontiguousarray(a_meas))
        lin2 = rotate_roll_pitch(roll_c, pitch_c, np.ascontiguousarray(ta - G * orientation.up))
        expected = float(np.linalg.norm(r) / np.linalg.norm(r2))
        criterion = np.full(n, np.nan)
        for i, k in enumerate(plants_idx):
            plant_t[i] = _onset(mag, int(k), rate) / rate
            s, e = int(k) + nb, int(bounds[i + 1])
            if e - s < 3:
                continue
            # eq. 5.1–5.2 with v_O = 0 at the start of the contact: v = ω × r, then integrate (trapezoid)
            v1 = _to_lab(orientation, s, np.cross(w_lp[s], r)) + np.concatenate(
                ([np.zeros(3)], np.cumsum(0.5 * (lin1[s + 1 : e] + lin1[s : e - 1]), axis=0) / rate)
            )
            v2 = _to_lab(orientation, s, np.cross(w_lp[s], r2)) + np.concatenate(
                ([np.zeros(3)], np.cumsum(0.5 * (lin2[s + 1 : e] + lin2[s : e - 1]), axis=0) / rate)
            )
            ratio = np.linalg.norm(v1, axis=1) / np.maximum(np.linalg.norm(v2, axis=1), 1e-6)
            criterion[s:e] = ratio
            j = _first_sustained(ratio < expected * (1.0 - ratio_tolerance), 0, e - s, nh)
            if j >= 0:
                lift_t[i] = (s + j) / rate
    elif method == "fasel":
        mag_lp = np.linalg.norm(lowpass(acc, rate, min(10.0, 0.45 * rate)), axis=1)
        criterion = mag_lp
        pk, _ = find_peaks(mag_lp, prominence=0.5)
        for i, k in enumerate(plants_idx):
            plant_t[i] = k / rate  # Fasel: the acceleration peak itself
            s, e = int(k) + nv, int(bounds[i + 1])
            q = int(np.searchsorted(pk, s))  # first low-passed peak after the minimum contact time
            if q < pk.size and pk[q] < e:
                lift_t[i] = pk[q] / rate
    else:  # myklebust
        jerk = np.concatenate(([0.0], np.linalg.norm(np.diff(acc, axis=0), axis=1) * rate))
        axial = lowpass(acc[:, 2], rate, min(10.0, 0.45 * rate))
        nw = max(2, int(round(span_window * rate)))
        span = maximum_filter1d(axial, nw, origin=-(nw // 2)) - minimum_filter1d(axial, nw, origin=-(nw // 2))
        criterion = span
        for i, k in enumerate(plants_idx):
            lo = max(0, int(k) - int(round(0.05 * rate)))
            jk = jerk[lo : int(k) + 1]
            hit = np.flatnonzero(jk > jerk_fraction * jk.max())
            plant_t[i] = (lo + int(hit[0])) / rate if hit.size else k / rate
            s, e = int(k) + nv, int(bounds[i + 1])
            if e - s < 2:
                continue
            level = float(np.median(span[int(k) + nb : s])) if s > int(k) + nb else float(span[s])
            j = _first_sustained(span > span_factor * max(level, 0.1), s, e, nh)
            if j >= 0:
                lift_t[i] = j / rate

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
