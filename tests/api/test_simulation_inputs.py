"""Issue 19 item 3, honest inputs: a simulation never falls back to the synthetic reference stroke in
silence, and its result says what it rests on — the recordings, and the athlete's height, mass and
sex with where each came from (the athlete's sex reaches the de Leva segment tables)."""

from __future__ import annotations

import numpy as np
from xcski import io as readers
from xcski.engines.simulation.synthetic import synthetic_session

from ..conftest import EXTERNAL
from ..support import wait_job


def _athlete_session(client, h):  # type: ignore[no-untyped-def]
    athlete = client.post(
        "/api/v1/athletes", json={"name": "Ida", "sex": "female", "height_m": 1.70, "mass_kg": 62}, headers=h
    ).json()
    session = client.post(
        "/api/v1/sessions", json={"athlete_id": athlete["id"], "date": "2026-12-01"}, headers=h
    ).json()
    return athlete, session


def _upload(client, h, sid: int, path):  # type: ignore[no-untyped-def]
    r = client.post(
        f"/api/v1/sessions/{sid}/trials", files={"file": (path.name, path.read_bytes())}, headers=h
    )
    assert r.status_code == 201, r.text
    return r.json()


def test_no_binding_forces_is_refused_unless_the_reference_stroke_is_chosen(client, admin_headers) -> None:  # type: ignore[no-untyped-def]
    h = admin_headers
    _, session = _athlete_session(client, h)
    walking = _upload(client, h, session["id"], EXTERNAL / "opensim-core" / "walking2.c3d")
    for trial_ids in ([], [walking["id"]]):
        r = client.post(
            "/api/v1/jobs",
            json={"kind": "simulation", "params": {"strokes": 2}, "trial_ids": trial_ids},
            headers=h,
        )
        assert r.status_code == 422, r.text
        assert "binding-force recording" in r.json()["detail"] and "reference stroke" in r.json()["detail"]
    assert "c3d alone" in r.json()["detail"]  # the c3d-only case says why the c3d is not enough
    assert client.get("/api/v1/jobs", headers=h).json()["total"] == 0  # nothing was queued
    r = client.post(
        "/api/v1/jobs",
        json={"kind": "simulation", "params": {"strokes": 2, "reference_stroke": True}},
        headers=h,
    )
    assert r.status_code == 202, r.text
    job = wait_job(client, h, r.json()["id"], timeout=300)
    assert job["status"] == "succeeded", job
    (used,) = job["result_summary"]["inputs_used"]
    assert used["kind"] == "reference" and "synthetic" in used["name"]
    # no athlete behind a run without recordings: the values are the preset's, and it says so
    values = job["result_summary"]["athlete_values"]
    assert all("preset default" in v["source"] for v in values.values())
    assert values["sex"]["value"] == "male" and values["height"]["value"] == 1.83  # Table 2.2 defaults


def test_the_athletes_values_and_sex_reach_the_simulation(client, admin_headers, tmp_path) -> None:  # type: ignore[no-untyped-def]
    h = admin_headers
    _, session = _athlete_session(client, h)
    ski = synthetic_session(
        strokes=4, model=1, preset="thesis", seed=2, overrides={"mass": 62.0, "height": 1.7}
    )
    forces = tmp_path / "binding_forces.txt"
    readers.write_binding_force(
        forces, np.arange(ski.left_force.shape[0]) / ski.force_rate, ski.left_force, ski.right_force
    )
    trial = _upload(client, h, session["id"], forces)
    r = client.post(
        "/api/v1/jobs",
        json={"kind": "simulation", "params": {"strokes": 4}, "trial_ids": [trial["id"]]},
        headers=h,
    )
    assert r.status_code == 202, r.text
    job = wait_job(client, h, r.json()["id"], timeout=300)
    assert job["status"] == "succeeded", job
    summary = job["result_summary"]
    assert summary["inputs_used"] == [
        {"id": trial["id"], "name": "binding_forces.txt", "kind": "binding_force"}
    ]
    values = summary["athlete_values"]
    assert values == {
        "height": {"value": 1.7, "source": "athlete record"},
        "mass": {"value": 62.0, "source": "athlete record"},
        "sex": {"value": "female", "source": "athlete record"},
    }
    assert summary["params"]["sex"] == "female" and summary["params"]["height"] == 1.7
    log = client.get(f"/api/v1/jobs/{job['id']}/log", headers=h).text
    assert "sex female (athlete record)" in log
    # a parameter wins over the record, and says so
    r = client.post(
        "/api/v1/jobs",
        json={
            "kind": "simulation",
            "params": {"strokes": 4, "athlete": {"sex": "male"}},
            "trial_ids": [trial["id"]],
        },
        headers=h,
    )
    job = wait_job(client, h, r.json()["id"], timeout=300)
    assert job["result_summary"]["athlete_values"]["sex"] == {"value": "male", "source": "parameter"}
