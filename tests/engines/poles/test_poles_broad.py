"""Inclination on real IMU data with optical truth: BROAD (Laidig et al. 2021, CC BY 4.0).

Metric (SOURCE.md): RMSE over the ``movement`` samples of the angle between the estimated and the optical
"up" vector, NaN truth skipped. The optical reference lags the IMU by a fraction of a sample period; that
lag is a property of the recording (camera/IMU sync), so it is measured first — from the gyro against the
angular rate differentiated from ``opt_quat``, with no orientation filter involved — and the reference is
read at the compensated instants. Every filter is scored against the same aligned reference.
"""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest
from xcski.engines.poles import estimate_orientation
from xcski.engines.poles.orientation import quat_to_dcm

TRIALS = (
    "07_undisturbed_fast_rotation_B.hdf5",
    "09_undisturbed_fast_rotation_with_breaks_B.hdf5",
    "16_undisturbed_fast_translation_B.hdf5",
    "24_disturbed_tapping_A.hdf5",
)


def _load(path: Path) -> dict[str, np.ndarray | float]:
    with h5py.File(path, "r") as h:
        return {
            "acc": h["imu_acc"][:],
            "gyr": h["imu_gyr"][:],
            "quat": h["opt_quat"][:],
            "movement": h["movement"][:].astype(bool),
            "rate": float(h.attrs["sampling_rate"]),
        }


def _qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    w1, x1, y1, z1 = a.T
    w2, x2, y2, z2 = b.T
    return np.column_stack(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ]
    )


def reference_lag(gyr: np.ndarray, quat: np.ndarray, rate: float, movement: np.ndarray) -> float:
    """Samples by which the optical orientation lags the IMU: argmin of ‖ω_opt(k) − ω_gyro(k + lag)‖."""
    conj = quat * np.array([1.0, -1.0, -1.0, -1.0])
    dq = _qmul(conj[:-2], quat[2:])  # body-frame rotation from k−1 to k+1
    dq = dq * np.sign(dq[:, :1])
    vec = np.linalg.norm(dq[:, 1:], axis=1)
    w_opt = dq[:, 1:] / np.maximum(vec, 1e-12)[:, None] * (2 * np.arctan2(vec, dq[:, 0]) * rate / 2)[:, None]
    g = gyr[1:-1]
    ok = np.all(np.isfinite(w_opt), axis=1) & movement[1:-1]
    k = np.arange(g.shape[0], dtype=float)

    def cost(lag: float) -> float:
        gs = np.column_stack([np.interp(k + lag, k, g[:, i]) for i in range(3)])
        return float(np.mean(np.sum((gs - w_opt)[ok] ** 2, axis=1)))

    lags = np.arange(-3.0, 3.0001, 0.05)
    return float(lags[int(np.argmin([cost(x) for x in lags]))])


def inclination_rmse_deg(up: np.ndarray, quat: np.ndarray, movement: np.ndarray, lag: float) -> float:
    ok = movement & np.all(np.isfinite(quat), axis=1)
    k = np.arange(up.shape[0], dtype=float)
    # estimate read lag samples later = reference instant k
    up_s = np.column_stack([np.interp(k + lag, k, up[:, i]) for i in range(3)])
    up_s /= np.linalg.norm(up_s, axis=1, keepdims=True)
    truth = quat_to_dcm(np.nan_to_num(quat))[:, 2, :]
    err = np.degrees(np.arccos(np.clip(np.sum(up_s * truth, axis=1), -1.0, 1.0)))
    return float(np.sqrt(np.mean(err[ok] ** 2)))


@pytest.mark.parametrize("trial", TRIALS)
def test_pole_inclination_within_one_degree(external_dir: Path, trial: str) -> None:
    d = _load(external_dir / "broad" / trial)
    lag = reference_lag(d["gyr"], d["quat"], d["rate"], d["movement"])
    # the same camera/IMU offset in every trial (about 1.25 samples = 4.4 ms at 285.7 Hz)
    assert 0.5 <= lag <= 2.0
    o = estimate_orientation(d["acc"], d["gyr"], d["rate"], method="pole")
    ours = inclination_rmse_deg(o.up, d["quat"], d["movement"], lag)
    assert ours <= 1.0
    # independent check of the scoring: VQF offline on the same aligned reference is also below 1°
    v = estimate_orientation(d["acc"], d["gyr"], d["rate"], method="vqf")
    ref = inclination_rmse_deg(v.up, d["quat"], d["movement"], lag - 0.5)  # VQF's rectangle rule leads dt/2
    assert ref <= 1.0


def test_three_tap_clock_fit_on_real_taps(external_dir: Path) -> None:
    """Trial 24's finger taps (|a| up to 158 m/s²) as sync impulses: a second logger with a drifting clock
    (150 ppm, started 0.3 s later) samples the same motion; its clock is recovered from the taps."""
    from xcski.engines.poles import fit_clock, imu_taps

    d = _load(external_dir / "broad" / "24_disturbed_tapping_A.hdf5")
    acc, rate = d["acc"], d["rate"]
    t = np.arange(acc.shape[0]) / rate
    # the trial's taps come one every few seconds, so the "groups" are the first and last three taps
    ref = imu_taps(t, acc, rate, threshold=30.0, max_gap=10.0, name="broad 24")
    assert ref.size == 6
    alpha, beta = 1.0 + 150e-6, 0.3
    t_local = np.arange(int((t[-1] - beta) / alpha * rate)) / rate
    t_true = alpha * t_local + beta  # when the second logger's samples were really taken
    acc2 = np.column_stack([np.interp(t_true, t, acc[:, i]) for i in range(3)])
    fit = fit_clock(imu_taps(t_local, acc2, rate, threshold=30.0, max_gap=10.0, name="second"), ref)
    assert fit.residual_rms <= 1e-3
    assert abs(fit.alpha - alpha) <= 20e-6
    assert abs(fit.beta - beta) <= 3e-3


def test_pole_method_at_least_as_good_as_vqf_with_the_same_lag(external_dir: Path) -> None:
    """Issue 23: both methods scored alike — the optical reference shifted by the camera lag measured once
    per trial (gyro vs optical rate), the same shift for every method. The default method must match VQF
    offline on the median and on the worst of the four trials, with no trial above 1°."""
    ours, vqf = [], []
    for trial in TRIALS:
        d = _load(external_dir / "broad" / trial)
        lag = reference_lag(d["gyr"], d["quat"], d["rate"], d["movement"])
        for method, out in (("pole", ours), ("vqf", vqf)):
            o = estimate_orientation(d["acc"], d["gyr"], d["rate"], method=method)
            out.append(inclination_rmse_deg(o.up, d["quat"], d["movement"], lag))
    assert max(ours) <= 1.0
    assert np.median(ours) <= np.median(vqf)
    assert max(ours) <= max(vqf)


def test_thesis_prefilter_hurts_on_fast_rotation(external_dir: Path) -> None:
    """Thesis §5.3 low-passes the gyro at 10 Hz before McGinnis's filter integrates it. On fast rotation
    that removes real angular rate (a 1st-order filter passes |H| = 1/√(1 + (f/10 Hz)²)), so integrating the
    raw gyro (prefilter=False) is markedly better there, while the thesis's choice stays the default of
    the "mcginnis" (thesis) method."""
    d = _load(external_dir / "broad" / TRIALS[0])
    lag = reference_lag(d["gyr"], d["quat"], d["rate"], d["movement"])
    thesis = estimate_orientation(d["acc"], d["gyr"], d["rate"], method="mcginnis")
    raw = estimate_orientation(d["acc"], d["gyr"], d["rate"], method="mcginnis", prefilter=False)
    e_thesis = inclination_rmse_deg(thesis.up, d["quat"], d["movement"], lag)
    e_raw = inclination_rmse_deg(raw.up, d["quat"], d["movement"], lag)
    assert e_raw < 0.5 * e_thesis
