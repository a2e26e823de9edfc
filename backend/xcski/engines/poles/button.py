"""Push-button contact logger at the pole tip (thesis §5.5, Figs. 5.10–5.12): debouncing and event times.

The thesis logger samples a mechanical switch at about 100 Hz (Arduino + SD card) and debounces it. An edge
is accepted once the new state has been stable for ``stable`` samples, and it is time-stamped at the
*first* sample of that stable run: stamping at the confirmation sample would delay every event by
(stable − 1) sample periods (notes §1.4 g). Sampling alone still sees an edge on average half a period
late (uniform in the preceding interval, SD = period/√12 ≈ 2.9 ms at 100 Hz); ``centre=True`` removes that
half-period mean so the reference is unbiased, and the quantisation SD is reported with the events.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class ButtonEvents:
    """Debounced button: press (pole plant) and release (pole lift) times on the logger's clock (s)."""

    press_times: FloatArray
    release_times: FloatArray
    state: NDArray[np.int8]  # debounced state per input sample
    period: float  # median sample period, s
    stable: int
    centred: bool

    @property
    def quantisation_sd(self) -> float:
        """SD of the timing error from sampling alone: period/√12 (uniform edge position)."""
        return self.period / np.sqrt(12.0)

    def to_arrays(self) -> dict[str, np.ndarray]:
        return {"press_times": self.press_times, "release_times": self.release_times, "state": self.state}

    def summary(self) -> dict[str, Any]:
        return {
            "n_press": int(self.press_times.size),
            "n_release": int(self.release_times.size),
            "rate_hz": 1.0 / self.period,
            "stable_samples": self.stable,
            "centred": self.centred,
            "quantisation_sd_ms": 1e3 * self.quantisation_sd,
        }


def debounce_button(time: ArrayLike, state: ArrayLike, stable: int = 2, centre: bool = False) -> ButtonEvents:
    """Debounce a sampled 0/1 contact stream; events at the first sample of each stable run.

    ``time`` (s, increasing) and ``state`` (0/1 or bool) have one entry per logger sample. ``centre``
    subtracts half the sample period from every event (see the module docstring).
    """
    t = np.asarray(time, dtype=float).reshape(-1)
    s = np.asarray(state).reshape(-1)
    if t.size != s.size:
        raise ValueError(f"button: time has {t.size} samples but state has {s.size}")
    if t.size < 2:
        raise ValueError("button: need at least 2 samples")
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        k = int(np.flatnonzero(~np.isfinite(t) | np.concatenate(([False], np.diff(t) <= 0)))[0])
        raise ValueError(f"button: time must be finite and strictly increasing (sample {k})")
    if not np.all(np.isin(s, (0, 1))):
        k = int(np.flatnonzero(~np.isin(s, (0, 1)))[0])
        raise ValueError(f"button: state must be 0/1, got {s[k]!r} at sample {k}")
    if stable < 1:
        raise ValueError(f"button: stable must be ≥ 1 sample, got {stable}")
    s8 = s.astype(np.int8)
    out = debounce_runs(s8, int(stable))
    initial, changes = int(out[0]), out[1:]
    # debounced state per sample (vectorised): toggles at every accepted change
    d = np.zeros(s8.size, dtype=np.int64)
    np.add.at(d, changes, 1)
    deb = ((initial + np.cumsum(d)) % 2).astype(np.int8)
    period = float(np.median(np.diff(t)))
    shift = 0.5 * period if centre else 0.0
    new_state = deb[changes]
    return ButtonEvents(
        press_times=t[changes[new_state == 1]] - shift,
        release_times=t[changes[new_state == 0]] - shift,
        state=deb,
        period=period,
        stable=int(stable),
        centred=bool(centre),
    )


# ---- compiled kernels (numba, cache=True): the inner loops of this module's functions ----------


@nb.njit(cache=True)
def debounce_runs(state: NDArray[np.int8], stable: int) -> NDArray[np.int64]:
    """Indices where the debounced state changes: the *first* sample of each run of ``stable`` equal samples.

    A candidate change is confirmed once the new state has held for ``stable`` samples; the event is
    stamped at the first sample of that stable run, not at the confirmation sample (which would add a
    bias of (stable − 1) sample periods to every event, notes §1.4 g). Element 0 of the output is the
    initial debounced state (0/1) followed by the change indices.
    """
    n = state.shape[0]
    out = np.empty(n + 1, dtype=np.int64)
    cur = state[0]
    out[0] = cur
    m = 1
    run_start = 0
    run_val = state[0]
    for k in range(1, n):
        if state[k] != run_val:
            run_val = state[k]
            run_start = k
        if run_val != cur and k - run_start + 1 >= stable:
            cur = run_val
            out[m] = run_start
            m += 1
    return out[:m]
