"""A parameter sweep inside one simulation job (issue 8), on the local pool: every variant of the grid,
its table, figure and the physics of friction; bad grids are refused at enqueue time."""

from __future__ import annotations

import base64

import numpy as np

from ..support import wait_job


def _plotly_array(value) -> np.ndarray:
    # plotly 6 writes numeric arrays as typed binary: {"dtype", "bdata" (base64), "shape"}.
    if isinstance(value, dict):
        flat = np.frombuffer(base64.b64decode(value["bdata"]), dtype=value["dtype"])
        shape = [int(n) for n in str(value.get("shape", flat.size)).split(",")]
        return flat.reshape(shape)
    return np.array(value, dtype=float)


def test_simulation_job_sweeps_a_friction_by_drag_grid(client, admin_headers) -> None:
    h = admin_headers
    mus = [0.02, 0.04, 0.06]
    cdas = [0.2, 0.4]
    r = client.post(
        "/api/v1/jobs",
        json={
            "kind": "simulation",
            "params": {
                "model": 1,
                "strokes": 2,
                "reference_stroke": True,
                "sweep": {"cd_a": cdas, "mu": mus},
            },
        },
        headers=h,
    )
    assert r.status_code == 202, r.text
    job = wait_job(client, h, r.json()["id"], timeout=300)
    assert job["status"] == "succeeded", job
    sweep = job["result_summary"]["sweep"]
    assert sweep["keys"] == ["mu", "cd_a"] and sweep["variants"] == 6
    assert sweep["ran_on"].startswith(
        "sequential"
    )  # the local pool: the job itself is the parallel unit
    table = client.get(f"/api/v1/jobs/{job['id']}/tables/sweep", headers=h).json()
    assert table["columns"][:2] == ["mu", "cd_a_m2"]  # units in the column names
    rows = np.array(table["rows"], dtype=float)
    assert [tuple(r) for r in rows[:, :2]] == [(m, c) for m in mus for c in cdas]
    mean = rows[:, 2].reshape(len(mus), len(cdas))
    # Physics (eq. 2.23-2.24): more friction or more drag with the same propulsion only slows the skier.
    assert np.all(np.diff(mean, axis=0) < 0) and np.all(np.diff(mean, axis=1) < 0)
    best = sweep["fastest"]
    assert (
        best["changes"] == {"mu": 0.02, "cd_a": 0.2}
        and best["mean_speed"] == mean.max()
    )
    np.testing.assert_allclose(
        rows[:, 4], rows[:, 2] - job["result_summary"]["mean_speed"], atol=1e-12
    )
    # The sweep and the interactive what-if are the same computation (reduced path, same stored run).
    one = client.post(
        f"/api/v1/jobs/{job['id']}/what-if", json={"mu": 0.04, "cd_a": 0.4}, headers=h
    ).json()
    np.testing.assert_allclose(one["summary"]["mean_speed"], mean[1, 1], rtol=1e-9)
    fig = client.get(f"/api/v1/jobs/{job['id']}/figures/sweep", headers=h).json()
    assert fig["data"][0]["type"] == "heatmap"
    np.testing.assert_allclose(_plotly_array(fig["data"][0]["z"]), mean.T)
    csv = client.get(
        f"/api/v1/jobs/{job['id']}/tables/sweep?format=csv", headers=h
    ).text
    assert (
        csv.splitlines()[0]
        == "mu,cd_a_m2,mean_speed_m_per_s,final_speed_m_per_s,change_of_mean_speed_m_per_s"
    )


def test_bad_sweep_grids_are_refused_before_anything_runs(
    client, admin_headers
) -> None:
    h = admin_headers
    for grid, words in (
        ({"strokes": [1, 2]}, "sweep"),
        ({"mu": []}, "at least one"),
        ({"mu": [0.02, 2.0]}, "outside"),
        ({"mu": [0.02, 0.02]}, "repeat"),
        (
            {"slope_deg": [1.0, 2.0]},
            "needs terrain 'slope'",
        ),  # the thesis preset's z(t) terrain
        (
            {
                "mu": [0.01 * i for i in range(1, 31)],
                "cd_a": [0.1 * i for i in range(1, 21)],
            },
            "600 combinations",
        ),
    ):
        r = client.post(
            "/api/v1/jobs",
            json={"kind": "simulation", "params": {"reference_stroke": True, "sweep": grid}},
            headers=h,
        )
        assert r.status_code == 422, (grid, r.text)
        assert words in r.json()["detail"], (grid, r.json())


def test_a_slope_sweep_on_the_field_preset_draws_speed_against_the_grade(
    client, admin_headers
) -> None:
    h = admin_headers
    slopes = [0.0, 1.5, 3.0]
    r = client.post(
        "/api/v1/jobs",
        json={
            "kind": "simulation",
            "params": {
                "preset": "field",
                "strokes": 2,
                "reference_stroke": True,
                "sweep": {"slope_deg": slopes},
            },
        },
        headers=h,
    )
    assert r.status_code == 202, r.text
    job = wait_job(client, h, r.json()["id"], timeout=300)
    assert job["status"] == "succeeded", job
    rows = np.array(
        client.get(f"/api/v1/jobs/{job['id']}/tables/sweep", headers=h).json()["rows"],
        dtype=float,
    )
    assert list(rows[:, 0]) == slopes
    # Uphill, gravity's component m·g·sin(slope) opposes the same propulsion: the skier only slows.
    assert np.all(np.diff(rows[:, 1]) < 0)
    fig = client.get(f"/api/v1/jobs/{job['id']}/figures/sweep", headers=h).json()
    assert fig["data"][0]["type"] == "scatter"
    assert "slope" in fig["layout"]["xaxis"]["title"]["text"]
