"""Yeadon (1990) inertia through the `yeadon` package, checked against yeadon's own solids."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yeadon
from xcski.engines.simulation import simulate
from xcski.engines.simulation.engine import build_segments
from xcski.engines.simulation.presets import resolve_params
from xcski.engines.simulation.yeadon_inertia import yeadon_segment_set

MALE1 = str(Path(__file__).parent / "data" / "yeadon_male1.txt")


def _vec(v: object) -> np.ndarray:
    return np.asarray(v, dtype=float).reshape(3)


def _lump(solids: list[tuple[float, np.ndarray, np.ndarray]]) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass, CoM and inertia about the CoM of (mass, CoM, inertia about own CoM) parts (parallel axis)."""
    m = sum(p[0] for p in solids)
    c = sum(p[0] * p[1] for p in solids) / m
    inertia = np.zeros((3, 3))
    for mi, ci, Ii in solids:
        d = ci - c
        inertia += Ii + mi * (d @ d * np.eye(3) - np.outer(d, d))
    return m, c, inertia


@pytest.fixture(scope="module")
def human() -> yeadon.Human:
    return yeadon.Human(MALE1)


def _axes(inertia: np.ndarray) -> np.ndarray:
    """Moments about our axes: forward (yeadon ±y), knee hinge (yeadon x, mediolateral), long (z)."""
    fwd, lat, lon = np.array([0.0, 1.0, 0.0]), np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])
    return np.array([fwd @ inertia @ fwd, lat @ inertia @ lat, lon @ inertia @ lon])


def test_yeadon_masses_and_inertia_match_yeadon(human: yeadon.Human) -> None:
    seg = yeadon_segment_set(MALE1)
    # the skier's mass is yeadon's whole-body mass (ski excluded)
    assert seg.masses[1] + seg.masses[2] == pytest.approx(human.mass, rel=1e-12)
    # body 2 = J2 (shank + foot), rebuilt from its stadium solids
    m2, c2, I2 = _lump([(s.mass, _vec(s.center_of_mass), np.asarray(s.inertia)) for s in human.J2.solids])
    assert seg.masses[1] == pytest.approx(m2, rel=1e-12)
    np.testing.assert_allclose(np.diag(seg.inertias[1]), _axes(I2), rtol=1e-10)
    # body 3 = J1's solids + every other segment as a point mass at the hip joint centre (J1's origin)
    hip = _vec(human.J1.pos)
    rest = sum(s.mass for s in human.segments if s.label not in (human.J1.label, human.J2.label))
    parts = [(s.mass, _vec(s.center_of_mass), np.asarray(s.inertia)) for s in human.J1.solids]
    m3, c3, I3 = _lump([*parts, (rest, hip, np.zeros((3, 3)))])
    assert seg.masses[2] == pytest.approx(m3, rel=1e-12)
    np.testing.assert_allclose(np.diag(seg.inertias[2]), _axes(I3), rtol=1e-10)
    for inertia in seg.inertias[1:]:
        off = inertia - np.diag(np.diag(inertia))
        assert np.max(np.abs(off)) < 1e-12 * np.max(inertia)
    # geometry: lengths between yeadon's joint centres; CoMs on the segment axes
    knee = _vec(human.J2.pos)
    assert seg.thigh_length == pytest.approx(np.linalg.norm(hip - knee), rel=1e-12)
    assert knee[2] - (seg.shank_length - seg.shank_com_from_ankle) == pytest.approx(c2[2], abs=1e-12)
    assert knee[2] + seg.thigh_com_from_knee == pytest.approx(c3[2], abs=1e-12)
    # ankle above the heel: the leg's CoM lies between knee and ankle
    assert 0.0 < seg.shank_com_from_ankle < seg.shank_length


def test_yeadon_mass_override_rescales_densities(human: yeadon.Human) -> None:
    base = yeadon_segment_set(MALE1)
    heavy = yeadon_segment_set(MALE1, mass=70.0)
    k = 70.0 / human.mass
    np.testing.assert_allclose(heavy.masses[1:], k * base.masses[1:], rtol=1e-12)
    np.testing.assert_allclose(heavy.inertias[1:], k * base.inertias[1:], rtol=1e-12)
    assert heavy.shank_com_from_ankle == pytest.approx(base.shank_com_from_ankle, rel=1e-12)
    assert heavy.masses[0] == base.masses[0]


def test_yeadon_params_and_run(human: yeadon.Human) -> None:
    params = resolve_params(1, "field", 1, {"yeadon_measurements": MALE1})
    assert params["mass"] == pytest.approx(human.mass, rel=1e-12)
    # a dict of the measurements gives the same set as the file
    as_dict = resolve_params(1, "field", 1, {"yeadon_measurements": dict(human.meas)})
    np.testing.assert_allclose(build_segments(as_dict).inertias, build_segments(params).inertias, rtol=1e-12)
    res = simulate(model=2, preset="field", strokes=1, overrides={"yeadon_measurements": MALE1})
    seg = yeadon_segment_set(MALE1)
    np.testing.assert_allclose(res.masses, seg.masses, rtol=1e-12)
    assert np.max(res.constraint_violation) < 1e-6
    # without measurements the de Leva set is used (a different mass split)
    deleva = build_segments(resolve_params(1, "field", 1, {"mass": float(human.mass)}))
    assert abs(deleva.masses[1] - seg.masses[1]) > 0.05


def test_yeadon_bad_input() -> None:
    with pytest.raises(ValueError, match="yeadon"):
        resolve_params(1, "field", 1, {"yeadon_measurements": "/nonexistent/measurements.txt"})
    with pytest.raises(ValueError, match="yeadon_measurements"):
        resolve_params(1, "field", 1, {"yeadon_measurements": 3.0})
