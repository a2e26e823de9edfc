"""Pole force and power per plant (issue 23 item 5) against a pole whose force and angle are closed-form.

The pole: per contact of length T the axial force is a half-sine F(τ) = F₀·sin(πτ/T), the pitch rises
linearly θ(τ) = θ₀ + bτ (8° → 42°) at a constant roll φ₀. The propulsive force is F·sinθ·cosφ₀, so
(product to sum, ω = π/T)

    J = F₀·cosφ₀·½·[(sin((ω − b)T − θ₀) + sin θ₀)/(ω − b) − (sin((ω + b)T + θ₀) − sin θ₀)/(ω + b)],

the axial impulse is 2F₀T/π, the mean axial force 2F₀/π, its peak F₀; the propulsive peak is where
d/dτ[sin(ωτ)·sin(θ₀ + bτ)] = ω·cos(ωτ)·sin(θ₀ + bτ) + b·sin(ωτ)·cos(θ₀ + bτ) = 0 (a root found by
bisection on that closed-form derivative); with a speed v the contact-mean power is v·J/T and the
cycle-mean power v·J/T_cycle.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq
from xcski.engines.poles import analyze, synthetic
from xcski.engines.poles.cycles import cycle_table, propulsive_force
from xcski.engines.poles.force import force_taps, plant_forces, xcorr_offset

F0 = 180.0
T_CONTACT = 0.48
T_CYCLE = 1.2
THETA0 = math.radians(8.0)
THETA1 = math.radians(42.0)
PHI0 = math.radians(6.0)
SPEED = 4.5


def closed_form() -> dict[str, float]:
    w, b, T = math.pi / T_CONTACT, (THETA1 - THETA0) / T_CONTACT, T_CONTACT
    J = (
        F0
        * math.cos(PHI0)
        * 0.5
        * (
            (math.sin((w - b) * T - THETA0) + math.sin(THETA0)) / (w - b)
            - (math.sin((w + b) * T + THETA0) - math.sin(THETA0)) / (w + b)
        )
    )
    tau = brentq(
        lambda x: w * math.cos(w * x) * math.sin(THETA0 + b * x)
        + b * math.sin(w * x) * math.cos(THETA0 + b * x),
        0.3 * T,
        T,
    )
    peak = F0 * math.cos(PHI0) * math.sin(w * tau) * math.sin(THETA0 + b * tau)
    return {
        "impulse": J,
        "mean": J / T,
        "peak": peak,
        "axial_impulse": 2 * F0 * T / math.pi,
        "axial_mean": 2 * F0 / math.pi,
        "axial_peak": F0,
        "power_contact": SPEED * J / T,
        "power_peak": SPEED * peak,
        "power_cycle": SPEED * J / T_CYCLE,
    }


def closed_form_pole(rate: float, n_cycles: int = 5, t0: float = 0.37) -> dict[str, np.ndarray]:
    """Samples of the closed-form pole: time, axial force, roll, pitch, plant and lift times."""
    t = np.arange(0.0, t0 + (n_cycles + 1) * T_CYCLE, 1.0 / rate)
    plants = t0 + T_CYCLE * np.arange(n_cycles + 1)
    lifts = plants + T_CONTACT
    k = np.clip(np.searchsorted(plants, t, "right") - 1, 0, plants.size - 1)
    tau = t - plants[k]
    inside = (tau >= 0) & (tau <= T_CONTACT)
    force = np.where(inside, F0 * np.sin(np.pi * np.clip(tau, 0, T_CONTACT) / T_CONTACT), 0.0)
    # pitch 8° → 42° linearly over the contact, back linearly over the swing (continuous)
    swing = np.clip((tau - T_CONTACT) / (T_CYCLE - T_CONTACT), 0.0, 1.0)
    pitch = np.where(
        inside,
        THETA0 + (THETA1 - THETA0) * np.clip(tau, 0, T_CONTACT) / T_CONTACT,
        THETA1 - (THETA1 - THETA0) * swing,
    )
    return {
        "t": t,
        "force": force,
        "roll": np.full(t.size, PHI0),
        "pitch": pitch,
        "plants": plants,
        "lifts": lifts,
    }


@pytest.mark.parametrize("rate", [100.0, 1000.0])
def test_plant_forces_match_the_closed_form(rate: float) -> None:
    p = closed_form_pole(rate)
    want = closed_form()
    prop = propulsive_force(p["force"], p["roll"], p["pitch"])
    got = plant_forces(p["t"], p["force"], prop, p["plants"], p["lifts"], speed=SPEED)
    # trapezoid error of a half-sine: (dt²/12)·ω² relative (ω = π/T): 3.6e-4 at 100 Hz, 3.6e-6 at 1 kHz;
    # the sampled peak misses the true one by at most the curvature over half a sample
    rel = 5e-4 if rate == 100.0 else 5e-6
    peak_rel = 2e-3 if rate == 100.0 else 2e-5
    assert got.impulse == pytest.approx(np.full(p["plants"].size, want["impulse"]), rel=rel)
    assert got.force_mean == pytest.approx(np.full(p["plants"].size, want["mean"]), rel=rel)
    assert got.force_peak == pytest.approx(np.full(p["plants"].size, want["peak"]), rel=peak_rel)
    assert got.axial_impulse == pytest.approx(np.full(p["plants"].size, want["axial_impulse"]), rel=rel)
    assert got.axial_mean == pytest.approx(np.full(p["plants"].size, want["axial_mean"]), rel=rel)
    assert got.axial_peak == pytest.approx(np.full(p["plants"].size, F0), rel=peak_rel)
    assert got.power_mean == pytest.approx(np.full(p["plants"].size, want["power_contact"]), rel=rel)
    assert got.power_peak == pytest.approx(np.full(p["plants"].size, want["power_peak"]), rel=peak_rel)
    # a per-sample speed gives the same power as the number; no speed, no power
    again = plant_forces(
        p["t"],
        p["force"],
        prop,
        p["plants"],
        p["lifts"],
        speed=np.full(p["t"].size, SPEED),
    )
    assert again.power_mean == pytest.approx(got.power_mean, rel=1e-12)
    assert np.isnan(plant_forces(p["t"], p["force"], prop, p["plants"], p["lifts"]).power_mean).all()


def test_cycle_table_reports_force_and_power_per_cycle() -> None:
    p = closed_form_pole(1000.0)
    want = closed_form()
    prop = propulsive_force(p["force"], p["roll"], p["pitch"])
    table = cycle_table(p["t"], p["plants"], p["lifts"], p["roll"], p["pitch"], prop, p["force"], SPEED)
    rows = table.rows()
    assert len(rows) == p["plants"].size - 1
    for r in rows:
        assert r["cycle_rate_per_min"] == pytest.approx(60.0 / T_CYCLE, rel=1e-9)
        assert r["contact_share_pct"] == pytest.approx(100 * T_CONTACT / T_CYCLE, rel=1e-9)
        assert r["propulsive_impulse_Ns"] == pytest.approx(want["impulse"], rel=1e-5)
        assert r["propulsive_force_mean_N"] == pytest.approx(want["mean"], rel=1e-5)
        assert r["axial_force_peak_N"] == pytest.approx(F0, rel=1e-5)
        assert r["power_cycle_mean_W"] == pytest.approx(want["power_cycle"], rel=1e-5)
        assert r["pitch_plant_deg"] == pytest.approx(8.0, abs=1e-9)
        assert r["pitch_lift_deg"] == pytest.approx(42.0, abs=1e-9)
    # a lift outside the force samples, or NaN force, is NaN — not a number from half a contact
    cut = plant_forces(p["t"][:1000], p["force"][:1000], prop[:1000], p["plants"], p["lifts"])
    assert np.isfinite(cut.impulse[0]) and np.isnan(cut.impulse[1:]).all()


@pytest.fixture(scope="module")
def session():
    return synthetic.pole_session(n_cycles=24, rate=500.0, seed=5)


def _truth_impulses(s) -> np.ndarray:
    t = s.grip.time
    out = []
    for tp, tl in zip(s.plant_times, s.lift_times, strict=True):
        m = (t >= tp) & (t <= tl)
        out.append(np.trapezoid(s.propulsive_force[m], t[m]))
    return np.asarray(out)


@pytest.mark.parametrize("taps", [True, False])
def test_force_handle_on_its_own_clock_is_synchronised(session, taps: bool) -> None:
    s = session
    handle = synthetic.force_handle(s, rate=400.0, clock=(1.0 + 120e-6, 2.35), taps=taps)
    if taps:
        ft = force_taps(handle.time, handle.force, handle.rate)
        assert np.abs(handle.clock.ref(ft) - s.tap_times).max() < 2e-3
    kw = s.analyze_kwargs()
    kw.update(force=handle.force, force_time=handle.time, speed=SPEED, methods=("pendulum",))
    r = analyze(s.grip.acc, s.grip.gyro, s.grip.rate, **kw)
    clk = r.sync["force"]
    mid = float(s.grip.time[s.grip.time.size // 2])
    # the handle's clock on the grip clock: taps give offset and drift; the cross-correlation an offset
    err = abs(float(clk.to_reference(handle.clock.local(np.array([mid])))[0]) - mid)
    assert err < (2e-3 if taps else 10e-3), err
    assert any("cross-correlation" in w for w in r.warnings) == (not taps)
    # per cycle impulse against the synthetic truth ∫F·(Rẑ)_x dt over the true contact
    truth = _truth_impulses(s)
    rows = r.cycle_rows()
    got = np.array([row["propulsive_impulse_Ns"] for row in rows], dtype=float)
    plant = np.array([row["plant_time_s"] for row in rows])
    k = np.abs(plant[:, None] - s.plant_times[None, :]).argmin(axis=1)
    ok = np.isfinite(got)
    assert ok.sum() >= 0.9 * len(rows)
    assert np.median(np.abs(got[ok] / truth[k][ok] - 1)) < 0.02
    power = np.array([row["power_contact_mean_W"] for row in rows], dtype=float)
    mean = np.array([row["propulsive_force_mean_N"] for row in rows], dtype=float)
    assert power[ok] == pytest.approx(SPEED * mean[ok], rel=1e-9)


def test_xcorr_offset_finds_a_known_shift() -> None:
    rng = np.random.default_rng(2)
    t = np.arange(0, 60, 0.002)
    x = np.convolve(rng.normal(size=t.size), np.ones(40) / 40, "same")
    shift = 1.2345
    fit = xcorr_offset(t, x, t - shift, x, max_lag=3.0, grid_rate=200.0)
    assert fit.beta == pytest.approx(shift, abs=1e-3)
