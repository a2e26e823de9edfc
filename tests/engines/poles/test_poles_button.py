"""Push-button debouncing: stamped at the first sample of the stable run; quantisation statistics."""

from __future__ import annotations

import numpy as np
import pytest
from xcski.engines.poles import debounce_button, imu_taps
from xcski.engines.poles.filtering import G


def test_event_at_first_sample_of_stable_run_not_confirmation() -> None:
    #         0  1  2  3  4  5  6  7  8  9 10 11 12 13
    state = [0, 0, 0, 1, 0, 1, 1, 1, 1, 1, 0, 1, 0, 0]
    t = np.arange(len(state)) * 0.01
    ev = debounce_button(t, state, stable=3)
    # press: the bounce 1,0 at 3–4 is rejected; the stable run starts at sample 5 (confirmed at 7)
    np.testing.assert_allclose(ev.press_times, [0.05])
    # release: 0 at 10 is a bounce; the stable run of zeros starts at 12 (but only 2 long → not confirmed)
    assert ev.release_times.size == 0
    ev2 = debounce_button(t, state, stable=2)
    np.testing.assert_allclose(ev2.release_times, [0.12])
    np.testing.assert_array_equal(ev2.state[:5], [0, 0, 0, 0, 0])
    assert ev2.state[6] == 1 and ev2.state[13] == 0


def test_centred_button_is_unbiased_with_quantisation_sd() -> None:
    rng = np.random.default_rng(4)
    period = 0.01
    edges_on = np.cumsum(rng.uniform(0.5, 0.9, 2000))
    edges_off = edges_on + rng.uniform(0.2, 0.4, edges_on.size)
    t = np.arange(0.0, edges_off[-1] + 1.0, period) + rng.uniform(0, period)
    k = np.searchsorted(edges_on, t, side="right") - 1
    state = ((k >= 0) & (t < edges_off[np.maximum(k, 0)])).astype(int)
    ev = debounce_button(t, state, stable=2, centre=True)
    d = ev.press_times - edges_on
    # the first sample after an edge is uniform in (0, period]: centred mean 0, SD period/√12
    assert abs(d.mean()) < 3 * (period / np.sqrt(12)) / np.sqrt(d.size)
    assert d.std() == pytest.approx(period / np.sqrt(12), rel=0.05)
    assert ev.quantisation_sd == pytest.approx(period / np.sqrt(12), rel=1e-6)
    raw = debounce_button(t, state, stable=2, centre=False)
    assert (raw.press_times - edges_on).mean() == pytest.approx(period / 2, abs=3e-4)


def test_button_input_errors() -> None:
    with pytest.raises(ValueError, match="0/1"):
        debounce_button([0.0, 0.01, 0.02], [0, 2, 1])
    with pytest.raises(ValueError, match="increasing"):
        debounce_button([0.0, 0.02, 0.01], [0, 1, 1])
    with pytest.raises(ValueError, match="samples"):
        debounce_button([0.0, 0.01], [0, 1, 1])


def test_imu_taps_found_on_impacts() -> None:
    rate = 1000.0
    t = np.arange(0, 20, 1 / rate)
    acc = np.tile([0.0, 0.0, G], (t.size, 1))
    taps = np.array([2.0, 2.6, 3.1, 16.0, 16.55, 17.2])
    for tp in taps:
        x = np.clip(t - tp, 0, None) / 0.002
        acc[:, 2] += 80.0 * x * np.exp(1 - x)
    found = imu_taps(t, acc, rate)
    # half-height onset of a Gamma(2)-shaped pulse x·e^(1−x): x ≈ 0.232 τ0 after the touch
    np.testing.assert_allclose(found - taps, 0.232 * 0.002, atol=2e-4)
