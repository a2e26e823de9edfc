"""Issue 19 items 4 and 6: every job belongs to a session and an athlete, so a session lists all its
analyses (those that read no recording too) and an athlete all of theirs; a session's delete takes
its jobs and their result files; a finished job can be deleted on its own; an athlete can be archived
and brought back with everything kept."""

from __future__ import annotations

from ..conftest import EXTERNAL
from ..support import wait_job


def _athlete(client, h, name: str):  # type: ignore[no-untyped-def]
    r = client.post(
        "/api/v1/athletes", json={"name": name, "sex": "female", "height_m": 1.70, "mass_kg": 62}, headers=h
    )
    assert r.status_code == 201, r.text
    return r.json()


def _session(client, h, athlete_id: int, date: str):  # type: ignore[no-untyped-def]
    r = client.post("/api/v1/sessions", json={"athlete_id": athlete_id, "date": date}, headers=h)
    assert r.status_code == 201, r.text
    return r.json()


def _ids(client, h, **filters: int) -> list[int]:  # type: ignore[no-untyped-def]
    r = client.get("/api/v1/jobs", params=filters, headers=h)
    assert r.status_code == 200, r.text
    return [j["id"] for j in r.json()["items"]]


def _reference_run(client, h, session_id: int):  # type: ignore[no-untyped-def]
    body = {
        "kind": "simulation",
        "params": {"strokes": 2, "reference_stroke": True},
        "session_id": session_id,
    }
    r = client.post("/api/v1/jobs", json=body, headers=h)
    assert r.status_code == 202, r.text
    return r.json()


def test_a_job_without_recordings_is_listed_on_its_session_and_goes_with_it(  # type: ignore[no-untyped-def]
    client, admin_headers, settings
) -> None:
    h = admin_headers
    ida = _athlete(client, h, "Ida")
    first, second = (_session(client, h, ida["id"], d) for d in ("2026-12-01", "2026-12-08"))
    job = _reference_run(client, h, first["id"])
    assert (job["session_id"], job["athlete_id"]) == (first["id"], ida["id"])
    done = wait_job(client, h, job["id"], timeout=300)
    assert done["status"] == "succeeded", done
    # started for Ida's session: her record's height and mass, not the preset's (Table 2.2: 1.83 m)
    values = done["result_summary"]["athlete_values"]
    assert values["height"] == {"value": 1.70, "source": "athlete record"}, values
    assert values["mass"]["value"] == 62 and values["sex"]["value"] == "female"

    assert _ids(client, h, session_id=first["id"]) == [job["id"]]
    assert _ids(client, h, session_id=second["id"]) == []
    assert _ids(client, h, athlete_id=ida["id"]) == [job["id"]]
    files = list(settings.results_dir.glob(f"{job['id']}-*.npz"))
    assert files, "the simulation stored its arrays"

    assert client.delete(f"/api/v1/sessions/{first['id']}", headers=h).status_code == 204
    assert client.get(f"/api/v1/jobs/{job['id']}", headers=h).status_code == 404
    assert not any(f.exists() for f in files)
    assert client.get(f"/api/v1/sessions/{second['id']}", headers=h).status_code == 200


def test_the_session_named_must_be_the_recordings_athletes(client, admin_headers) -> None:  # type: ignore[no-untyped-def]
    h = admin_headers
    ida, eva = _athlete(client, h, "Ida"), _athlete(client, h, "Eva")
    ida_session = _session(client, h, ida["id"], "2026-12-01")
    eva_session = _session(client, h, eva["id"], "2026-12-01")
    walking = EXTERNAL / "opensim-core" / "walking2.c3d"
    r = client.post(
        f"/api/v1/sessions/{eva_session['id']}/trials",
        files={"file": (walking.name, walking.read_bytes())},
        headers=h,
    )
    assert r.status_code == 201, r.text
    body = {"kind": "selftest", "params": {"steps": 1, "seconds": 0}, "trial_ids": [r.json()["id"]]}
    refused = client.post("/api/v1/jobs", json={**body, "session_id": ida_session["id"]}, headers=h)
    assert refused.status_code == 422 and "another athlete" in refused.json()["detail"], refused.text
    assert client.post("/api/v1/jobs", json={**body, "session_id": 2**31 - 1}, headers=h).status_code == 404
    # without a session named: the one session its recordings belong to
    derived = client.post("/api/v1/jobs", json=body, headers=h).json()
    assert (derived["session_id"], derived["athlete_id"]) == (eva_session["id"], eva["id"])


def test_a_finished_job_can_be_deleted_a_queued_one_not(client, admin_headers, settings) -> None:  # type: ignore[no-untyped-def]
    h = admin_headers
    ida = _athlete(client, h, "Ida")
    session = _session(client, h, ida["id"], "2026-12-01")
    job = wait_job(client, h, _reference_run(client, h, session["id"])["id"], timeout=300)
    assert job["status"] == "succeeded"
    files = list(settings.results_dir.glob(f"{job['id']}-*.npz"))
    assert files
    assert client.delete(f"/api/v1/jobs/{job['id']}", headers=h).status_code == 204
    assert client.get(f"/api/v1/jobs/{job['id']}", headers=h).status_code == 404
    assert not any(f.exists() for f in files)
    assert client.get(f"/api/v1/sessions/{session['id']}", headers=h).status_code == 200

    long = client.post(
        "/api/v1/jobs", json={"kind": "selftest", "params": {"steps": 50, "seconds": 20}}, headers=h
    ).json()
    r = client.delete(f"/api/v1/jobs/{long['id']}", headers=h)
    assert r.status_code == 409 and "cancel it first" in r.json()["detail"], r.text
    assert client.post(f"/api/v1/jobs/{long['id']}/cancel", headers=h).status_code in (200, 202)


def test_an_archived_athlete_leaves_the_roster_with_everything_kept(client, admin_headers) -> None:  # type: ignore[no-untyped-def]
    h = admin_headers
    ida, eva = _athlete(client, h, "Ida"), _athlete(client, h, "Eva")
    _session(client, h, ida["id"], "2026-12-01")

    def roster(**q: str) -> list[str]:
        return [a["name"] for a in client.get("/api/v1/athletes", params=q, headers=h).json()["items"]]

    assert roster() == ["Eva", "Ida"]
    r = client.patch(f"/api/v1/athletes/{ida['id']}", json={"archived": True}, headers=h)
    assert r.status_code == 200 and r.json()["archived"] is True, r.text
    assert roster() == ["Eva"] and roster(archived="true") == ["Ida"]
    kept = client.get(f"/api/v1/athletes/{ida['id']}", headers=h).json()
    assert kept["session_count"] == 1
    assert (
        client.patch(f"/api/v1/athletes/{ida['id']}", json={"archived": None}, headers=h).status_code == 422
    )
    client.patch(f"/api/v1/athletes/{ida['id']}", json={"archived": False}, headers=h)
    assert roster() == ["Eva", "Ida"] and roster(archived="true") == []
    assert eva["archived"] is False
