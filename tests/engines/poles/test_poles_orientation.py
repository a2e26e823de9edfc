"""Pole orientation on the thesis's controlled pendulum experiment (§5.4.1) and basic contracts."""

from __future__ import annotations

import numpy as np
import pytest
from xcski.engines.poles import calibrate, estimate_orientation, lowpass
from xcski.engines.poles.synthetic import pendulum_swing

TRAVEL_DEG = 30.24  # thesis §5.4.1: ±15.12° swing


def _median_p2p(angle: np.ndarray, t: np.ndarray, t0: float, t1: float, period: float = 1.0) -> float:
    """Median peak-to-peak per swing period over the full-amplitude part of the swing."""
    p2p = []
    for k in range(int(np.ceil(t0 / period)), int(np.floor(t1 / period))):
        m = (t >= k * period) & (t < (k + 1) * period)
        p2p.append(angle[m].max() - angle[m].min())
    return float(np.degrees(np.median(p2p)))


@pytest.fixture(scope="module")
def swing100():
    return pendulum_swing(rate=100.0, seed=3)


@pytest.mark.parametrize("rate,rmse_limit", [(100.0, 0.3), (1000.0, 0.1)])
def test_pole_method_recovers_swing_travel_without_drift(rate: float, rmse_limit: float) -> None:
    # thesis noise floor (0.03 °/s/√Hz, 650 µg/√Hz) and a 0.5 °/s gyro bias are in the synthetic data
    s = pendulum_swing(rate=rate, seed=11)
    o = estimate_orientation(s.acc, s.gyro, rate, method="pole", grip_offset=s.grip_offset)
    t = s.time
    start, end = s.still
    travel = _median_p2p(o.pitch, t, start + 3.0, t[-1] - end - 3.0)
    assert abs(travel - TRAVEL_DEG) <= 0.1
    # thesis §5.5: start and end values compared (91.37° − 91.31°); here the still periods' means
    drift = np.degrees(o.pitch[t > t[-1] - end].mean() - o.pitch[t < start].mean())
    assert abs(drift) < 0.1
    rmse = np.degrees(np.sqrt(np.mean((o.pitch - s.pitch) ** 2)))
    assert rmse <= rmse_limit
    # the true roll is zero throughout
    assert np.degrees(np.sqrt(np.mean(o.roll**2))) < 0.3


def test_gyro_bias_is_measured_at_rest(swing100) -> None:
    o = estimate_orientation(swing100.acc, swing100.gyro, 100.0)
    # synthetic bias is (0.5, −0.5, 0.5) °/s; a 10-s rest at 0.03 °/s/√Hz pins it to ~0.01 °/s
    np.testing.assert_allclose(np.degrees(o.gyro_bias[0]), [0.5, -0.5, 0.5], atol=0.03)
    assert o.rest[: int(8 * 100)].mean() > 0.9


def test_mcginnis_noise_free_travel_matches_thesis() -> None:
    # thesis §5.5: McGinnis's filter recovered 30.245° mean travel; noise-free and without the 10-Hz
    # prefilter (which costs 1 % at 1 Hz, |H|² = 0.990) the trapezoid filter must give the exact 30.24°
    s = pendulum_swing(rate=100.0, noise=False, gyro_bias_dps=(0.0, 0.0, 0.0))
    o = estimate_orientation(s.acc, s.gyro, 100.0, method="mcginnis", prefilter=False)
    assert abs(_median_p2p(o.pitch, s.time, 13.0, 67.0) - TRAVEL_DEG) <= 0.1


def test_mcginnis_prefilter_loses_one_percent_of_travel() -> None:
    s = pendulum_swing(rate=100.0, noise=False, gyro_bias_dps=(0.0, 0.0, 0.0))
    o = estimate_orientation(s.acc, s.gyro, 100.0, method="mcginnis", prefilter=True)
    # zero-phase first-order Butterworth at 10 Hz: |H(1 Hz)|² = 1 / (1 + (1/10)²)
    expected = TRAVEL_DEG / (1.0 + 0.01)
    assert abs(_median_p2p(o.pitch, s.time, 13.0, 67.0) - expected) <= 0.1


def test_vqf_method_and_heading_free_dcm(swing100) -> None:
    o = estimate_orientation(swing100.acc, swing100.gyro, 100.0, method="vqf")
    assert np.degrees(np.sqrt(np.mean((o.pitch - swing100.pitch) ** 2))) < 1.0
    # yaw is unobservable: the DCM is returned with heading 0 (lab x = horizontal part of sensor x)
    np.testing.assert_allclose(o.dcm[:, 1, 0], 0.0, atol=1e-12)
    # third row of the DCM is the lab vertical in sensor axes
    np.testing.assert_allclose(o.dcm[:, 2, :], o.up, atol=1e-9)
    eye = np.einsum("nij,nkj->nik", o.dcm, o.dcm)
    np.testing.assert_allclose(eye, np.broadcast_to(np.eye(3), eye.shape), atol=1e-9)


def test_pendulum_compensation_beats_plain_tilt_on_the_swing() -> None:
    s = pendulum_swing(rate=100.0, seed=5, still=2.0, end_still=2.0)
    plain = estimate_orientation(s.acc, s.gyro, 100.0, tau_acc=0.3)
    comp = estimate_orientation(s.acc, s.gyro, 100.0, grip_offset=s.grip_offset, tau_acc=0.3)
    err_plain = np.sqrt(np.mean((plain.pitch - s.pitch) ** 2))
    err_comp = np.sqrt(np.mean((comp.pitch - s.pitch) ** 2))
    # with a short accelerometer window the pendulum's own acceleration leaks into plain tilt
    assert err_comp < 0.5 * err_plain
    assert comp.compensated.mean() > 0.9


def test_lowpass_zero_phase_and_causal_delay() -> None:
    rate = 1000.0
    t = np.arange(0, 5, 1 / rate)
    x = np.sin(2 * np.pi * 1.0 * t)
    y0 = lowpass(x, rate, 10.0, order=1, zero_phase=True)
    y1 = lowpass(x, rate, 10.0, order=1, zero_phase=False)
    mid = slice(1000, 4000)
    # zero phase: in phase with x; amplitude |H|² = 1/(1 + 0.01)
    assert abs(np.max(y0[mid]) - 1 / 1.01) < 2e-3
    lag0 = np.argmax(np.correlate(y0[mid], x[mid], "full")) - (len(x[mid]) - 1)
    assert lag0 == 0
    # causal first order: phase lag atan(f/fc)/(2πf) = 15.8 ms at 1 Hz (notes §1.4 a)
    expected_ms = np.arctan(0.1) / (2 * np.pi) * 1e3
    xc = np.correlate(y1[mid], x[mid], "full")
    lag1 = (np.argmax(xc) - (len(x[mid]) - 1)) / rate * 1e3
    assert abs(lag1 - expected_ms) <= 1.0


def test_calibrate_gyro_bias_and_apply(swing100) -> None:
    cal = calibrate(swing100.acc, swing100.gyro, 100.0, static=slice(0, 800))
    np.testing.assert_allclose(np.degrees(cal.gyro_bias), [0.5, -0.5, 0.5], atol=0.03)
    _, g = cal.apply(swing100.acc, swing100.gyro)
    assert np.abs(np.degrees(g[:800].mean(axis=0))).max() < 1e-9
    with pytest.raises(ValueError, match="acc_scale"):
        calibrate(swing100.acc, swing100.gyro, 100.0, acc_scale=[1.0, 0.0, 1.0])


def test_bad_input_is_named() -> None:
    acc = np.zeros((100, 3))
    with pytest.raises(ValueError, match="acc"):
        estimate_orientation(np.zeros((100, 2)), acc, 100.0)
    with pytest.raises(ValueError, match="gyro"):
        estimate_orientation(acc + [0, 0, 9.8], np.zeros((99, 3)), 100.0)
    with pytest.raises(ValueError, match="method"):
        estimate_orientation(acc + [0, 0, 9.8], acc, 100.0, method="kalman")
    with pytest.raises(ValueError, match="rate"):
        estimate_orientation(acc + [0, 0, 9.8], acc, -1.0)
    bad = acc.copy()
    bad[17, 1] = np.nan
    with pytest.raises(ValueError, match="sample 17"):
        estimate_orientation(bad, acc, 100.0)
    with pytest.raises(ValueError, match="grip_offset"):
        estimate_orientation(acc + [0, 0, 9.8], acc, 100.0, grip_offset=[0, 0])


def test_compiled_filtfilt_matches_scipy() -> None:
    from scipy.signal import butter, sosfiltfilt
    from xcski.engines.poles.filtering import filtfilt_sos, lowpass_slow

    rng = np.random.default_rng(0)
    x = np.cumsum(rng.standard_normal((5000, 3)), axis=0)
    for order, wn in ((1, 0.02), (2, 0.05), (4, 0.3)):
        sos = butter(order, wn, output="sos")
        for padtype, padlen in (
            ("odd", None),
            ("even", 400),
            ("odd", 0),
            ("even", 4999),
        ):
            ref = sosfiltfilt(sos, x, axis=0, padtype=padtype, padlen=padlen)
            np.testing.assert_allclose(filtfilt_sos(sos, x, padlen=padlen, padtype=padtype), ref, atol=1e-9)
            # in place (the pipeline filters its own buffers so) and on a strided single column
            y = x.copy()
            filtfilt_sos(sos, y, padlen=padlen, padtype=padtype, out=y)
            np.testing.assert_allclose(y, ref, atol=1e-9)
            col = filtfilt_sos(sos, x[:, 1], padlen=padlen, padtype=padtype)
            np.testing.assert_allclose(col, ref[:, 1], atol=1e-9)
    # the decimated slow low-pass agrees with full-rate filtering away from the edges
    rate = 1000.0
    t = np.arange(0, 60, 1 / rate)
    y = np.column_stack(
        [np.sin(2 * np.pi * 0.01 * t), np.cos(2 * np.pi * 0.03 * t)]
    ) + 0.1 * rng.standard_normal((t.size, 2))
    full = sosfiltfilt(
        butter(2, 0.05 / (rate / 2), output="sos"),
        y,
        axis=0,
        padtype="even",
        padlen=9000,
    )
    fast = lowpass_slow(y, rate, 0.05, padtime=9.0)
    mid = slice(10_000, 50_000)
    np.testing.assert_allclose(fast[mid], full[mid], atol=2e-3)


def test_pendulum_prediction_matches_closed_form_swing() -> None:
    from xcski.engines.poles import pendulum_acceleration, tip_residual

    s = pendulum_swing(rate=1000.0, noise=False, gyro_bias_dps=(0.0, 0.0, 0.0), duration=20.0)
    a_pred, _ = pendulum_acceleration(s.gyro, 1000.0, s.grip_offset, cutoff=None)
    # eq. 5.3 about the fixed tip: tangential Lθ̈ along x, centripetal −Lθ̇² along z (sensor axes)
    # (Lθ̈ from the closed-form specific force f_x = Lθ̈ − g sinθ; central differences are O(dt²) off)
    L, th1 = 1.5, s.gyro[:, 1]
    mid = slice(5, -5)
    np.testing.assert_allclose(a_pred[mid, 0], (s.acc[:, 0] + 9.80665 * np.sin(s.pitch))[mid], atol=2e-3)
    np.testing.assert_allclose(a_pred[:, 2], -L * th1**2, atol=1e-9)
    up = np.column_stack([-np.sin(s.pitch), np.zeros_like(s.pitch), np.cos(s.pitch)])
    assert np.max(tip_residual(s.acc, up, a_pred)[mid]) < 0.01  # tip planted: nothing left over
    assert np.max(tip_residual(s.acc, None, a_pred)[mid]) < 0.01


def test_prominent_peaks_equal_scipy_find_peaks() -> None:
    """The height shortcut (x[p] ≥ min(x) + prominence) must return exactly scipy's peaks."""
    from scipy.signal import find_peaks
    from xcski.engines.poles.filtering import prominent_peaks

    rng = np.random.default_rng(4)
    x = 9.81 + 0.3 * rng.standard_normal(200_000)
    hits = rng.choice(x.size - 50, 400, replace=False)
    for k, amp in zip(hits, rng.uniform(5.0, 60.0, hits.size), strict=True):
        x[k : k + 20] += amp * np.exp(-np.arange(20) / 4.0)  # impacts of many sizes, some close together
    for prom, dist, wlen in (
        (14.7, 50, 151),
        (40.0, 200, 151),
        (0.5, None, None),
        (3.0, 5, None),
    ):
        ref, _ = find_peaks(x, prominence=prom, distance=dist, wlen=wlen)
        np.testing.assert_array_equal(prominent_peaks(x, prom, distance=dist, wlen=wlen), ref)
