"""Pole plant / lift against known truth and against the bouncing push-button, three-tap sync, analyze()."""

from __future__ import annotations

import json

import numpy as np
import pytest
from xcski.engines.poles import (
    PoleAnalysis,
    SyncError,
    agreement,
    analyze,
    detect_contacts,
    estimate_orientation,
    fit_clock,
)
from xcski.engines.poles.synthetic import pole_session

N_CYCLES = 100


@pytest.fixture(scope="module")
def session():
    return pole_session(n_cycles=N_CYCLES, seed=7)


@pytest.fixture(scope="module")
def result(session):
    s = session
    return analyze(s.grip.acc, s.grip.gyro, s.grip.rate, **s.analyze_kwargs())


def test_pendulum_events_against_truth(session, result) -> None:
    plant = agreement(result.plant_times["pendulum"], session.plant_times, "plant", "pendulum")
    lift = agreement(result.lift_times["pendulum"], session.lift_times, "lift", "pendulum")
    assert abs(plant.bias_ms) <= 3.0 and plant.sd_ms <= 5.0
    assert abs(lift.bias_ms) <= 5.0 and lift.sd_ms <= 8.0
    for a in (plant, lift):
        assert a.detection_rate >= 0.99
        assert a.false_per_100 < 1.0


def test_pendulum_events_against_the_button(session, result) -> None:
    v = result.validation
    assert v is not None and v.reference == "button"
    plant, lift = v.get("pendulum", "plant"), v.get("pendulum", "lift")
    assert plant.n_reference == N_CYCLES and lift.n_reference == N_CYCLES
    # a 100-Hz logger alone contributes period/√12 = 2.9 ms of SD; the limits hold even so
    assert abs(plant.bias_ms) <= 3.0 and plant.sd_ms <= 5.0
    assert abs(lift.bias_ms) <= 5.0 and lift.sd_ms <= 8.0
    assert plant.detection_rate >= 0.99 and lift.detection_rate >= 0.99
    assert plant.false_per_100 < 1.0 and lift.false_per_100 < 1.0
    # Bland–Altman limits are bias ± 1.96 SD
    assert plant.loa_upper_ms == pytest.approx(plant.bias_ms + 1.96 * plant.sd_ms)
    assert plant.sd_ms >= 0.8 * 10.0 / np.sqrt(12.0)  # cannot beat the logger's quantisation


def test_spurious_body_hits_are_rejected(session, result) -> None:
    c = result.contacts["pendulum"]
    assert session.spurious_times.size >= 5
    for ts in session.spurious_times:
        assert np.min(np.abs(c.rejected_times - ts)) < 0.005
        assert np.min(np.abs(result.plant_times["pendulum"] - ts)) > 0.05


def test_velocity_ratio_with_the_tip_on_its_own_clock_equals_resampling_first(session, result) -> None:
    """analyze interpolates the tip accelerometer inside hypothesis 1; resampling it onto the grip samples
    beforehand (sync.resample, np.interp) must give the same lifts and criterion."""
    from xcski.engines.poles import resample

    s, clock = session, result.sync["tip"]
    kw = dict(method="velocity_ratio", orientation=result.orientation, tip_offset=s.tip.offset)
    args = (s.grip.acc, s.grip.gyro, s.grip.rate, s.pole_length)
    pre = detect_contacts(*args, tip_acc=resample(s.tip.time, s.tip.acc, clock, s.grip.time), **kw)
    fly = detect_contacts(
        *args,
        tip_acc=s.tip.acc,
        tip_time=clock.to_reference(s.tip.time),
        grip_time=s.grip.time,
        **kw,
    )
    assert np.isfinite(pre.lift_times).sum() >= 0.9 * N_CYCLES
    np.testing.assert_array_equal(np.isfinite(fly.lift_times), np.isfinite(pre.lift_times))
    np.testing.assert_allclose(fly.lift_times, pre.lift_times, atol=1e-9)
    np.testing.assert_allclose(fly.criterion, pre.criterion, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(result.contacts["velocity_ratio"].lift_times, fly.lift_times, atol=1e-9)
    # repeated tip time stamps (a real logger's ms rounding) fall back to np.interp instead of failing
    dup = clock.to_reference(s.tip.time).copy()
    dup[1000:1003] = dup[1000]
    rep = detect_contacts(*args, tip_acc=s.tip.acc, tip_time=dup, grip_time=s.grip.time, **kw)
    assert np.isfinite(rep.lift_times).sum() == np.isfinite(pre.lift_times).sum()


def test_literature_methods_are_worse_and_fasel_lifts_late(session, result) -> None:
    truth_lift = session.lift_times
    ours = agreement(result.lift_times["pendulum"], truth_lift, "lift", "pendulum", tolerance=0.2)
    fasel = agreement(result.lift_times["fasel"], truth_lift, "lift", "fasel", tolerance=0.2)
    myk = agreement(result.lift_times["myklebust"], truth_lift, "lift", "myklebust", tolerance=0.2)
    ratio = agreement(
        result.lift_times["velocity_ratio"],
        truth_lift,
        "lift",
        "velocity_ratio",
        tolerance=0.2,
    )
    # thesis §5.6: the contact is lost before the peak at the end of the contact phase that Fasel uses
    assert fasel.bias_ms > 5.0
    # thesis §5.7: the acceleration hypothesis beats the literature methods and the velocity ratio
    for other in (fasel, myk, ratio):
        assert ours.mean_abs_ms < other.mean_abs_ms
    for m in ("fasel", "myklebust", "velocity_ratio"):
        assert agreement(result.plant_times[m], session.plant_times, "plant", m).detection_rate >= 0.99


def test_three_tap_sync_recovers_offset_and_drift(session, result) -> None:
    tip, button = result.sync["tip"], result.sync["button"]
    # IMU-to-IMU at 1 kHz: residual ≤ 1 ms, clock model close to the true one
    assert tip.residual_rms <= 1e-3
    assert tip.alpha == pytest.approx(session.tip.clock.alpha, abs=5e-6)
    assert tip.beta == pytest.approx(session.tip.clock.beta, abs=5e-4)
    # a 100-Hz button cannot do better than its quantisation: RMS of 6 residuals of a 2-parameter fit of
    # uniform ±5 ms errors is about period/√12·√(4/6) = 2.4 ms; allow 2× for bounce
    assert button.residual_rms <= 2 * 0.01 / np.sqrt(12) * np.sqrt(4 / 6)
    assert button.alpha == pytest.approx(session.button_clock.alpha, abs=1.5e-4)


def test_sync_residual_with_a_1khz_button() -> None:
    bounce, period = 0.002, 0.001
    s = pole_session(n_cycles=6, button_rate=1.0 / period, bounce=bounce, button_stable=3, seed=3)
    r = analyze(
        s.grip.acc,
        s.grip.gyro,
        s.grip.rate,
        pole_length=s.pole_length,
        button_time=s.button_time,
        button_state=s.button_state,
        button_stable=3,
        methods=("pendulum",),
    )
    # a 1-kHz logger is limited by its switch, not its clock: the stable run starts after the last bounce
    # (≈ uniform over the bounce time) plus ±½ sample; RMS of 6 residuals of a 2-parameter fit
    expected = np.sqrt(4 / 6) * np.sqrt(bounce**2 / 12 + period**2 / 12)
    assert r.sync["button"].residual_rms <= 2 * expected
    assert expected < 1e-3  # i.e. millisecond sync is within reach of a ≥ 1-kHz logger


def test_propulsive_impulse_per_cycle(session, result) -> None:
    t = session.grip.time
    truth = []
    for a, b in zip(session.plant_times[:-1], session.lift_times[:-1], strict=True):
        m = (t >= a) & (t <= b)
        truth.append(np.trapezoid(session.propulsive_force[m], t[m]))
    est = result.cycles.propulsive_impulse
    assert len(result.cycles) == N_CYCLES - 1
    np.testing.assert_allclose(est, truth, rtol=0.03)
    rows = result.cycle_rows()
    assert rows[0]["cycle"] == 1 and "pitch_plant_deg" in rows[0]
    np.testing.assert_allclose(
        [r["contact_time_s"] for r in rows],
        session.lift_times[:-1] - session.plant_times[:-1],
        atol=0.01,
    )
    np.testing.assert_allclose(
        np.radians([r["pitch_plant_deg"] for r in rows]),
        np.interp(session.plant_times[:-1], t, session.pitch),
        atol=np.radians(0.5),
    )


def test_results_serialise(result) -> None:
    arrays = result.to_arrays()
    assert all(isinstance(v, np.ndarray) for v in arrays.values())
    assert arrays["roll"].shape == arrays["time"].shape
    text = json.dumps(result.summary())
    back = json.loads(text)
    assert back["primary_method"] == "pendulum"
    assert {r["method"] for r in back["validation"]} == {
        "pendulum",
        "velocity_ratio",
        "fasel",
        "myklebust",
    }
    json.dumps(result.cycle_rows())


def test_manual_offsets_override_taps(session) -> None:
    s = session
    n = 40_000  # the start of the session, the end taps cut off: tap sync impossible
    # issue 23: analyze never raises for a session it can read; an unsyncable tip is left out with a warning
    bare = analyze(
        s.grip.acc[:n],
        s.grip.gyro[:n],
        s.grip.rate,
        pole_length=s.pole_length,
        tip_acc=s.tip.acc[:n],
        tip_gyro=s.tip.gyro[:n],
        tip_time=s.tip.time[:n],
        methods=("pendulum", "velocity_ratio"),
        primary="velocity_ratio",
    )
    assert "tip" not in bare.sync and list(bare.contacts) == ["pendulum"] and bare.primary == "pendulum"
    assert any("tip IMU not used" in w and "taps" in w for w in bare.warnings)
    assert bare.plant_times["pendulum"].size > 10 and len(bare.cycles) > 10
    r = analyze(
        s.grip.acc[:n],
        s.grip.gyro[:n],
        s.grip.rate,
        pole_length=s.pole_length,
        tip_acc=s.tip.acc[:n],
        tip_gyro=s.tip.gyro[:n],
        tip_time=s.tip.time[:n],
        manual_offsets={"tip": (s.tip.clock.beta, s.tip.clock.alpha)},
        sync=True,
        methods=("pendulum", "velocity_ratio"),
    )
    assert r.sync["tip"].manual
    assert r.plant_times["velocity_ratio"].size > 10


def test_fit_clock_closed_form() -> None:
    ts = np.array([1.0, 1.5, 2.1, 100.0, 100.6, 101.1])
    alpha, beta = 1.0 + 250e-6, -3.25
    c = fit_clock(ts, alpha * ts + beta)
    assert c.alpha == pytest.approx(alpha, rel=1e-12) and c.beta == pytest.approx(beta, abs=1e-9)
    assert c.residual_rms < 1e-9 and c.drift_ppm == pytest.approx(250.0, rel=1e-6)
    with pytest.raises(SyncError):
        fit_clock(ts, ts[:5])


def test_detect_contacts_rejects_bad_input(session) -> None:
    g = session.grip
    with pytest.raises(ValueError, match="pole_length"):
        detect_contacts(g.acc[:2000], g.gyro[:2000], g.rate, pole_length=12.0)
    with pytest.raises(ValueError, match="method"):
        detect_contacts(g.acc[:2000], g.gyro[:2000], g.rate, 1.4, method="magic")
    o = estimate_orientation(g.acc[:3000], g.gyro[:3000], g.rate)
    with pytest.raises(ValueError, match="velocity_ratio needs"):
        detect_contacts(
            g.acc[:3000],
            g.gyro[:3000],
            g.rate,
            1.4,
            method="velocity_ratio",
            orientation=o,
        )


def test_lab_calibration_is_applied_before_the_pipeline() -> None:
    from xcski.engines.poles import calibrate

    s = pole_session(n_cycles=8, rate=500.0, seed=12)
    scale, bias = np.array([1.03, 0.97, 1.02]), np.array([0.3, -0.2, 0.4])
    raw_acc = s.grip.acc * scale + bias  # a miscalibrated accelerometer: raw = true·scale + bias
    cal = calibrate(
        raw_acc,
        s.grip.gyro,
        500.0,
        static=slice(0, 2000),
        acc_bias=bias,
        acc_scale=scale,
    )
    kw = dict(pole_length=s.pole_length, methods=("pendulum",))
    good = analyze(s.grip.acc, s.grip.gyro, 500.0, **kw)
    fixed = analyze(raw_acc, s.grip.gyro, 500.0, grip_calibration=cal, **kw)
    broken = analyze(raw_acc, s.grip.gyro, 500.0, **kw)
    np.testing.assert_allclose(fixed.plant_times["pendulum"], good.plant_times["pendulum"], atol=5e-4)
    # cal also removes the still-period gyro bias; the pipeline then finds ≈ 0 residual bias at each rest

    def err(r: PoleAnalysis) -> float:
        return float(np.degrees(np.sqrt(np.mean((r.orientation.pitch - s.pitch) ** 2))))

    assert err(fixed) < 0.3 < err(broken)


def test_still_recording_has_no_taps_events_or_cycles() -> None:
    rng = np.random.default_rng(0)
    n = 2000
    acc = np.tile([0.0, 0.0, 9.81], (n, 1)) + 0.01 * rng.standard_normal((n, 3))
    gyr = 0.001 * rng.standard_normal((n, 3))
    r = analyze(acc, gyr, 100.0, pole_length=1.4)
    assert r.grip_taps is None and r.window == (0.0, (n - 1) / 100.0)
    assert all(v.size == 0 for v in r.plant_times.values())
    assert len(r.cycles) == 0 and r.cycle_rows() == [] and r.validation is None
    json.dumps(r.summary())
