"""Amplitude vs timing: registration methods compared on the same real strides, in one run.

Real strides: gaitmap's 2×20 m walk (MIT, MaD Lab FAU; ``../shared/data/external/gaitmap``), the foot's
pitch angle (deg) per heel strike to heel strike (``tests/engines/dtw/dtw_real_strides.py``).  The even
strides are the baseline, the odd strides the "session".  Known changes are added to the session:

* a bump of +2, +5, +10, +20° (Gaussian, SD 4 % of the cycle) in stance (35 %, foot flat) and in swing
  (85 %, the steep fall of the angle before contact);
* every cycle 10 % slower (the same shape over a longer time);
* toe-off 5 % of the cycle later (swing starts later, same angles).

Methods (``xcski.engines.technique.registration``): ``dtw`` — the full-DTW aligned local deviation of
``compare_to_baseline`` (thesis §4.1, what the comparison showed before); ``linear`` — time
normalisation only (Winter 2009); ``landmark`` — landmark registration at the cycle's peak (Kneip &
Gasser 1992); ``smooth`` — penalised smooth monotone warp (Ramsay & Li 1998); ``ddtw`` — derivative DTW
in a narrow band (Keogh & Pazzani 2001).  Per method: the found peak of each bump as a fraction of the
true one, its place error (% of cycle), whether the response is monotone, the amplitude left by the
slower cycles and by the later toe-off (deg, against the unchanged session), the timing shift found
for the later toe-off (% of cycle; true 5), and the time per registered cycle.

    python benchmarks/amplitude_timing_bench.py --quick
    python benchmarks/amplitude_timing_bench.py --json out.json
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
import tracemalloc
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "engines" / "dtw"))

from dtw_real_strides import FS, foot_pitch_strides  # noqa: E402
from xcski.engines.technique import (  # noqa: E402
    amplitude_timing,
    build_baseline,
    compare_to_baseline,
    registration_baseline,
)

EXTERNAL = ROOT.parent / "shared" / "data" / "external"
STANCE, SWING = 0.35, 0.85
METHODS: dict[str, dict[str, Any]] = {"linear": {}, "landmark": {}, "smooth": {"penalty": 0.1},
                                      "ddtw": {"band": 0.02}}


def bump(c: np.ndarray, amplitude: float, at: float, width: float = 0.04) -> np.ndarray:
    u = np.arange(c.size) / c.size
    return c + amplitude * np.exp(-0.5 * ((u - at) / width) ** 2)


def rewarp(c: np.ndarray, old: float | None = None, new: float | None = None, stretch: float = 1.0
           ) -> np.ndarray:
    n = int(round(c.size * stretch))
    g = np.arange(c.size + 1) / c.size
    x = np.append(c, 2 * c[-1] - c[-2])
    u = np.arange(n) / n
    src = u if old is None else np.interp(u, [0.0, new, 1.0], [0.0, old, 1.0])
    return np.interp(src, g, x)


def _scenarios(held: list[np.ndarray], sizes: tuple[float, ...]) -> dict[str, list[np.ndarray]]:
    out = {"unchanged": held, "slower": [rewarp(c, stretch=1.1) for c in held],
           "late toe-off": [rewarp(c, 0.67, 0.72) for c in held]}
    for where, at in (("stance", STANCE), ("swing", SWING)):
        for a in sizes:
            out[f"{where} +{a:g}"] = [bump(c, a, at) for c in held]
    return out


def run(quick: bool) -> list[dict[str, Any]]:
    cycles, _ = foot_pitch_strides(EXTERNAL)
    ref, held = cycles[0::2], cycles[1::2]
    sizes = (2.0, 5.0, 10.0, 20.0)
    scen = _scenarios(held, sizes)
    # Each method: per scenario, the session-mean amplitude deviation and timing shift per phase.
    results: dict[str, dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]] = {}
    seconds: dict[str, float] = {}
    peaks: dict[str, float] = {}
    n_registered = len(held) * len(scen)
    baseline = build_baseline(ref, FS, window_fraction=0.2, max_iter=5, held_out=False, registration=None)
    names = ["dtw", *METHODS] if not quick else ["dtw", "linear", "landmark", "ddtw"]
    for name in names:
        tracemalloc.start()
        t0 = time.perf_counter()
        out: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        if name == "dtw":
            for key, cs in scen.items():
                dev = compare_to_baseline(cs, baseline).local_deviation.mean(axis=0)
                out[key] = (np.arange(dev.size) / dev.size, dev, np.zeros_like(dev))
        else:
            members = registration_baseline(ref, method=name, **METHODS[name])  # type: ignore[arg-type]
            for key, cs in scen.items():
                at = amplitude_timing(cs, members, **METHODS[name])
                out[key] = (at.phase, at.amplitude_mean, at.timing_mean)
        seconds[name] = time.perf_counter() - t0
        peaks[name] = tracemalloc.get_traced_memory()[1] / 2 ** 20
        tracemalloc.stop()
        results[name] = out
    rows = []
    for name, out in results.items():
        phase0, amp0, tim0 = out["unchanged"]
        row: dict[str, Any] = {"impl": name, "task": "amplitude/timing on gaitmap strides", "n": len(held),
                               "seconds": seconds[name], "peak_mb": peaks[name],
                               "ms_per_cycle": 1e3 * seconds[name] / n_registered}
        for where, at in (("stance", STANCE), ("swing", SWING)):
            found = []
            for a in sizes:
                phase, amp, _ = out[f"{where} +{a:g}"]
                k = int(np.argmax(amp))
                found.append(amp[k])
                if a >= 10:
                    row[f"{where}_{a:g}_found_ratio"] = float(amp[k] / a)
                    row[f"{where}_{a:g}_place_error_pct"] = float(100 * (phase[k] - at))
            row[f"{where}_monotone"] = bool(np.all(np.diff(found) > 0))
        _, amp_slow, _ = out["slower"]
        row["slower_amplitude_deg"] = float(np.abs(amp_slow - amp0).max())
        _, amp_late, tim_late = out["late toe-off"]
        row["late_toe_off_amplitude_deg"] = float(np.abs(amp_late - amp0).max())
        row["late_toe_off_timing_pct"] = float(100 * (tim_late - tim0)[np.argmax(np.abs(tim_late - tim0))])
        rows.append(row)
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="leave out the slow smooth-warp method")
    ap.add_argument("--json", help="write the rows here")
    args = ap.parse_args(argv)
    rows = run(args.quick)
    load = os.getloadavg()[0]
    ref = next(r for r in rows if r["impl"] == "landmark")
    print(f"{'method':>9} {'ms/cycle':>9} {'x landmark':>10} {'MB':>6}  stance 10/20 found  swing 10/20 found"
          f"  place err %  monotone  slower deg  late: deg  timing %   (load {load:.1f})")
    for r in rows:
        r["load"] = load
        r["time_vs_landmark"] = r["seconds"] / ref["seconds"]
        print(f"{r['impl']:>9} {r['ms_per_cycle']:9.2f} {r['time_vs_landmark']:10.2f} {r['peak_mb']:6.1f}"
              f"  {r['stance_10_found_ratio']:8.2f} {r['stance_20_found_ratio']:5.2f}"
              f"  {r['swing_10_found_ratio']:10.2f} {r['swing_20_found_ratio']:5.2f}"
              f"  {max(abs(r[k]) for k in r if k.endswith('place_error_pct')):10.1f}"
              f"  {str(r['stance_monotone'] and r['swing_monotone']):>8}"
              f"  {r['slower_amplitude_deg']:10.2f}  {r['late_toe_off_amplitude_deg']:9.2f}"
              f"  {r['late_toe_off_timing_pct']:8.2f}", flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
