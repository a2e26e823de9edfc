"""Per-cycle table and propulsive pole force (thesis ch. 5 intro: orientation + axial force → propulsion).

A cycle runs from one pole plant to the next. With an axial force channel F (N, along the pole, from the
tip towards the grip, compression positive) the ground reaction on the pole is F·â with â = R·ẑ the pole
axis in the lab (R the heading-free DCM, z along the pole, x the direction of travel when the pole is
vertical). Its propulsive component is the projection on the direction of travel: F·sin(pitch)·cos(roll)
(the sagittal projection with pitch); the impulse is its time integral over the contact (trapezoid rule).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray

from .force import plant_forces

FloatArray = NDArray[np.float64]

CYCLE_COLUMNS = (
    "cycle",
    "plant_time_s",
    "lift_time_s",
    "cycle_time_s",
    "contact_time_s",
    "swing_time_s",
    "roll_plant_deg",
    "pitch_plant_deg",
    "roll_lift_deg",
    "pitch_lift_deg",
    "roll_contact_mean_deg",
    "pitch_contact_mean_deg",
    "propulsive_impulse_Ns",
    "propulsive_force_peak_N",
    "cycle_rate_per_min",
    "contact_share_pct",
    "propulsive_force_mean_N",
    "axial_impulse_Ns",
    "axial_force_mean_N",
    "axial_force_peak_N",
    "power_contact_mean_W",
    "power_peak_W",
    "power_cycle_mean_W",
)


def propulsive_force(axial_force: ArrayLike, roll: ArrayLike, pitch: ArrayLike) -> FloatArray:
    """Component of the axial pole force in the direction of travel: F·sin(pitch)·cos(roll) (N)."""
    f = np.asarray(axial_force, dtype=float).reshape(-1)
    r = np.asarray(roll, dtype=float).reshape(-1)
    p = np.asarray(pitch, dtype=float).reshape(-1)
    if not f.size == r.size == p.size:
        raise ValueError(f"force ({f.size}), roll ({r.size}) and pitch ({p.size}) must have the same length")
    return propulsive_kernel(np.ascontiguousarray(f), np.ascontiguousarray(r), np.ascontiguousarray(p))


@dataclass(frozen=True)
class CycleTable:
    """One row per complete cycle (plant → next plant). Angles in rad, times in s, force in N / N·s."""

    plant_time: FloatArray
    lift_time: FloatArray
    cycle_time: FloatArray
    contact_time: FloatArray
    swing_time: FloatArray
    roll_plant: FloatArray
    pitch_plant: FloatArray
    roll_lift: FloatArray
    pitch_lift: FloatArray
    roll_contact_mean: FloatArray
    pitch_contact_mean: FloatArray
    propulsive_impulse: FloatArray  # NaN without a force channel
    propulsive_force_peak: FloatArray
    # force.py's per-plant numbers (NaN without a force channel; power also NaN without a speed)
    propulsive_force_mean: FloatArray = field(default_factory=lambda: np.zeros(0))
    axial_impulse: FloatArray = field(default_factory=lambda: np.zeros(0))
    axial_force_mean: FloatArray = field(default_factory=lambda: np.zeros(0))
    axial_force_peak: FloatArray = field(default_factory=lambda: np.zeros(0))
    power_contact_mean: FloatArray = field(default_factory=lambda: np.zeros(0))
    power_peak: FloatArray = field(default_factory=lambda: np.zeros(0))
    power_cycle_mean: FloatArray = field(default_factory=lambda: np.zeros(0))

    @property
    def cycle_rate(self) -> FloatArray:
        """Cycles per minute, 60 / cycle time."""
        return 60.0 / self.cycle_time

    @property
    def contact_share(self) -> FloatArray:
        """Poling time as a share of the cycle (%)."""
        return 100.0 * self.contact_time / self.cycle_time

    def __len__(self) -> int:
        return int(self.plant_time.size)

    def to_arrays(self) -> dict[str, np.ndarray]:
        return {k: v for k, v in self.__dict__.items()}

    def rows(self) -> list[dict[str, Any]]:
        """Row dicts for CSV/JSON (degrees at this edge, column names say so; NaN → None)."""
        out: list[dict[str, Any]] = []
        deg = np.degrees

        def val(x: float) -> float | None:
            return float(x) if np.isfinite(x) else None

        def col(x: FloatArray, i: int) -> float | None:
            return val(x[i]) if x.size > i else None

        rate, share = self.cycle_rate, self.contact_share
        for i in range(len(self)):
            out.append(
                {
                    "cycle": i + 1,
                    "plant_time_s": val(self.plant_time[i]),
                    "lift_time_s": val(self.lift_time[i]),
                    "cycle_time_s": val(self.cycle_time[i]),
                    "contact_time_s": val(self.contact_time[i]),
                    "swing_time_s": val(self.swing_time[i]),
                    "roll_plant_deg": val(deg(self.roll_plant[i])),
                    "pitch_plant_deg": val(deg(self.pitch_plant[i])),
                    "roll_lift_deg": val(deg(self.roll_lift[i])),
                    "pitch_lift_deg": val(deg(self.pitch_lift[i])),
                    "roll_contact_mean_deg": val(deg(self.roll_contact_mean[i])),
                    "pitch_contact_mean_deg": val(deg(self.pitch_contact_mean[i])),
                    "propulsive_impulse_Ns": val(self.propulsive_impulse[i]),
                    "propulsive_force_peak_N": val(self.propulsive_force_peak[i]),
                    "cycle_rate_per_min": val(rate[i]),
                    "contact_share_pct": val(share[i]),
                    "propulsive_force_mean_N": col(self.propulsive_force_mean, i),
                    "axial_impulse_Ns": col(self.axial_impulse, i),
                    "axial_force_mean_N": col(self.axial_force_mean, i),
                    "axial_force_peak_N": col(self.axial_force_peak, i),
                    "power_contact_mean_W": col(self.power_contact_mean, i),
                    "power_peak_W": col(self.power_peak, i),
                    "power_cycle_mean_W": col(self.power_cycle_mean, i),
                }
            )
        return out

    def summary(self) -> dict[str, Any]:
        def stat(x: FloatArray, scale: float = 1.0) -> dict[str, float | None]:
            f = x[np.isfinite(x)] * scale
            if f.size == 0:
                return {"mean": None, "sd": None}
            return {"mean": float(f.mean()), "sd": float(f.std(ddof=1)) if f.size > 1 else 0.0}

        d = 180.0 / np.pi
        return {
            "n_cycles": len(self),
            "cycle_time_s": stat(self.cycle_time),
            "contact_time_s": stat(self.contact_time),
            "swing_time_s": stat(self.swing_time),
            "pitch_plant_deg": stat(self.pitch_plant, d),
            "pitch_lift_deg": stat(self.pitch_lift, d),
            "roll_contact_mean_deg": stat(self.roll_contact_mean, d),
            "propulsive_impulse_Ns": stat(self.propulsive_impulse),
            "cycle_rate_per_min": stat(self.cycle_rate) if len(self) else stat(self.cycle_time),
            "contact_share_pct": stat(self.contact_share) if len(self) else stat(self.cycle_time),
            "propulsive_force_mean_N": stat(self.propulsive_force_mean),
            "propulsive_force_peak_N": stat(self.propulsive_force_peak),
            "axial_force_mean_N": stat(self.axial_force_mean),
            "power_cycle_mean_W": stat(self.power_cycle_mean),
        }


def cycle_table(
    time: ArrayLike,
    plant_times: ArrayLike,
    lift_times: ArrayLike,
    roll: ArrayLike,
    pitch: ArrayLike,
    propulsive: ArrayLike | None = None,
    axial: ArrayLike | None = None,
    speed: float | ArrayLike | None = None,
) -> CycleTable:
    """Cycles between consecutive plants; the lift must fall inside its cycle, else the row has NaN timing.

    ``time`` (s) is the sample time base of ``roll``, ``pitch`` (rad), ``propulsive`` and ``axial`` force
    (N) and ``speed`` (m/s, or one number). With ``axial`` (and ``propulsive``) the impulse, mean and peak
    force per contact come from :func:`.force.plant_forces` (end points interpolated), and with a speed the
    power F_prop·v (mean over the contact, peak, and J·v / cycle time).
    """
    t = np.asarray(time, dtype=float).reshape(-1)
    r = np.asarray(roll, dtype=float).reshape(-1)
    p = np.asarray(pitch, dtype=float).reshape(-1)
    if not t.size == r.size == p.size:
        raise ValueError(f"time ({t.size}), roll ({r.size}) and pitch ({p.size}) must have the same length")
    pl = np.asarray(plant_times, dtype=float).reshape(-1)
    li = np.asarray(lift_times, dtype=float).reshape(-1)
    if pl.size != li.size:
        raise ValueError(f"plant_times ({pl.size}) and lift_times ({li.size}) must pair up")
    fp = None if propulsive is None else np.asarray(propulsive, dtype=float).reshape(-1)
    if fp is not None and fp.size != t.size:
        raise ValueError(f"propulsive force has {fp.size} samples, time has {t.size}")
    m = max(0, pl.size - 1)
    nan = np.full(m, np.nan)
    cols = {
        k: nan.copy()
        for k in (
            "lift_time",
            "contact_time",
            "swing_time",
            "roll_plant",
            "pitch_plant",
            "roll_lift",
            "pitch_lift",
            "roll_contact_mean",
            "pitch_contact_mean",
            "propulsive_impulse",
            "propulsive_force_peak",
        )
    }

    if m:
        # angles at the plant and lift instants (linear interpolation, all cycles at once)
        cols["roll_plant"][:], cols["pitch_plant"][:] = np.interp(pl[:m], t, r), np.interp(pl[:m], t, p)
        ok = np.isfinite(li[:m]) & (li[:m] > pl[:m]) & (li[:m] < pl[1:])
        tl_ok = np.where(ok, li[:m], pl[:m])
        cols["lift_time"][ok] = li[:m][ok]
        cols["contact_time"][ok] = (li[:m] - pl[:m])[ok]
        cols["swing_time"][ok] = (pl[1:] - li[:m])[ok]
        cols["roll_lift"][ok] = np.interp(tl_ok, t, r)[ok]
        cols["pitch_lift"][ok] = np.interp(tl_ok, t, p)[ok]
        # contact means and force impulse over the samples within each contact ([plant, lift], t sorted),
        # all cycles in one compiled pass
        lo = np.searchsorted(t, pl[:m], "left").astype(np.int64)
        hi = np.where(ok, np.searchsorted(t, tl_ok, "right"), lo).astype(np.int64)
        st = cycle_contact_stats(
            np.ascontiguousarray(t),
            np.ascontiguousarray(r),
            np.ascontiguousarray(p),
            np.ascontiguousarray(fp) if fp is not None else np.zeros(1),
            lo,
            hi,
            fp is not None,
        )
        cols["roll_contact_mean"][:] = st[:, 0]
        cols["pitch_contact_mean"][:] = st[:, 1]
        cols["propulsive_impulse"][:] = st[:, 2]
        cols["propulsive_force_peak"][:] = st[:, 3]
    cycle_time = np.diff(pl) if m else np.zeros(0)
    extra: dict[str, FloatArray] = {}
    if axial is not None and fp is not None:
        fa = np.asarray(axial, dtype=float).reshape(-1)
        if fa.size != t.size:
            raise ValueError(f"axial force has {fa.size} samples, time has {t.size}")
        lift_ok = cols["lift_time"]
        pf = plant_forces(t, fa, fp, pl[:m], lift_ok, speed)
        cols["propulsive_impulse"], cols["propulsive_force_peak"] = pf.impulse, pf.force_peak
        extra = {
            "propulsive_force_mean": pf.force_mean,
            "axial_impulse": pf.axial_impulse,
            "axial_force_mean": pf.axial_mean,
            "axial_force_peak": pf.axial_peak,
            "power_contact_mean": pf.power_mean,
            "power_peak": pf.power_peak,
            "power_cycle_mean": pf.power_mean * (cols["contact_time"] / cycle_time),  # J·v / T
        }
    return CycleTable(plant_time=pl[:m].copy(), cycle_time=cycle_time, **cols, **extra)


# ---- compiled kernels (numba, cache=True): the inner loops of this module's functions ----------


@nb.njit(cache=True)
def propulsive_kernel(force: FloatArray, roll: FloatArray, pitch: FloatArray) -> FloatArray:
    """F·sin(pitch)·cos(roll) per sample (cycles.propulsive_force)."""
    n = force.shape[0]
    out = np.empty(n)
    for k in range(n):
        out[k] = force[k] * np.sin(pitch[k]) * np.cos(roll[k])
    return out


@nb.njit(cache=True)
def cycle_contact_stats(
    t: FloatArray,
    roll: FloatArray,
    pitch: FloatArray,
    force: FloatArray,
    lo: NDArray[np.int64],
    hi: NDArray[np.int64],
    with_force: bool,
) -> FloatArray:
    """Per cycle over the contact samples [lo, hi): mean roll, mean pitch, trapezoid impulse ∫F dt and peak
    F (NaN where the slice is too short)."""
    m = lo.shape[0]
    out = np.full((m, 4), np.nan)
    for i in range(m):
        a, b = lo[i], hi[i]
        if b - a < 1:
            continue
        sr = 0.0
        sp = 0.0
        for k in range(a, b):
            sr += roll[k]
            sp += pitch[k]
        out[i, 0] = sr / (b - a)
        out[i, 1] = sp / (b - a)
        if with_force and b - a >= 2:
            imp = 0.0
            peak = force[a]
            for k in range(a + 1, b):
                imp += 0.5 * (force[k] + force[k - 1]) * (t[k] - t[k - 1])
                peak = max(peak, force[k])
            out[i, 2] = imp
            out[i, 3] = peak
    return out
