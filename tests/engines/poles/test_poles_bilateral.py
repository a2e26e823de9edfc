"""Both poles (issue 23 item 4): pairing, left/right offset, pattern and symmetry indices.

A left and a right session from the same seed share the taps and every cycle time; the right one plants
``ski_delay`` later and poles with a longer contact (contact fraction 0.45 vs 0.40: every poling time is
scaled by exactly 0.45/0.40, the same random draw), on its own logger clock. Expected numbers from that
construction: offset = ski_delay, poling-time SI = (0.40 − 0.45)/0.425 × 100 % = −11.76 %, cycle-time
SI = 0.
"""

from __future__ import annotations

import numpy as np
import pytest
from xcski.engines.poles import (
    analyze,
    fit_clock,
    pair_poles,
    symmetry_index,
    synthetic,
)

SI_POLING = 100.0 * (0.40 - 0.45) / 0.425


def _side(delay: float, fraction: float, clock: tuple[float, float]):
    s = synthetic.pole_session(
        n_cycles=16,
        rate=500.0,
        seed=11,
        ski_delay=delay,
        contact_fraction=fraction,
        spurious_every=0,
    )
    kw = s.analyze_kwargs()
    kw["grip_time"] = clock[0] * s.grip.time + clock[1]  # this logger's own clock
    kw["methods"] = ("pendulum",)
    return s, analyze(s.grip.acc, s.grip.gyro, s.grip.rate, **kw)


@pytest.mark.parametrize(
    ("delay", "pattern"),
    # phase = delay / 1.2 s cycle: 0 % double poling, 12.5 % V1-like stagger, 42 % diagonal stride
    [(0.0, "simultaneous"), (0.15, "staggered"), (0.5, "alternating")],
)
def test_two_poles_pair_and_report_offset_and_symmetry(delay: float, pattern: str) -> None:
    sl, left = _side(0.0, 0.40, (1.0, 0.0))
    if delay > 0.5:  # diagonal stride: half a cycle (1.2 s) later is 0.6 s; ski_delay caps at 0.5 s
        delay = 0.5
    sr, right = _side(delay, 0.45, (1.0 + 80e-6, 3.7))
    clock = fit_clock(right.grip_taps, left.grip_taps)  # both poles tapped together
    assert clock.residual_rms < 2e-3
    pair = pair_poles(left.cycles, right.cycles, clock)
    assert len(pair) >= 0.9 * (sl.plant_times.size - 1)
    off = np.median(pair.offset)
    assert off == pytest.approx(delay, abs=5e-3)
    rows = pair.rows()
    assert all(pattern in r["pattern"] for r in rows)
    si = pair.symmetry
    assert np.median(si["poling_time_s"]) == pytest.approx(SI_POLING, abs=2.0)
    assert abs(np.median(si["cycle_time_s"])) < 1.0
    summary = pair.summary()
    assert pattern in summary["pattern"]
    assert summary["symmetry_pct_median"]["poling_time"] == pytest.approx(SI_POLING, abs=2.0)
    r0 = rows[0]
    assert {
        "lr_offset_ms",
        "left_poling_share_pct",
        "right_pitch_plant_deg",
        "si_impulse_pct",
    } <= set(r0)


def test_symmetry_index_closed_form() -> None:
    si = symmetry_index(np.array([1.1, 0.0, np.nan, 2.0]), np.array([0.9, 0.0, 1.0, 2.0]))
    assert si[0] == pytest.approx(20.0) and np.isnan(si[1]) and np.isnan(si[2]) and si[3] == 0.0
