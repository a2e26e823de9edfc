"""Pre-processing (§4.3): axes, offset, resampling, zero-phase low-pass, standstill, cycle splitting."""

from __future__ import annotations

from pathlib import Path

import ezc3d
import numpy as np
import pytest
from scipy import signal as sps
from xcski.engines.technique import (
    events_from_times,
    find_cycle_events,
    lowpass,
    map_axes,
    offset_correction,
    resample,
    split_cycles,
    standing_value,
    trim_standstill,
)

GAITMAP_FS = 204.8  # Hz, gaitmap SOURCE.md


def load_gaitmap(external_dir: Path) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    data = np.loadtxt(external_dir / "gaitmap" / "imu_sample.csv", delimiter=",", skiprows=2)
    borders = np.genfromtxt(external_dir / "gaitmap" / "stride_borders_sample.csv", delimiter=",",
                            skip_header=1, dtype=None, encoding=None)
    out = {}
    for foot in ("left", "right"):
        rows = [r for r in borders if r[1] == foot]
        out[foot] = np.array([(r[2], r[3]) for r in rows], dtype=np.int64)
    return data, out


def test_map_axes_swaps_and_flips() -> None:
    d = np.column_stack((np.arange(5.0), 10 + np.arange(5.0), 20 + np.arange(5.0)))
    out = map_axes(d, [2, 0], [-1, 1])
    np.testing.assert_array_equal(out, np.column_stack((-d[:, 2], d[:, 0])))
    with pytest.raises(ValueError, match="channel 3 does not exist"):
        map_axes(d, [3])
    with pytest.raises(ValueError, match=r"\+1 or -1"):
        map_axes(d, [0], [2.0])


def test_offset_towards_the_system_closest_to_the_anatomical_value() -> None:
    fs = 120.0
    t = np.arange(600) / fs
    knee = np.pi - 0.6 * np.clip(np.sin(2 * np.pi * (t - 1.0)), 0, None) * (t > 1.0)  # stands 1 s at pi
    a = knee - 0.05  # stands 0.05 rad below pi
    b = knee + 0.20  # stands 0.20 rad above
    oc = offset_correction(a, b, fs_a=fs, fs_b=fs, anatomical=np.pi)
    assert oc.reference == "a"
    assert oc.offset_b == pytest.approx(-0.25)
    np.testing.assert_allclose(oc.b, oc.a, atol=1e-12)
    oc2 = offset_correction(b, a, fs_a=fs, fs_b=fs, anatomical=np.pi)
    assert oc2.reference == "b" and oc2.offset_a == pytest.approx(-0.25)
    m = offset_correction(a, b, fs_a=fs, fs_b=fs, method="mean")
    assert abs(m.a.mean()) < 1e-12 and abs(m.b.mean()) < 1e-12 and m.reference is None
    assert standing_value(a, fs, 0.5) == pytest.approx(np.pi - 0.05)
    with pytest.raises(ValueError, match="anatomical"):
        offset_correction(a, b, fs_a=fs, fs_b=fs)


def test_resample_is_exact_on_lines_and_close_on_smooth_signals() -> None:
    t = np.arange(121) / 120.0
    line = 3.0 * t - 1.0
    out = resample(line, 120.0, 100.0)
    assert out.size == 101
    np.testing.assert_allclose(out, 3.0 * np.arange(101) / 100.0 - 1.0, atol=1e-12)
    sine = np.sin(2 * np.pi * 1.5 * t)
    cub = resample(sine, 120.0, 204.8, method="cubic")
    tt = np.arange(cub.size) / 204.8
    # Not-a-knot cubic spline error ~ h^4 f'''' / 384 with h = 1/120 s: far below 1e-5 here.
    assert np.max(np.abs(cub - np.sin(2 * np.pi * 1.5 * tt))) < 1e-5
    two = resample(np.column_stack((line, 2 * line)), 120.0, 60.0)
    assert two.shape == (61, 2)
    np.testing.assert_allclose(two[:, 1], 2 * two[:, 0])


def test_lowpass_is_zero_phase_with_half_gain_at_cutoff() -> None:
    fs, fc = 120.0, 12.0
    t = np.arange(int(20 * fs)) / fs
    mid = slice(int(5 * fs), int(15 * fs))  # away from the edges

    def gain(f: float) -> float:
        # RMS ratio over whole periods in the middle (sampled peaks miss the true amplitude).
        x = np.sin(2 * np.pi * f * t)
        return float(np.sqrt(np.mean(lowpass(x, fs, fc)[mid] ** 2) / np.mean(x[mid] ** 2)))

    # Forward-backward: |H(fc)|² = 1/2 for a Butterworth of any order (its -3 dB point).
    assert gain(fc) == pytest.approx(0.5, abs=1e-3)
    slow = np.sin(2 * np.pi * 1.0 * t)
    out = lowpass(slow, fs, fc)
    # 1 Hz: |H|² = 1 / (1 + (1/12)^8) ≈ 1 and no phase lag.
    np.testing.assert_allclose(out[mid], slow[mid], atol=1e-4)
    b, a = sps.butter(4, fc, fs=fs)
    w, h = sps.freqz(b, a, worN=[30.0], fs=fs)
    assert gain(30.0) == pytest.approx(abs(h[0]) ** 2, rel=1e-3)
    with pytest.raises(ValueError, match="Nyquist"):
        lowpass(slow, fs, 60.0)


def test_trim_standstill_finds_motion_onset() -> None:
    fs = 100.0
    rng = np.random.default_rng(0)
    t = np.arange(800) / fs
    x = 180.0 + 0.05 * rng.normal(size=t.size)
    onset = 300  # the subject starts walking after 3 s (thesis §4.2)
    x[onset:] += 40 * np.sin(2 * np.pi * 0.9 * (t[onset:] - t[onset]))
    k = trim_standstill(x, fs)
    # The deviation exceeds ~6 sigma = 0.3 deg within a few samples of the true onset.
    assert onset <= k <= onset + 3
    with pytest.raises(ValueError, match="never leaves"):
        trim_standstill(np.full(300, 1.0), fs, threshold=0.5)


def test_split_cycles_half_open() -> None:
    x = np.arange(10.0)
    cycles = split_cycles(x, [1, 4, 9])
    assert [c.tolist() for c in cycles] == [[1, 2, 3], [4, 5, 6, 7, 8]]
    with pytest.raises(ValueError, match="strictly increasing"):
        split_cycles(x, [4, 4])
    with pytest.raises(ValueError, match="span"):
        split_cycles(x, [0, 11])
    np.testing.assert_array_equal(events_from_times([1.52, 1.66, 2.74], 100.0, t0=1.52), [0, 14, 122])


def test_peak_events_match_hand_labelled_stride_borders(external_dir: Path) -> None:
    # gaitmap's stride borders are hand-labelled minima of the medio-lateral gyroscope; in its sensor
    # frame that is -gyr_y of either foot (columns 9 and 10), i.e. the gyr_y maxima.
    data, borders = load_gaitmap(external_dir)
    for foot, col in (("left", 9), ("right", 10)):
        ev = find_cycle_events(data[:, col], GAITMAP_FS, min_period_s=0.8, kind="max")
        # The end of the very last stride is where the foot comes to rest after the walk: no swing
        # follows, so there is no gyroscope peak to find there.  Every other border is a peak.
        labelled = np.unique(borders[foot].ravel())[:-1]
        nearest = np.array([np.min(np.abs(ev - b)) for b in labelled])
        # Every such labelled border is found within 2 samples (10 ms).
        assert np.all(nearest <= 2), (foot, nearest.max())
        cycles = split_cycles(data[:, col], borders[foot][0, 0:1].tolist() + borders[foot][:, 1].tolist())
        np.testing.assert_array_equal([c.size for c in cycles], np.diff(borders[foot][:, 1], prepend=
                                      borders[foot][0, 0]))


def test_c3d_gait_events_split_a_real_knee_cycle(external_dir: Path) -> None:
    c = ezc3d.c3d(str(external_dir / "kineticstoolkit" / "walk.c3d"))
    labels = c["parameters"]["POINT"]["LABELS"]["value"]
    fs = float(c["parameters"]["POINT"]["RATE"]["value"][0])
    knee = c["data"]["points"][0, labels.index("RKneeAngles"), :]
    t0 = c["header"]["points"]["first_frame"] / fs
    ev = c["parameters"]["EVENT"]
    times = ev["TIMES"]["value"][1]
    strikes = [t for t, ctx, lab in zip(times, ev["CONTEXTS"]["value"], ev["LABELS"]["value"], strict=True)
               if ctx == "Right" and lab == "Foot Strike"]
    idx = events_from_times(strikes, fs, t0=t0)
    (cycle,) = split_cycles(knee, idx)
    # Right foot strikes at 1.6605 s and 2.74 s: a 1.08 s gait cycle at 100 Hz.
    assert cycle.size == 108
    # Swing-phase peak knee flexion occurs at ~60-75 % of the gait cycle in healthy walking.
    assert 0.6 < np.argmax(cycle) / cycle.size < 0.8
