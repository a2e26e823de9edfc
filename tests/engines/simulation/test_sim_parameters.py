"""One parameter table, one meaning (issue 21 item 3), and the plausibility warnings (item 2)."""

from __future__ import annotations

import numpy as np
import pytest
from xcski.engines.simulation import build_setup, simulate, sweep, what_if, what_if_context
from xcski.engines.simulation.parameters import PARAMETERS, WHAT_IF_KEYS
from xcski.engines.simulation.presets import _COMMON, PRESETS
from xcski.engines.simulation.result import plausibility_warnings
from xcski.jobs.kinds.simulation import SWEEP_RANGES, Params


def test_every_preset_value_has_one_definition() -> None:
    for preset in PRESETS.values():
        for values in preset.values():
            assert set(_COMMON) | set(values) <= set(PARAMETERS)
    assert set(WHAT_IF_KEYS) == set(SWEEP_RANGES) == {"mu", "cd_a", "mass", "slope_deg", "skating_angle_deg"}
    for key, (lo, hi) in SWEEP_RANGES.items():
        assert (lo, hi) == (PARAMETERS[key].lo, PARAMETERS[key].hi)


def test_a_what_if_change_means_what_simulate_means() -> None:
    # mass once re-calibrated the synthetic push in simulate (+20 %: 0 % speed change) but not in
    # what_if (−35 %); now both act on the same push in newtons
    base = build_setup(model=1, preset="field", strokes=3)
    ctx = what_if_context(base)
    for key, value in (
        ("mass", 96.0),
        ("mu", 0.04),
        ("cd_a", 0.35),
        ("slope_deg", 1.5),
        ("skating_angle_deg", 18.0),
    ):
        quick = what_if(ctx, full_outputs=False, **{key: value})
        full = simulate(model=1, preset="field", strokes=3, overrides={key: value})
        assert quick.mean_speed == pytest.approx(full.mean_speed, abs=1e-6), key
    heavy = simulate(model=1, preset="field", strokes=3, overrides={"mass": 96.0})
    assert heavy.mean_speed < what_if(ctx, full_outputs=False).mean_speed  # same push, more mass to carry


@pytest.mark.parametrize(
    ("change", "words"),
    [
        ({"mass": 1e308}, "'mass' must be a number in [15, 250] kg"),
        ({"mu": 1e200}, "'mu' must be a non-negative number in [0, 1]"),
        ({"cd_a": 1e200}, "'cd_a' must be a non-negative number in [0, 3] m²"),
        ({"slope_deg": 2.0}, "needs terrain 'slope'"),  # on the thesis's z(t) terrain
    ],
)
def test_a_parameter_is_refused_the_same_way_everywhere(change: dict, words: str) -> None:
    ctx = what_if_context(build_setup(model=1, preset="thesis", strokes=1))
    with pytest.raises(ValueError) as a:
        simulate(model=1, preset="thesis", strokes=1, overrides=change)
    with pytest.raises(ValueError) as b:
        what_if(ctx, full_outputs=False, **change)
    with pytest.raises(ValueError) as c:
        sweep([change], base=ctx)
    with pytest.raises(ValueError) as d:
        Params.model_validate({"model": 1, "preset": "thesis", "strokes": 1, "overrides": change})
    for exc in (a, b, c, d):
        assert words in str(exc.value), str(exc.value)


def test_model_only_parameters_are_refused_on_the_other_model() -> None:
    with pytest.raises(ValueError, match="model 1 only"):
        simulate(model=2, preset="field", strokes=1, overrides={"extension_range": [0.6, 0.9]})
    with pytest.raises(ValueError, match="height_rise"):
        simulate(model=1, preset="field", strokes=1, overrides={"height_rise": 0.2})


def test_plausibility_warnings_name_what_left_skiing() -> None:
    bw = 800.0
    fine = plausibility_warnings(4.5, np.array([300.0, 900.0]), np.array([[100.0, 300.0, 600.0]]), bw)
    assert fine == []
    bad = plausibility_warnings(-0.4, np.array([-50.0, 900.0]), np.array([[0.0, 0.0, 4.1 * bw]]), bw)
    assert len(bad) == 3
    assert "negative (-0.40 m/s)" in bad[0] and "4.1 body weights" in bad[1] and "(-50 N)" in bad[2]


def test_a_steep_climb_is_flagged_not_returned_silently() -> None:
    res = simulate(model=1, preset="field", strokes=12, overrides={"slope_deg": 30.0})
    assert res.mean_speed < 0
    assert any("negative" in w for w in res.extra["warnings"])
    assert any("negative" in w for w in res.summary()["warnings"])
