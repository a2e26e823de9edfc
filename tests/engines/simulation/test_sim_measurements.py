"""Measurement path: segmentation, μ (eq. 2.24), leg Euler angles, simulation from measured arrays."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from xcski.engines.simulation import Measurements, leg_euler_angles, segment_strokes, simulate
from xcski.engines.simulation.measurements import friction_coefficient
from xcski.engines.simulation.synthetic import synthetic_session


@pytest.fixture(scope="module")
def session():  # noqa: ANN201
    return synthetic_session(strokes=6, model=2, preset="field", noise_n=5.0, seed=1)


def test_synthetic_session_shapes(session) -> None:  # noqa: ANN001
    n = session.left_force.shape[0]
    assert session.left_force.shape == session.right_force.shape == (n, 3)
    assert session.force_rate == 1000.0
    assert set(session.markers) == {f"{s}_{j}" for s in ("left", "right") for j in ("ankle", "knee", "hip")}
    assert session.glide_sides == ["left", "right"] * 3
    # noise is there: the air phase of a ski is zero-mean noise of ≈ 5 N
    quiet = session.left_force[np.abs(session.left_force[:, 2]) < 25, 2]
    assert 3.0 < np.std(quiet) < 7.0


def test_segmentation_finds_the_true_strokes(session) -> None:  # noqa: ANN001
    strokes = segment_strokes(session.left_force, session.right_force, session.force_rate)
    assert [s.glide for s in strokes] == session.glide_sides[: len(strokes)]
    assert len(strokes) == 6
    starts = np.array([s.start for s in strokes]) / session.force_rate
    np.testing.assert_allclose(starts, session.stroke_starts, atol=0.005)
    with pytest.raises(ValueError, match="shape"):
        segment_strokes(session.left_force[:, :2], session.right_force, 1000.0)
    with pytest.raises(ValueError, match="no complete stroke"):
        segment_strokes(session.left_force, session.left_force * 0, 1000.0)


def test_friction_ratio_recovered(session) -> None:  # noqa: ANN001
    strokes = segment_strokes(session.left_force, session.right_force, session.force_rate)
    s = strokes[2]
    force = (session.left_force if s.glide == "left" else session.right_force)[s.start : s.stop]
    assert friction_coefficient(force) == pytest.approx(session.friction_ratio, abs=0.003)


def test_leg_euler_angles_recover_known_rotations() -> None:
    rng = np.random.default_rng(5)
    n = 50
    shank = np.column_stack([rng.uniform(-0.5, 0.5, n), rng.uniform(-0.4, 0.4, n), rng.uniform(-0.3, 0.5, n)])
    flex = rng.uniform(0.2, 1.2, n)
    A2 = Rotation.from_euler("ZXY", shank).as_matrix()
    A3 = A2 @ Rotation.from_euler("Y", -flex[:, None]).as_matrix().reshape(n, 3, 3)  # hinge about the y axis
    ankle = rng.normal(size=(n, 3))
    knee = ankle + 0.45 * A2[:, :, 2]
    hip = knee + 0.43 * A3[:, :, 2]
    lower, upper = leg_euler_angles(ankle, knee, hip)
    np.testing.assert_allclose(lower, shank, atol=1e-10)
    np.testing.assert_allclose(upper[:, :2], shank[:, :2], atol=1e-10)
    np.testing.assert_allclose(upper[:, 2], shank[:, 2] - flex, atol=1e-10)
    with pytest.raises(ValueError, match="straight"):
        leg_euler_angles(ankle, knee, knee + (knee - ankle))


def test_simulation_from_measurements_reproduces_the_source(session) -> None:  # noqa: ANN001
    meas = Measurements(
        force_rate=session.force_rate,
        left_force=session.left_force,
        right_force=session.right_force,
        marker_rate=session.marker_rate,
        markers=session.markers,
    )
    res = simulate(
        model=2,
        preset="field",
        strokes=6,
        measurements=meas,
        overrides={"skating_angle_deg": session.skating_angle_deg},
    )
    assert res.params["mu"] == pytest.approx(session.friction_ratio, abs=0.003)
    summary = res.summary()
    json.dumps(summary)
    agree = summary["force_agreement"]
    assert agree["pearson_r_total"] > 0.97
    assert agree["pearson_r"]["vertical"] > 0.97
    points = summary["point_agreement"]
    assert points["ankle"]["XZ"] is None  # the ankle stays on flat snow: nothing to correlate
    for joint in ("knee", "hip"):
        assert points[joint]["XZ"] > 0.95
    for joint in ("ankle", "knee", "hip"):
        assert points[joint]["XY"] > 0.95
    ba = agree["bland_altman_total"]
    assert ba["lower"] < ba["bias"] < ba["upper"]
    assert abs(ba["bias"]) < 50.0


def test_model2_without_markers_is_a_clear_error(session) -> None:  # noqa: ANN001
    meas = Measurements(force_rate=1000.0, left_force=session.left_force, right_force=session.right_force)
    with pytest.raises(ValueError, match="model 2 needs ankle, knee and hip markers"):
        simulate(model=2, measurements=meas)
    # model 1 needs only the binding forces
    res = simulate(model=1, preset="field", strokes=4, measurements=meas)
    assert res.stroke_start.size == 4
    assert res.measured_force is not None and res.measured_force.shape == res.ankle_force.shape
