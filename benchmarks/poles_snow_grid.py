"""Per-point plant/lift bias and SD of the default contact method over the issue-23 soft-plant grid.

Every corner (100/200 Hz, 10/30-ms tip stops, 30/60-ms gentle lifts, 0.5/1.5-Hz cycles, 25/60 % contact)
with the same sessions and seeds as ``tests/engines/poles/test_poles_snow.py``; prints median ± SD (ms,
detected − true) and the share found, and the worst |median| / SD over the grid.

    PYTHONPATH=backend python benchmarks/poles_snow_grid.py [--corner]
"""

from __future__ import annotations

import itertools
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from tests.engines.poles.test_poles_snow import (
    CONTACT,
    CYCLE_HZ,
    LIFTS,
    RATES,
    STOPS,
    _point,
)  # noqa: E402


def main() -> None:
    only_corner = "--corner" in sys.argv
    worst = [0.0, 0.0, 0.0, 0.0]
    grid = itertools.product(RATES, STOPS, LIFTS, CYCLE_HZ, CONTACT)
    for i, (rate, stop, lift, hz, cf) in enumerate(grid):
        if only_corner and not (hz == 1.5 and cf == 0.6):
            continue
        p = _point(rate, stop, lift, hz, cf, seed=100 + i)
        d, q = p.plant["pendulum"], p.lift_err["pendulum"]
        row = (np.median(d), np.std(d, ddof=1), np.median(q), np.std(q, ddof=1))
        worst = [max(w, abs(float(r))) for w, r in zip(worst, row, strict=True)]
        print(
            f"{p.label():60s} plant {row[0]:+6.1f} ± {row[1]:4.1f} ms ({p.plant_found['pendulum']:.0%})  "
            f"lift {row[2]:+6.1f} ± {row[3]:4.1f} ms ({p.lift_found['pendulum']:.0%})",
            flush=True,
        )
    print("worst |median| / SD: plant {:.1f} / {:.1f} ms, lift {:.1f} / {:.1f} ms".format(*worst))


if __name__ == "__main__":
    main()
