"""Stroke segmentation from ski/ankle marker trajectories (§3.3): touch-downs by the skis' vertical lift."""

from __future__ import annotations

import numpy as np
import pytest
from xcski.engines.simulation import Measurements, segment_strokes, segment_strokes_from_markers
from xcski.engines.simulation.measurements import prepare_measurements
from xcski.engines.simulation.synthetic import synthetic_session


@pytest.fixture(scope="module")
def session():  # noqa: ANN201
    return synthetic_session(strokes=6, model=2, preset="field", noise_n=5.0, marker_noise_m=0.001, seed=3)


def test_markers_find_the_true_strokes_of_the_synthetic_session(session) -> None:  # noqa: ANN001
    strokes = segment_strokes_from_markers(
        session.markers["left_ankle"], session.markers["right_ankle"], session.marker_rate
    )
    # the last stroke has no closing touch-down in the markers (the next ski is never marked)
    assert len(strokes) == len(session.stroke_starts) - 1
    assert [s.glide for s in strokes] == session.glide_sides[: len(strokes)]
    starts = np.array([s.start for s in strokes]) / session.marker_rate
    stops = np.array([s.stop for s in strokes]) / session.marker_rate
    np.testing.assert_allclose(starts, session.stroke_starts[:-1], atol=0.003)
    np.testing.assert_allclose(stops, session.stroke_starts[1:], atol=0.003)


def _two_skis(
    rate: float, period: float, double_support: float, rise_per_s: float, seed: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Both ankles always visible: on a rising track while on the snow, a half-sine lift of 6 cm in the air
    (the ski leaves and meets the snow at a finite vertical speed, 0.06·π/air ≈ 0.4 m/s).

    Left touches down at 0.1 + 2kT, right at 0.1 + (2k+1)T; each ski lifts ``double_support`` after the
    other touches down.
    """
    t = np.arange(0.0, 0.1 + 8 * period + 0.2, 1.0 / rate)
    track = rise_per_s * t
    touch = 0.1 + period * np.arange(-2, 10)
    markers = []
    for side in (0, 1):
        mine = touch[(np.arange(touch.size) % 2) == side]
        z = track.copy()
        for td in mine:
            lift_off = td + period + double_support
            air = 2 * period - period - double_support  # until this ski's next touch-down
            tau = (t - lift_off) / air
            inside = (tau > 0) & (tau < 1)
            z[inside] += 0.06 * np.sin(np.pi * tau[inside])
        lateral = (1 if side == 0 else -1) * 0.2 * np.sin(np.pi * t / period)
        markers.append(np.column_stack([4.8 * t, lateral, z + 0.08]))
    rng = np.random.default_rng(seed)
    markers = [m + rng.normal(0.0, 0.001, m.shape) for m in markers]
    return markers[0], markers[1], touch[(touch > 0.05) & (touch < t[-1] - 0.05)]


@pytest.mark.parametrize("seed", [2, 3, 5])
def test_markers_find_touch_downs_on_a_rising_track(seed: int) -> None:
    rate = 200.0
    left, right, touch = _two_skis(rate, 0.55, 0.08, rise_per_s=0.24, seed=seed)
    strokes = segment_strokes_from_markers(left, right, rate, force_rate=1000.0)
    starts = np.array([s.start for s in strokes]) / 1000.0
    # 1 mm marker noise at 200 Hz: within two marker samples
    np.testing.assert_allclose(starts, touch[:-1], atol=2.0 / rate)
    # left touches down at 0.1 s, so the strokes alternate starting with a left glide
    assert [s.glide for s in strokes] == [("left", "right")[k % 2] for k in range(len(strokes))]
    # a too-high lift threshold sees both skis always "on the snow": no touch-down at all
    with pytest.raises(ValueError, match="no complete stroke"):
        segment_strokes_from_markers(left, right, rate, lift=0.5)


def test_marker_segmentation_in_prepare_measurements_agrees_with_forces(session) -> None:  # noqa: ANN001
    base = dict(
        force_rate=session.force_rate,
        left_force=session.left_force,
        right_force=session.right_force,
        marker_rate=session.marker_rate,
        markers=session.markers,
    )
    by_markers = prepare_measurements(Measurements(**base, segmentation="markers"), model=2)
    by_force = segment_strokes(session.left_force, session.right_force, session.force_rate)
    assert len(by_markers.strokes) == 5
    for a, b in zip(by_markers.strokes, by_force, strict=False):
        assert a.glide == b.glide
        assert abs(a.start - b.start) <= 3 and abs(a.stop - b.stop) <= 3
    assert by_markers.sides == [1, -1, 1, -1, 1]


def test_marker_segmentation_bad_input(session) -> None:  # noqa: ANN001
    with pytest.raises(ValueError, match="shape"):
        segment_strokes_from_markers(np.zeros((10, 2)), np.zeros((10, 3)), 100.0)
    with pytest.raises(ValueError, match="same length"):
        segment_strokes_from_markers(np.zeros((10, 3)), np.zeros((11, 3)), 100.0)
    with pytest.raises(ValueError, match="rate"):
        segment_strokes_from_markers(np.zeros((10, 3)), np.zeros((10, 3)), 0.0)
    meas = Measurements(
        force_rate=session.force_rate,
        left_force=session.left_force,
        right_force=session.right_force,
        segmentation="wheels",
    )
    with pytest.raises(ValueError, match="segmentation"):
        prepare_measurements(meas, model=1)
    meas = Measurements(
        force_rate=session.force_rate,
        left_force=session.left_force,
        right_force=session.right_force,
        segmentation="markers",
    )
    with pytest.raises(ValueError, match="needs markers"):
        prepare_measurements(meas, model=1)
