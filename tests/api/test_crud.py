"""Athletes and sessions: pagination, search, date filters, and a confirmed cascading delete."""

from __future__ import annotations

from pathlib import Path

from ..conftest import EXTERNAL


def test_pagination_and_search(client, admin_headers) -> None:
    names = [f"Skier {i:02d}" for i in range(25)] + ["Therese Johaug"]
    for name in names:
        assert client.post("/api/v1/athletes", json={"name": name}, headers=admin_headers).status_code == 201
    page = client.get("/api/v1/athletes?limit=10&offset=20", headers=admin_headers).json()
    assert page["total"] == 26 and page["limit"] == 10 and page["offset"] == 20
    assert len(page["items"]) == 6
    seen = []
    for offset in range(0, 26, 7):
        seen += [
            a["name"]
            for a in client.get(f"/api/v1/athletes?limit=7&offset={offset}", headers=admin_headers).json()[
                "items"
            ]
        ]
    assert sorted(seen) == sorted(names) and len(seen) == len(set(seen))
    found = client.get("/api/v1/athletes?q=johaug", headers=admin_headers).json()
    assert [a["name"] for a in found["items"]] == ["Therese Johaug"]


def test_sessions_filter_by_athlete_and_date_range(client, admin_headers) -> None:
    a = client.post(
        "/api/v1/athletes", json={"name": "A", "height_m": 1.83, "mass_kg": 80}, headers=admin_headers
    ).json()
    b = client.post("/api/v1/athletes", json={"name": "B"}, headers=admin_headers).json()
    for day in ("2026-01-05", "2026-01-12", "2026-01-19", "2026-02-02"):
        client.post(
            "/api/v1/sessions",
            json={"athlete_id": a["id"], "date": day, "place": "tunnel"},
            headers=admin_headers,
        )
    client.post("/api/v1/sessions", json={"athlete_id": b["id"], "date": "2026-01-10"}, headers=admin_headers)
    r = client.get(
        f"/api/v1/sessions?athlete_id={a['id']}&date_from=2026-01-10&date_to=2026-01-31",
        headers=admin_headers,
    ).json()
    assert [s["date"] for s in r["items"]] == ["2026-01-19", "2026-01-12"] and r["total"] == 2
    assert client.get("/api/v1/sessions", headers=admin_headers).json()["total"] == 5
    athlete = client.get(f"/api/v1/athletes/{a['id']}", headers=admin_headers).json()
    assert athlete["last_session_date"] == "2026-02-02" and athlete["session_count"] == 4
    patched = client.patch(
        f"/api/v1/athletes/{a['id']}", json={"mass_kg": 78.5}, headers=admin_headers
    ).json()
    assert patched["mass_kg"] == 78.5 and patched["height_m"] == 1.83
    bad = client.post("/api/v1/athletes", json={"name": "C", "height_m": 183}, headers=admin_headers)
    assert bad.status_code == 422 and "height_m" in bad.json()["detail"]  # cm instead of m


def test_deleting_an_athlete_needs_confirmation_and_removes_files(client, admin_headers, settings) -> None:
    a = client.post("/api/v1/athletes", json={"name": "To delete"}, headers=admin_headers).json()
    s = client.post(
        "/api/v1/sessions", json={"athlete_id": a["id"], "date": "2026-01-05"}, headers=admin_headers
    ).json()
    raw = (EXTERNAL / "pyomeca-ezc3d" / "Vicon.c3d").read_bytes()
    t = client.post(
        f"/api/v1/sessions/{s['id']}/trials", files={"file": ("v.c3d", raw)}, headers=admin_headers
    )
    assert t.status_code == 201
    files = [p for p in Path(settings.uploads_dir).rglob("*") if p.is_file()]
    assert len(files) == 1
    r = client.delete(f"/api/v1/athletes/{a['id']}", headers=admin_headers)
    assert r.status_code == 409 and r.json()["code"] == "confirmation_required"
    assert files[0].exists()
    assert client.delete(f"/api/v1/athletes/{a['id']}?confirm=true", headers=admin_headers).status_code == 204
    assert not files[0].exists()
    assert client.get(f"/api/v1/sessions/{s['id']}", headers=admin_headers).status_code == 404
    assert client.get(f"/api/v1/trials/{t.json()['id']}", headers=admin_headers).status_code == 404


def test_openapi_documents_every_route(client) -> None:
    spec = client.get("/openapi.json").json()
    assert client.get("/docs").status_code == 200
    for path, ops in spec["paths"].items():
        for method, op in ops.items():
            assert op.get("summary"), (method, path)


def test_job_kinds_list_every_kind_with_schema_and_defaults(client, admin_headers) -> None:
    kinds = {k["kind"]: k for k in client.get("/api/v1/job-kinds", headers=admin_headers).json()}
    assert set(kinds) == {"selftest", "simulation", "baseline_build", "dtw_compare", "pole_analysis"}
    assert kinds["simulation"]["defaults"]["strokes"] == 30  # Table 2.3: 30 strokes
    assert kinds["pole_analysis"]["defaults"]["pole_length"] > 1.0
    assert "signal" not in kinds["baseline_build"]["defaults"]  # required, no default
    assert "signal" in kinds["baseline_build"]["params_schema"]["required"]


def test_a_write_is_committed_before_its_response(client, admin_headers) -> None:
    """The session is committed inside the request (not after the response): an immediate read sees it."""
    for k in range(20):
        a = client.post("/api/v1/athletes", json={"name": f"Fast {k}"}, headers=admin_headers).json()
        assert client.get(f"/api/v1/athletes/{a['id']}", headers=admin_headers).status_code == 200
        token = client.post(
            "/api/v1/auth/login", json={"email": "admin@example.org", "password": "correct horse battery"}
        ).json()["token"]
        assert client.get("/api/v1/auth/me", headers={"Authorization": f"Bearer {token}"}).status_code == 200
