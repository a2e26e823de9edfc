"""Pole events on snow (issue 23): soft tip stops, gentle lifts, slow and fast cycles, 100 and 200 Hz.

The grid is every corner of the conditions a coach records in — cycle rate 0.5 and 1.5 Hz, contact 25 and
60 % of the cycle, the tip stopping over τ0 = 10 and 30 ms (the deceleration pulse's peak time), lifts
whose tip acceleration takes 30 and 60 ms to reach 1 g — at 100 and 200 Hz. The truth is the generator's
touch-down and lift instants (exact kinematics, synthetic.pole_session).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
import pytest
from xcski.engines.poles import (
    CONTACT_METHODS,
    agreement,
    analyze,
    detect_contacts,
    estimate_orientation,
    manual_clock,
    resample,
)
from xcski.engines.poles.contacts import contact_inputs
from xcski.engines.poles.synthetic import pole_session

RATES = (100.0, 200.0)
STOPS = (0.01, 0.03)
LIFTS = (0.03, 0.06)
CYCLE_HZ = (0.5, 1.5)
CONTACT = (0.25, 0.6)
N_CYCLES = 20


@dataclass
class Point:
    rate: float
    stop: float
    lift: float
    cycle_hz: float
    contact: float
    plant: dict[str, np.ndarray]  # method → detected − true (ms), matched events only
    lift_err: dict[str, np.ndarray]
    plant_found: dict[str, float]
    lift_found: dict[str, float]

    def label(self) -> str:
        return (
            f"{self.rate:.0f} Hz, stop {self.stop * 1e3:.0f} ms, lift {self.lift * 1e3:.0f} ms, "
            f"{self.cycle_hz} Hz cycles, {self.contact:.0%} contact"
        )


def _point(rate: float, stop: float, lift: float, cycle_hz: float, contact: float, seed: int) -> Point:
    s = pole_session(
        n_cycles=N_CYCLES,
        rate=rate,
        impact_time=stop,
        lift_time=lift,
        cycle_time=1.0 / cycle_hz,
        contact_fraction=contact,
        seed=seed,
    )
    g = s.grip
    o = estimate_orientation(g.acc, g.gyro, rate, grip_offset=g.offset)
    prepared = contact_inputs(g.acc, g.gyro, rate, g.offset, o)
    tip = resample(s.tip.time, s.tip.acc, manual_clock(s.tip.clock.beta, s.tip.clock.alpha), g.time)
    t0, t1 = s.info["skiing"]
    out = Point(rate, stop, lift, cycle_hz, contact, {}, {}, {}, {})
    for m in CONTACT_METHODS:
        c = detect_contacts(
            g.acc,
            g.gyro,
            rate,
            s.pole_length,
            method=m,
            orientation=o,
            prepared=prepared,
            tip_acc=tip if m == "velocity_ratio" else None,
            tip_offset=s.tip.offset,
        )
        keep = (c.plant_times > t0 - 0.2) & (c.plant_times < t1)  # the sync taps are not poling
        p = agreement(c.plant_times[keep], s.plant_times, "plant", m)
        q = agreement(c.lift_times[keep], s.lift_times, "lift", m)
        out.plant[m], out.lift_err[m] = p.differences_ms, q.differences_ms
        out.plant_found[m], out.lift_found[m] = p.detection_rate, q.detection_rate
    return out


@pytest.fixture(scope="module")
def grid() -> list[Point]:
    pts = []
    for i, (rate, stop, lift, hz, cf) in enumerate(itertools.product(RATES, STOPS, LIFTS, CYCLE_HZ, CONTACT)):
        pts.append(_point(rate, stop, lift, hz, cf, seed=100 + i))
    return pts


def test_the_generator_makes_soft_stops_and_gentle_lifts() -> None:
    """The conditions are what they claim: a 30-ms stop's deceleration peaks at v/τ0·e⁻¹ ≈ 0.74 g, far
    below the 1.5-g impact a hard plant gives, and a 60-ms lift's tip acceleration grows at g/60 ms."""
    hard = pole_session(n_cycles=4, rate=1000.0, seed=2, noise=False, spurious_every=0)
    soft = pole_session(n_cycles=4, rate=1000.0, seed=2, noise=False, spurious_every=0, impact_time=0.03)
    t = hard.grip.time
    k = (t > hard.plant_times[1] - 0.05) & (t < hard.plant_times[1] + 0.15)
    peak_hard = np.max(np.linalg.norm(hard.grip.acc[k], axis=1))
    peak_soft = np.max(np.linalg.norm(soft.grip.acc[k], axis=1))
    assert peak_hard > 2.5 * peak_soft
    assert soft.info["impact_time_s"] == 0.03
    with pytest.raises(ValueError, match="impact_time"):
        pole_session(n_cycles=4, impact_time=0.0)


def test_the_button_latency_left_after_tap_sync_is_release_minus_press() -> None:
    """The button closes 7 ms after the touch and opens 4 ms after the lift. Its clock is fitted on its
    own tap presses, which are 7 ms late too, so the sync absorbs the press latency: against the button
    the plants agree and the lifts lead... by 7 − 4 = 3 ms less, i.e. the lift bias exceeds the plant bias
    by the latency difference. A constant press latency is invisible after a tap sync; only the
    release − press asymmetry shows."""
    late = pole_session(n_cycles=30, rate=500.0, seed=4, button_latency=(0.007, 0.004), bounce=0.0)
    on_time = pole_session(n_cycles=30, rate=500.0, seed=4, bounce=0.0)
    bias = {}
    for name, s in (("late", late), ("on time", on_time)):
        r = analyze(s.grip.acc, s.grip.gyro, 500.0, **s.analyze_kwargs(), methods=("pendulum",))
        assert r.validation is not None
        bias[name] = (
            r.validation.get("pendulum", "plant").bias_ms,
            r.validation.get("pendulum", "lift").bias_ms,
        )
    shift = (bias["late"][1] - bias["late"][0]) - (bias["on time"][1] - bias["on time"][0])
    # 100-Hz logger: each bias carries ±period/√12/√30 ≈ 0.5 ms of quantisation noise
    assert shift == pytest.approx(7.0 - 4.0, abs=1.5)


@pytest.mark.parametrize("rate", RATES)
def test_default_method_on_snow(grid: list[Point], rate: float) -> None:
    """Issue 23 goal: the default method finds ≥ 95 % of plants and lifts at every grid point; over the
    grid (per sampling rate) |median bias| ≤ 5 ms and SD ≤ 10 ms."""
    pts = [p for p in grid if p.rate == rate]
    for p in pts:
        assert p.plant_found["pendulum"] >= 0.95, p.label()
        assert p.lift_found["pendulum"] >= 0.95, p.label()
    for errs in ([p.plant["pendulum"] for p in pts], [p.lift_err["pendulum"] for p in pts]):
        d = np.concatenate(errs)
        assert abs(np.median(d)) <= 5.0
        assert np.std(d, ddof=1) <= 10.0


def test_default_method_at_every_grid_point(grid: list[Point]) -> None:
    """Issue 23 goal at every grid point, not only pooled: ≥ 95 % of plants and lifts found, |median bias|
    ≤ 5 ms and SD ≤ 10 ms for both. Against the generator's touch-down and lift instants. Before the
    V-vertex plant and the along-the-pole lift residual the 100-Hz fast corner was at plant +7.6 ms (30-ms
    stops), one plant point had SD 17.3 ms (a stop pulse hidden behind the swing's braking, timed 73 ms
    early) and one lift point −6.1 ms."""
    for p in grid:
        for errs, found in ((p.plant["pendulum"], p.plant_found), (p.lift_err["pendulum"], p.lift_found)):
            assert found["pendulum"] >= 0.95, p.label()
            assert np.std(errs, ddof=1) <= 10.0, p.label()
            assert abs(np.median(errs)) <= 5.0, p.label()


def test_every_method_over_the_grid(grid: list[Point]) -> None:
    """Hypothesis 1 and Fasel share the default plant search, so they find the plants everywhere (Myklebust's
    jerk rule re-times them and is only compared on accuracy). Fasel's plant is
    the acceleration peak, after the touch-down (by about the stop time); Fasel's lift is the peak at the
    end of the contact, after the lift (thesis §5.6) — when a gentle lift has one at all. Over the grid the
    default method's events are closer to the truth than every literature method's."""
    for p in grid:
        for m in ("pendulum", "velocity_ratio", "fasel"):
            assert p.plant_found[m] >= 0.95, (m, p.label())
        assert np.median(p.plant["fasel"]) > 0.0, p.label()
        if p.lift_err["fasel"].size:
            assert np.median(p.lift_err["fasel"]) > 0.0, p.label()
    for rate in RATES:
        pts = [p for p in grid if p.rate == rate]

        def mean_abs(m: str, errs: str, pts: list[Point] = pts) -> float:
            return float(np.mean(np.abs(np.concatenate([getattr(p, errs)[m] for p in pts]))))

        def found(m: str, pts: list[Point] = pts) -> float:
            return float(np.mean([p.lift_found[m] for p in pts]))

        for m in ("fasel", "myklebust"):
            assert mean_abs("pendulum", "plant") < mean_abs(m, "plant"), (m, rate)
        for m in ("fasel", "myklebust", "velocity_ratio"):
            assert mean_abs("pendulum", "lift_err") < mean_abs(m, "lift_err") or found(m) < 0.95, (m, rate)


def test_analyze_without_a_usable_button_returns_angles_and_events() -> None:
    """A button that never closed, and a button log that misses its tap groups: analyze returns the angles
    and the events with a warning instead of raising (issue 23)."""
    s = pole_session(n_cycles=12, rate=200.0, seed=3, impact_time=0.02, lift_time=0.04)
    t0, t1 = s.info["skiing"]
    tb = s.button_clock.ref(s.button_time)
    skiing = (tb > t0 - 0.3) & (tb < t1)
    logs = [
        (s.button_time, np.zeros_like(s.button_state)),
        (s.button_time[skiing], s.button_state[skiing]),
    ]
    for button_time, state in logs:
        r = analyze(
            s.grip.acc,
            s.grip.gyro,
            200.0,
            pole_length=s.pole_length,
            button_time=button_time,
            button_state=state,
            methods=("pendulum", "fasel"),
        )
        assert r.validation is None and r.warnings and "button" in r.warnings[-1]
        assert r.summary()["warnings"] == r.warnings
        assert np.degrees(np.sqrt(np.mean((r.orientation.pitch - s.pitch) ** 2))) < 1.0
        found = agreement(r.plant_times["pendulum"], s.plant_times, "plant", "pendulum")
        assert found.detection_rate >= 0.95 and abs(found.bias_ms) <= 5.0


def test_a_hard_impacts_decay_is_not_taken_for_a_hidden_stop() -> None:
    """The hidden-stop rule (a rise that steepens again going back from the core) must not fire on the
    first back-steps of a hard impact's decay: 1-kHz plants were lost that way (483 cycles: 4 missed). The
    pulse below rises in one sample from a flat swing, so the touch-down is that flat sample."""
    from xcski.engines.poles.contacts import snow_events

    pulse = [50.0, 93.0, 80.0, 62.0, 46.0, 33.0, 23.0, 16.0, 10.75, 7.4, 4.85, 2.83, 2.25]
    rng = np.random.default_rng(0)
    a_up = np.concatenate([rng.normal(0.0, 0.05, 300), pulse, rng.normal(0.0, 0.05, 300)])
    qs = 300 + len(pulse) - 1  # the core starts at 2.25 m/s², three back-steps jump ×3.5 at once
    resid = np.abs(a_up)
    plant, _, peak = snow_events(
        resid, resid, resid, a_up, np.array([qs]), np.array([qs + 250]), 1000.0, 3.0, 1.0, 1.5, 250, 150
    )
    assert peak[0] == 301  # the impact's peak, not a shoulder on its decay
    assert plant[0] == pytest.approx(299.0, abs=0.5)  # the last swing sample before the one-sample rise
