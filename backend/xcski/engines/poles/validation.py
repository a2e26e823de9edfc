"""Detected pole events against a reference (push-button or known truth): timing agreement per method.

Bias (mean difference) and precision (SD) are reported separately with Bland–Altman 95 % limits
(``xcski.engines.fitting.bland_altman``) — a single "7 ms mean difference" (thesis §5.6) does not say
whether 7 ms is a bias or a spread (notes §1.4 g). Each reference event is matched to the nearest
detected event within ``tolerance``; unmatched references are misses, unmatched detections false events.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray

from xcski.engines.fitting import bland_altman

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True)
class EventAgreement:
    """Timing agreement of one event kind (plant or lift) of one method; differences detected − reference."""

    event: str
    method: str
    n_reference: int
    n_detected: int
    n_matched: int
    bias_ms: float
    sd_ms: float
    loa_lower_ms: float
    loa_upper_ms: float
    mean_abs_ms: float
    differences_ms: FloatArray
    reference_times: FloatArray  # matched reference instants, s
    false_times: FloatArray  # detections without a reference event, s

    @property
    def detection_rate(self) -> float:
        return self.n_matched / self.n_reference if self.n_reference else float("nan")

    @property
    def false_per_100(self) -> float:
        return 100.0 * self.false_times.size / self.n_reference if self.n_reference else float("nan")

    def row(self) -> dict[str, Any]:
        """One validation-table row (JSON/CSV)."""
        return {
            "method": self.method,
            "event": self.event,
            "n_reference": self.n_reference,
            "n_detected": self.n_detected,
            "n_matched": self.n_matched,
            "detection_rate": self.detection_rate,
            "false_events": int(self.false_times.size),
            "false_per_100_cycles": self.false_per_100,
            "bias_ms": self.bias_ms,
            "sd_ms": self.sd_ms,
            "loa_lower_ms": self.loa_lower_ms,
            "loa_upper_ms": self.loa_upper_ms,
            "mean_abs_ms": self.mean_abs_ms,
        }


def match_events(
    detected: ArrayLike, reference: ArrayLike, tolerance: float = 0.1
) -> tuple[IntArray, IntArray]:
    """Greedy one-to-one matching by increasing |Δt| ≤ ``tolerance`` s: (detected index, reference index)."""
    d = np.asarray(detected, dtype=float).reshape(-1)
    r = np.asarray(reference, dtype=float).reshape(-1)
    d_ok = np.flatnonzero(np.isfinite(d))
    if d_ok.size == 0 or r.size == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    ds = d[d_ok]
    order = np.argsort(ds)
    ds_sorted = ds[order]
    # candidates: the nearest detection on either side of each reference (reference-major, left first)
    pos = np.searchsorted(ds_sorted, r)
    q = np.stack([pos - 1, pos], axis=1).reshape(-1)
    j = np.repeat(np.arange(r.size), 2)
    inside = (q >= 0) & (q < ds_sorted.size)
    q, j = q[inside], j[inside]
    dt = np.abs(ds_sorted[q] - r[j])
    near = dt <= tolerance
    cand_d, cand_r, cand_dt = d_ok[order[q[near]]].astype(np.int64), j[near].astype(np.int64), dt[near]
    # greedy by increasing |Δt| (stable: ties keep the candidate order), each event used once
    md, mr = greedy_match(cand_d, cand_r, np.argsort(cand_dt, kind="stable").astype(np.int64), d.size, r.size)
    o = np.argsort(mr)
    return md[o], mr[o]


def agreement(
    detected: ArrayLike, reference: ArrayLike, event: str, method: str, tolerance: float = 0.1
) -> EventAgreement:
    """Match and summarise (bias/SD/limits of agreement in ms via Bland–Altman)."""
    d = np.asarray(detected, dtype=float).reshape(-1)
    r = np.asarray(reference, dtype=float).reshape(-1)
    di, ri = match_events(d, r, tolerance)
    diffs = (d[di] - r[ri]) * 1e3
    if diffs.size >= 2:
        ba = bland_altman(d[di] * 1e3, r[ri] * 1e3)
        bias, sd, lo, hi = ba.bias, ba.sd, ba.lower, ba.upper
    elif diffs.size == 1:
        bias, sd, lo, hi = float(diffs[0]), float("nan"), float("nan"), float("nan")
    else:
        bias = sd = lo = hi = float("nan")
    finite = np.flatnonzero(np.isfinite(d))
    false = np.setdiff1d(finite, di)
    return EventAgreement(
        event=event,
        method=method,
        n_reference=int(r.size),
        n_detected=int(finite.size),
        n_matched=int(di.size),
        bias_ms=float(bias),
        sd_ms=float(sd),
        loa_lower_ms=float(lo),
        loa_upper_ms=float(hi),
        mean_abs_ms=float(np.mean(np.abs(diffs))) if diffs.size else float("nan"),
        differences_ms=diffs,
        reference_times=r[ri],
        false_times=d[false],
    )


@dataclass(frozen=True)
class Validation:
    """Plant and lift agreement for every method against one reference."""

    reference: str
    rows: tuple[EventAgreement, ...]

    def get(self, method: str, event: str) -> EventAgreement:
        for a in self.rows:
            if a.method == method and a.event == event:
                return a
        raise KeyError(f"no validation row for method {method!r}, event {event!r}")

    def table(self) -> list[dict[str, Any]]:
        return [dict(reference=self.reference, **a.row()) for a in self.rows]

    def to_arrays(self) -> dict[str, np.ndarray]:
        return {f"{a.method}_{a.event}_diff_ms": a.differences_ms for a in self.rows}

    def summary(self) -> dict[str, Any]:
        return {"reference": self.reference, "table": self.table()}


def validate_events(
    detections: dict[str, tuple[ArrayLike, ArrayLike]],
    reference_plants: ArrayLike,
    reference_lifts: ArrayLike,
    reference: str = "button",
    tolerance: float = 0.1,
) -> Validation:
    """``detections`` maps method → (plant_times, lift_times) on the reference time base (s)."""
    rows: list[EventAgreement] = []
    for method, (plants, lifts) in detections.items():
        rows.append(agreement(plants, reference_plants, "plant", method, tolerance))
        rows.append(agreement(lifts, reference_lifts, "lift", method, tolerance))
    return Validation(reference, tuple(rows))


# ---- compiled kernels (numba, cache=True): the inner loops of this module's functions ----------


@nb.njit(cache=True)
def greedy_match(
    cand_d: NDArray[np.int64], cand_r: NDArray[np.int64], order: NDArray[np.int64], nd: int, nr: int
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """One-to-one matching: take candidate pairs in ``order`` (increasing |Δt|), skip used events."""
    used_d = np.zeros(nd, dtype=np.bool_)
    used_r = np.zeros(nr, dtype=np.bool_)
    md = np.empty(order.shape[0], dtype=np.int64)
    mr = np.empty(order.shape[0], dtype=np.int64)
    m = 0
    for k in order:
        d, r = cand_d[k], cand_r[k]
        if used_d[d] or used_r[r]:
            continue
        used_d[d] = True
        used_r[r] = True
        md[m] = d
        mr[m] = r
        m += 1
    return md[:m].copy(), mr[:m].copy()
