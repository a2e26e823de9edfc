"""Energy budget (issue 21 item 5), hand-over impulses and the vertical support balance (item 4)."""

from __future__ import annotations

import numpy as np
import pytest
from xcski.engines.simulation import build_setup, simulate, sweep, what_if_context


@pytest.mark.parametrize("model", [1, 2])
def test_the_energy_budget_closes_and_names_every_term(model: int) -> None:
    res = simulate(model=model, preset="thesis", strokes=30)
    eb = res.summary()["energy_budget"]
    work = eb["work"]
    assert set(work) == {"push", "friction", "drag", "gravity", "drivers"}
    # E1: ΔT within the strokes = Σ work, ΔT of the run adds the hand-over jumps; λ comes from the DAE
    # solve and T from the states, so the closure checks both
    assert abs(eb["relative_residual"]) < 1e-4
    assert eb["kinetic_change"] == pytest.approx(
        sum(work.values()) + eb["handover_kinetic"], abs=1e-3 * abs(work["push"])
    )
    assert eb["potential_change"] == pytest.approx(-work["gravity"] + eb["handover_potential"], rel=1e-6)
    assert work["push"] > 0 and work["friction"] < 0 and work["drag"] < 0
    # the thesis's z(t) rises 0.14 m per stroke: the drivers lift the model (gravity does negative work)
    assert work["gravity"] < 0 and work["drivers"] > 0


@pytest.mark.parametrize("model", [1, 2])
def test_vertical_support_over_whole_strokes_balances_the_supported_weight(model: int) -> None:
    res = simulate(model=model, preset="thesis", strokes=30)
    sb = res.summary()["support_balance"]
    assert sb["mean_vertical_support"] == pytest.approx(sb["supported_weight"], rel=0.03)
    # the hand-over impulse is what the new stance ski absorbs: the leg's momentum change across it
    m = res.masses
    J = np.array(res.extra["handover_impulse"])
    k = int(np.flatnonzero(res.stroke_index == 1)[0])
    assert J.shape == (30, 3)
    dz = m[1] * (res.qd[k, 8] - res.qd[k - 1, 8]) + m[2] * (res.qd[k, 14] - res.qd[k - 1, 14])
    # the stored sample before the hand-over is one output step (5 ms) before it: a few N·s of slack
    assert J[1, 2] == pytest.approx(dz, abs=5.0)


def test_the_sweep_flags_variants_outside_plausible_skiing() -> None:
    ctx = what_if_context(build_setup(model=1, preset="field", strokes=2))
    rows = sweep([{"mu": 0.03}, {"mu": 0.0, "cd_a": 0.0}, {"slope_deg": 30.0}], base=ctx)
    assert rows[0]["flags"] == [] and 3.0 < rows[0]["steady_speed"] < 8.0
    assert rows[1]["steady_speed"] is None and any("steady" in f for f in rows[1]["flags"])
    assert rows[2]["flags"]
