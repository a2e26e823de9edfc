"""Both poles (issue 23 item 4): pair the left and right cycle tables, left/right timing and symmetry.

Each pole is analysed on its own (pipeline.py); the right pole's times are put on the left grip's clock by
the two grips' three taps (:func:`fit_clock`, the athlete taps both poles together) or a given clock. Every
left cycle is paired with the right plant nearest to its own plant within half a left cycle. Per pair:

- timing offset Δ = t_plant,R − t_plant,L (s) and its phase Δ / T_L (share of the cycle, −0.5…0.5). The
  pattern follows from the phase: |phase| < 8 % — simultaneous (double poling, V2: both poles planted
  together); 8–30 % — staggered (V1: the hang-side pole leads); ≥ 30 % — alternating (diagonal stride).
  The thresholds are a heuristic; coaches see the offset itself.
- symmetry index SI = (L − R) / mean(L, R) × 100 % (Robinson et al. 1987) for cycle time, poling time
  and share, swing time, pole angle at plant and lift, impulse and mean force.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .cycles import CycleTable
from .sync import ClockFit

FloatArray = NDArray[np.float64]

SIMULTANEOUS = 0.08  # |phase| below: simultaneous (double poling / V2)
STAGGERED = 0.30  # |phase| below: staggered (V1); above: alternating (diagonal)
PATTERNS = ("simultaneous (DP/V2)", "staggered (V1)", "alternating (diagonal)")

# (column stem with its unit, CycleTable attribute, scale to that unit, symmetry-index name)
METRICS: tuple[tuple[str, str, float, str], ...] = (
    ("cycle_time_s", "cycle_time", 1.0, "cycle_time"),
    ("cycle_rate_per_min", "cycle_rate", 1.0, "cycle_rate"),
    ("poling_time_s", "contact_time", 1.0, "poling_time"),
    ("poling_share_pct", "contact_share", 1.0, "poling_share"),
    ("swing_time_s", "swing_time", 1.0, "swing_time"),
    ("pitch_plant_deg", "pitch_plant", 180.0 / np.pi, "pitch_plant"),
    ("pitch_lift_deg", "pitch_lift", 180.0 / np.pi, "pitch_lift"),
    ("propulsive_impulse_Ns", "propulsive_impulse", 1.0, "impulse"),
    ("propulsive_force_mean_N", "propulsive_force_mean", 1.0, "force_mean"),
)
SI_NAMES = {k: n for k, _, _, n in METRICS}


def symmetry_index(left: FloatArray, right: FloatArray) -> FloatArray:
    """SI = (L − R) / mean(L, R) × 100 % (NaN where the mean is 0 or a side is missing)."""
    mean = 0.5 * (left + right)
    with np.errstate(divide="ignore", invalid="ignore"):
        si = 100.0 * (left - right) / mean
    return np.where(np.isfinite(si), si, np.nan)


def pattern_of(phase: FloatArray) -> list[str | None]:
    a = np.abs(phase)
    return [
        None
        if not np.isfinite(x)
        else PATTERNS[0]
        if x < SIMULTANEOUS
        else PATTERNS[1]
        if x < STAGGERED
        else PATTERNS[2]
        for x in a
    ]


@dataclass(frozen=True)
class Bilateral:
    """One row per left cycle with a right cycle paired to it (times on the left grip's clock)."""

    left_plant: FloatArray
    right_plant: FloatArray
    offset: FloatArray  # s, right − left plant
    phase: FloatArray  # offset / left cycle time
    left: dict[str, FloatArray]  # METRICS stems → values in their units
    right: dict[str, FloatArray]
    clock: ClockFit | None

    def __len__(self) -> int:
        return int(self.left_plant.size)

    @property
    def symmetry(self) -> dict[str, FloatArray]:
        return {k: symmetry_index(self.left[k], self.right[k]) for k in self.left}

    def rows(self) -> list[dict[str, Any]]:
        def val(x: float) -> float | None:
            return float(x) if np.isfinite(x) else None

        si = self.symmetry
        pats = pattern_of(self.phase)
        out = []
        for i in range(len(self)):
            row: dict[str, Any] = {
                "cycle": i + 1,
                "left_plant_time_s": val(self.left_plant[i]),
                "right_plant_time_s": val(self.right_plant[i]),
                "lr_offset_ms": val(1e3 * self.offset[i]),
                "lr_offset_pct_cycle": val(100.0 * self.phase[i]),
                "pattern": pats[i],
            }
            for k in self.left:
                row[f"left_{k}"] = val(self.left[k][i])
                row[f"right_{k}"] = val(self.right[k][i])
                row[f"si_{SI_NAMES[k]}_pct"] = val(si[k][i])
            out.append(row)
        return out

    def summary(self) -> dict[str, Any]:
        def med(x: FloatArray) -> float | None:
            f = x[np.isfinite(x)]
            return float(np.median(f)) if f.size else None

        pats = [p for p in pattern_of(self.phase) if p]
        return {
            "n_pairs": len(self),
            "lr_offset_ms_median": med(1e3 * self.offset),
            "lr_offset_pct_cycle_median": med(100.0 * self.phase),
            "pattern": max(set(pats), key=pats.count) if pats else None,
            "symmetry_pct_median": {SI_NAMES[k]: med(v) for k, v in self.symmetry.items()},
            "clock": self.clock.summary() if self.clock is not None else None,
        }

    def to_arrays(self) -> dict[str, np.ndarray]:
        out = {
            "lr_left_plant_times": self.left_plant,
            "lr_right_plant_times": self.right_plant,
            "lr_offset_s": self.offset,
            "lr_phase": self.phase,
        }
        out.update({f"lr_si_{SI_NAMES[k]}_pct": v for k, v in self.symmetry.items()})
        return out


def _metric(table: CycleTable, attr: str, scale: float) -> FloatArray:
    v = np.asarray(getattr(table, attr), dtype=float)
    return v * scale if v.size == len(table) else np.full(len(table), np.nan)


def pair_poles(left: CycleTable, right: CycleTable, right_clock: ClockFit | None = None) -> Bilateral:
    """Pair every left cycle with the right cycle planted nearest to it (within half a left cycle).

    ``right_clock`` maps the right pole's times onto the left's (``t_left = alpha·t_right + beta``).
    """
    pl = left.plant_time
    pr = right.plant_time if right_clock is None else right_clock.to_reference(right.plant_time)
    n = pl.size
    idx = np.full(n, -1, dtype=np.int64)
    if n and pr.size:
        j = np.clip(np.searchsorted(pr, pl), 1, pr.size - 1) if pr.size > 1 else np.zeros(n, dtype=np.int64)
        if pr.size > 1:
            j = np.where(np.abs(pr[j - 1] - pl) <= np.abs(pr[j] - pl), j - 1, j)
        close = np.abs(pr[j] - pl) < 0.5 * left.cycle_time
        idx = np.where(close, j, -1)
    keep = idx >= 0
    # a right cycle paired twice keeps only its nearer left cycle
    if keep.any():
        d = np.where(keep, np.abs(pr[np.maximum(idx, 0)] - pl), np.inf)
        order = np.lexsort((d, idx))
        first = np.ones(order.size, dtype=bool)
        first[1:] = idx[order][1:] != idx[order][:-1]
        dup = np.zeros(n, dtype=bool)
        dup[order[~first]] = True
        keep &= ~dup
    li, ri = np.flatnonzero(keep), idx[keep]
    offset = pr[ri] - pl[li]
    return Bilateral(
        left_plant=pl[li],
        right_plant=pr[ri],
        offset=offset,
        phase=offset / left.cycle_time[li],
        left={k: _metric(left, a, s)[li] for k, a, s, _ in METRICS},
        right={k: _metric(right, a, s)[ri] for k, a, s, _ in METRICS},
        clock=right_clock,
    )
