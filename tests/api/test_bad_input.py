"""Ordinary bad input answers a 4xx with a sentence, never a server error, and every error body
matches the one documented schema (ErrorOut): against `xcski serve`, over real HTTP."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest

from ..support import LiveServer, login, wait_job


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    live = LiveServer(tmp_path_factory.mktemp("bad-input") / "data").start(timeout=180)
    try:
        yield live
    finally:
        live.stop()


@pytest.fixture(scope="module")
def api(server: LiveServer) -> Iterator[httpx.Client]:
    with httpx.Client(base_url=server.url, timeout=30) as client:
        client.headers.update(login(client))
        yield client


def _error(r: httpx.Response, status: int) -> dict[str, Any]:
    assert r.status_code == status, r.text
    body = r.json()
    assert isinstance(body["detail"], str) and body["detail"], body
    assert isinstance(body["code"], str), body
    return body


@pytest.fixture(scope="module")
def athlete(api: httpx.Client) -> dict[str, Any]:
    r = api.post("/api/v1/athletes", json={"name": "Therese", "notes": "sprint"})
    assert r.status_code == 201, r.text
    return r.json()


@pytest.mark.parametrize("field", ["name", "notes"])
def test_null_for_a_required_athlete_field_is_422_and_changes_nothing(
    api: httpx.Client, athlete: dict[str, Any], field: str
) -> None:
    body = _error(api.patch(f"/api/v1/athletes/{athlete['id']}", json={field: None}), 422)
    assert field in body["detail"]
    assert body["errors"][0]["loc"] == ["body", field]
    again = api.get(f"/api/v1/athletes/{athlete['id']}").json()
    assert again[field] == athlete[field]


def test_null_clears_an_athlete_field_that_may_be_empty(api: httpx.Client, athlete: dict[str, Any]) -> None:
    r = api.patch(f"/api/v1/athletes/{athlete['id']}", json={"mass_kg": 61.5})
    assert r.status_code == 200 and r.json()["mass_kg"] == 61.5
    r = api.patch(f"/api/v1/athletes/{athlete['id']}", json={"mass_kg": None})
    assert r.status_code == 200 and r.json()["mass_kg"] is None


@pytest.mark.parametrize("field", ["date", "place", "technique", "notes"])
def test_null_for_a_required_session_field_is_422(
    api: httpx.Client, athlete: dict[str, Any], field: str
) -> None:
    new = {"athlete_id": athlete["id"], "date": "2026-12-01", "place": "Davos"}
    r = api.post("/api/v1/sessions", json=new)
    assert r.status_code == 201, r.text
    session = r.json()
    body = _error(api.patch(f"/api/v1/sessions/{session['id']}", json={field: None}), 422)
    assert field in body["detail"]
    assert api.get(f"/api/v1/sessions/{session['id']}").json() == session


@pytest.mark.parametrize("path", ["/api/v1/athletes", "/api/v1/sessions", "/api/v1/jobs"])
def test_an_offset_beyond_the_database_integer_is_422(api: httpx.Client, path: str) -> None:
    body = _error(api.get(path, params={"offset": 2**63}), 422)
    assert "offset" in body["detail"]
    assert api.get(path, params={"offset": 2**63 - 1}).json()["items"] == []


def test_the_artifact_of_a_job_whose_file_is_missing_is_410(api: httpx.Client, server: LiveServer) -> None:
    r = api.post("/api/v1/jobs", json={"kind": "selftest", "params": {"steps": 2}})
    assert r.status_code == 202, r.text
    job = wait_job(api, {}, r.json()["id"])
    assert job["status"] == "succeeded" and job["has_artifact"]
    assert api.get(f"/api/v1/jobs/{job['id']}/artifact").status_code == 200
    files = list(Path(server.data_dir, "results").glob(f"{job['id']}-*.npz"))
    assert len(files) == 1
    files[0].unlink()
    body = _error(api.get(f"/api/v1/jobs/{job['id']}/artifact"), 410)
    assert body["code"] == "file_missing"
    # the same answer as the figures and tables of that job
    assert _error(api.get(f"/api/v1/jobs/{job['id']}/figures"), 410)["code"] == "file_missing"


def test_the_openapi_documents_the_error_body_that_is_sent(api: httpx.Client) -> None:
    spec = api.get("/openapi.json").json()
    schemas = spec["components"]["schemas"]
    assert "HTTPValidationError" not in schemas
    assert set(schemas["ErrorOut"]["required"]) == {"detail", "code"}
    assert schemas["ErrorOut"]["properties"]["detail"]["type"] == "string"
    documented = 0
    for path, operations in spec["paths"].items():
        for method, op in operations.items():
            for status, response in op["responses"].items():
                if status.startswith("4"):
                    ref = response["content"]["application/json"]["schema"]["$ref"]
                    assert ref == "#/components/schemas/ErrorOut", (method, path, status)
                    documented += 1
            assert "4XX" in op["responses"], (method, path)
    assert documented > 40


@pytest.mark.parametrize("object_id", [2**31, 2**40, 2**63 - 1])
@pytest.mark.parametrize("path", ["athletes", "sessions", "trials", "jobs", "baselines"])
def test_an_id_beyond_the_id_columns_is_404_on_every_database(
    api: httpx.Client, path: str, object_id: int
) -> None:
    """The id columns are INTEGER, 32-bit on PostgreSQL: a larger id used to reach the query there and
    answer 500 ("integer out of range"); it cannot exist, so it is a 404 like any missing object."""
    _error(api.get(f"/api/v1/{path}/{object_id}"), 404)
