"""Per-cycle outliers are marked with why (robust z beyond 3.5: 0.6745·|x − median| / MAD), never removed."""

from __future__ import annotations

import numpy as np
from xcski.figures.labels import OUTLIER_COLUMNS, mark_outliers, tidy_table


def test_a_stroke_far_from_the_median_is_marked_with_why() -> None:
    forces = [1000.0, 1010.0, 990.0, 1005.0, 995.0, 1500.0, 1002.0]
    rows = [[k + 1, f] for k, f in enumerate(forces)]
    out = mark_outliers(["stroke", "peak_total_force_N"], rows, ["peak_total_force_N"])
    assert len(out) == len(rows) and all(len(r) == 3 for r in out)
    # by hand: median 1002, |x − 1002| = 2 8 12 3 7 498 0 → MAD 7; 1500: 0.6745·498/7 = 47.98
    med = float(np.median(forces))
    mad = float(np.median(np.abs(np.asarray(forces) - med)))
    assert (med, mad) == (1002.0, 7.0)
    assert [r[2] is not None for r in out] == [False] * 5 + [True, False]
    why = out[5][2]
    assert (
        why
        == f"peak total force 1500 N, {0.6745 * 498 / 7:.1f} robust SD above the median 1002 N"
    )


def test_angles_read_in_degrees_and_few_cycles_are_not_judged() -> None:
    rows = [
        [k + 1, v] for k, v in enumerate([10.0, 11.0, 12.0, 10.0, 11.0, 10.0, 40.0])
    ]
    out = mark_outliers(["cycle", "pitch_plant_deg"], rows, ["pitch_plant_deg"])
    assert out[6][2].startswith("pitch plant 40°,") and out[6][2].endswith("median 11°")
    assert all(
        r[2] is None
        for r in mark_outliers(
            ["cycle", "pitch_plant_deg"], rows[:4], ["pitch_plant_deg"]
        )
    )


def test_tidy_tables_of_strokes_and_pole_cycles_carry_the_why_column() -> None:
    assert ("simulation", "strokes") in OUTLIER_COLUMNS
    cols = ["stroke", "side", "peak_total", "peak_propulsive", "mean_speed"]
    rows = [[k, "left", 1000.0 + k, 200.0, 5.0] for k in range(6)]
    (name, title, columns, out), *_ = tidy_table(
        "simulation", "strokes", "", cols, rows, {}
    )
    assert columns[-1] == "outlier_why" and "outliers marked with why" in title
    assert [r[0] for r in out] == [1, 2, 3, 4, 5, 6]
    title = "Per-cycle timing and angles (angles in degrees, times in s; angles: pole method (ours))"
    ((_, t, c, _),) = tidy_table(
        "pole_analysis", "cycles", title, ["cycle", "cycle_time_s"], [[1, 1.0]], {}
    )
    assert c == ["cycle", "cycle_time_s", "outlier_why"]
    assert (
        t
        == "Per-cycle timing and angles, outliers marked with why (angles in degrees, times in s; "
        "angles: pole method (ours))"
    )
