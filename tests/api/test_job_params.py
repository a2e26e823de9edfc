"""Job parameters are checked when the job is submitted: a bad one is a 422 that says what is
accepted, and no job row is written (before, a misspelt override was a 202 and then a failed job)."""

from __future__ import annotations


def test_a_misspelt_simulation_override_is_a_422_naming_the_valid_keys(client, admin_headers) -> None:
    h = admin_headers
    r = client.post(
        "/api/v1/jobs",
        json={"kind": "simulation", "params": {"overrides": {"mue": 0.03}}},
        headers=h,
    )
    assert r.status_code == 422, r.text
    detail = r.json()["detail"]
    assert "unknown override 'mue'" in detail
    for valid in ("'mu'", "'cd_a'", "'skating_angle_deg'"):
        assert valid in detail
    assert client.get("/api/v1/jobs", headers=h).json()["total"] == 0


def test_a_sweep_outside_the_parameter_table_is_a_422_with_the_range(client, admin_headers) -> None:
    r = client.post(
        "/api/v1/jobs",
        json={"kind": "simulation", "params": {"sweep": {"mu": [0.02, 5.0]}}},
        headers=admin_headers,
    )
    assert r.status_code == 422, r.text
    assert "sweep mu: 5.0 is outside" in r.json()["detail"]


def test_job_kinds_give_the_titles_the_dashboard_shows(client, admin_headers) -> None:
    kinds = {k["kind"]: k["title"] for k in client.get("/api/v1/job-kinds", headers=admin_headers).json()}
    assert kinds["simulation"] == "Stroke forces (simulation)"
    assert kinds["baseline_build"] == "Build baseline"
    assert kinds["dtw_compare"] == "Baseline comparison (DTW)"
    assert kinds["pole_analysis"] == "Pole angles"
    assert kinds["selftest"] == "Self-test of the job queue"
