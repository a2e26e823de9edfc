"""The cyclic steady state (issue 21): closed forms, two starts, run length, effort assumptions, rest."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy.optimize import brentq
from xcski.engines.simulation import (
    build_setup,
    simulate,
    steady_state,
    what_if,
    what_if_context,
)
from xcski.engines.simulation.laws import LAW_WIDTH, law_constant
from xcski.engines.simulation.reduced import _apply_changes
from xcski.engines.simulation.steady import build_cycle, periodic_orbit, run_cycle

FORCE, POWER = "same_force_profile", "same_power"


def _constant_push_setup(push: float):  # noqa: ANN202
    # a rigid leg (every law constant), straight ahead on flat z(s): no lateral or vertical motion, so
    # eq. (1) is m s̈ = F − μ N − ½ ρ cdA ṡ² exactly
    setup = build_setup(
        model=1,
        preset="field",
        strokes=2,
        overrides={
            "skating_angle_deg": 0.0,
            "roll_range_deg": [0.0, 0.0],
            "pitch_range_deg": [0.0, 0.0],
            "extension_range": [0.7, 0.7],
        },
    )
    laws = np.zeros((3, LAW_WIDTH))
    laws[0] = law_constant(push)
    strokes = tuple(replace(st, push_laws=laws, push_heading=0.0) for st in setup.strokes)
    return replace(setup, strokes=strokes)


def test_constant_push_matches_the_closed_form_steady_speed() -> None:
    F = 45.0
    setup = _constant_push_setup(F)
    p = setup.params
    m = setup.total_mass
    mu_n = p["mu"] * m * p["g"]  # N = body weight incl. ski (eq. 2.23)
    k = 0.5 * p["rho"] * p["cd"] * p["frontal_area"]
    v_inf = np.sqrt((F - mu_n) / k)
    ss = steady_state(setup)
    assert ss[FORCE]["mean_speed"] == pytest.approx(v_inf, rel=1e-7)
    assert ss[FORCE]["mean_push_power"] == pytest.approx(F * v_inf, rel=1e-7)
    # from the recorded start v0 < v∞: v(t) = v∞ tanh(t/τ + atanh(v0/v∞)), τ = m/(k v∞)
    v0 = p["v0"]
    tau = m / (k * v_inf)
    t95 = tau * (np.arctanh((v_inf - 0.05 * (v_inf - v0)) / v_inf) - np.arctanh(v0 / v_inf))
    assert ss[FORCE]["time_to_95"] == pytest.approx(t95, abs=2 * p["stroke_time"])
    # same propulsive power with 20 % more friction: (1.2 μN + k v²) v = F v∞, push scaled accordingly
    changed = steady_state(setup, mu=1.2 * p["mu"])
    v_p = brentq(lambda v: (1.2 * mu_n + k * v * v) * v - F * v_inf, 0.1, 50.0)
    assert changed[POWER]["mean_speed"] == pytest.approx(v_p, rel=1e-6)
    assert changed[POWER]["push_scale"] == pytest.approx((1.2 * mu_n + k * v_p**2) / F, rel=1e-6)
    assert changed[FORCE]["mean_speed"] == pytest.approx(np.sqrt((F - 1.2 * mu_n) / k), rel=1e-7)


def test_a_push_weaker_than_friction_has_no_forward_steady_state() -> None:
    setup = _constant_push_setup(10.0)  # μ N ≈ 24 N
    ss = steady_state(setup)
    assert ss[FORCE]["mean_speed"] is None and "friction" in ss[FORCE]["note"]


@pytest.mark.parametrize("model", [1, 2])
def test_two_starts_reach_the_same_cycle_and_the_full_model_repeats_it(model: int) -> None:
    ctx = what_if_context(build_setup(model=model, preset="field", strokes=2))
    params, masses, scal = _apply_changes(ctx.setup, {"mu": 0.04})
    c = build_cycle(ctx, params, masses, scal)
    orbit = periodic_orbit(c)
    assert orbit is not None
    # a long plain run (about 20 min of skiing, many time constants) from a slow and a fast start
    n = 2 * int(1200 / (2 * params["stroke_time"]))
    slow = run_cycle(c, 1.0, n)[0]
    fast = run_cycle(c, 9.0, n)[0]
    assert slow[-1] == pytest.approx(fast[-1], abs=1e-5)
    assert slow[-1] == pytest.approx(orbit.start_speed, abs=1e-5)
    # the full 18-coordinate model started on the orbit comes back to it after one left + right cycle
    full = simulate(model=model, preset="field", strokes=3, overrides={"mu": 0.04, "v0": orbit.start_speed})
    k2 = int(np.flatnonzero(full.stroke_index == 2)[0])
    speed = np.linalg.norm(full.qd[k2, 0:3])
    assert speed == pytest.approx(orbit.start_speed, rel=1e-6)
    first_cycle = np.arange(full.t.size) <= k2  # X momentum, hence v_com,x, is continuous at hand-overs
    vcom_x = full.qd[first_cycle][:, [0, 6, 12]] @ full.masses / full.masses.sum()
    mean = np.trapezoid(vcom_x, full.t[first_cycle]) / (2 * params["stroke_time"])
    assert mean == pytest.approx(orbit.mean_speed, rel=1e-4)


@pytest.mark.parametrize("model", [1, 2])
def test_steady_answers_do_not_depend_on_the_run_length(model: int) -> None:
    short = what_if_context(build_setup(model=model, preset="field", strokes=10))
    long = what_if_context(build_setup(model=model, preset="field", strokes=40))
    mu = 1.2 * short.setup.params["mu"]
    a, b = steady_state(short, mu=mu), steady_state(long, mu=mu)
    for effort in (FORCE, POWER):
        assert a[effort]["mean_speed"] == pytest.approx(b[effort]["mean_speed"], rel=5e-3)
    # the transient mean speeds of the two runs do differ (issue 21: −3 % at 10 vs −21 % at 90 strokes)
    t_short = what_if(short, full_outputs=False, mu=mu).mean_speed
    t_long = what_if(long, full_outputs=False, mu=mu).mean_speed
    assert abs(t_short - t_long) / t_long > 5e-3


@pytest.mark.parametrize("model", [1, 2])
def test_same_power_answer_is_near_the_fixed_power_estimate(model: int) -> None:
    ctx = what_if_context(build_setup(model=model, preset="field", strokes=2))
    p = ctx.setup.params
    base = steady_state(ctx)[POWER]["mean_speed"]
    changed = steady_state(ctx, mu=1.2 * p["mu"])
    # fixed-power estimate: friction and drag take the same power, (μ N + k v²) v = const
    mu_n = p["mu"] * ctx.setup.total_mass * p["g"]
    k = 0.5 * p["rho"] * p["cd"] * p["frontal_area"]
    power = (mu_n + k * base**2) * base
    v_est = brentq(lambda v: (1.2 * mu_n + k * v * v) * v - power, 0.1, 50.0)
    est, got = v_est / base - 1.0, changed[POWER]["mean_speed"] / base - 1.0
    assert got < 0 and abs(got - est) <= 0.35 * abs(est)
    # holding the force curve instead, the extra friction comes straight off the net push: far slower
    assert changed[FORCE]["mean_speed"] < changed[POWER]["mean_speed"]
    assert changed[POWER]["push_scale"] > 1.0


@pytest.mark.parametrize("model", [1, 2])
def test_a_run_from_rest_accelerates_towards_the_same_steady_state(model: int) -> None:
    rest = simulate(model=model, preset="thesis", strokes=30, overrides={"v0": 0.0})
    moving = build_setup(model=model, preset="thesis", strokes=30)
    assert rest.mean_speed > 0 and rest.extra["warnings"] == []
    starts = [
        np.linalg.norm(rest.qd[np.flatnonzero(rest.stroke_index == k)[0], 0:3]) for k in range(0, 30, 2)
    ]
    assert np.all(np.diff(starts) > 0)  # speeding up, cycle after cycle
    ss_rest, ss_moving = steady_state(rest), steady_state(moving)
    assert ss_rest[FORCE]["mean_speed"] == pytest.approx(ss_moving[FORCE]["mean_speed"], rel=1e-9)
    t95 = ss_rest[FORCE]["time_to_95"]
    # after 30 strokes from rest the skier is not there yet, so the 95 % time is longer than the run
    assert t95 is not None and t95 > rest.t[-1]
    assert starts[-1] < ss_rest[FORCE]["start_speed"]
