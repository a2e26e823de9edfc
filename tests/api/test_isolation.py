"""Team A can neither see nor guess team B's objects: every id-taking route answers 404."""

from __future__ import annotations

import re

from sqlalchemy import select
from xcski.demo.gait import write_knee_c3d
from xcski.store import accounts
from xcski.store.db import session_scope
from xcski.store.models import Job, Team

from ..support import login, wait_job


def _team_b(client, settings) -> dict[str, str]:
    with session_scope(settings.database_url) as db:
        team = accounts.create_team(db, "Team B")
        accounts.create_coach(db, team, "b@example.org", "Coach B", "password of b", role="admin")
    return login(client, "b@example.org", "password of b")


def test_every_route_hides_other_teams_objects(client, settings, admin_headers, tmp_path) -> None:
    b = _team_b(client, settings)
    athlete = client.post("/api/v1/athletes", json={"name": "B athlete"}, headers=b).json()
    session = client.post(
        "/api/v1/sessions", json={"athlete_id": athlete["id"], "date": "2026-02-01"}, headers=b
    ).json()
    trials = []
    for k in range(2):
        path = tmp_path / f"b{k}.c3d"
        write_knee_c3d(path, peak_deg=60, seed=k)
        r = client.post(
            f"/api/v1/sessions/{session['id']}/trials",
            files={"file": (path.name, path.read_bytes())},
            headers=b,
        )
        assert r.status_code == 201, r.text
        trials.append(r.json()["id"])
    job = client.post(
        "/api/v1/baselines",
        json={"athlete_id": athlete["id"], "signal": "RKneeAngles.x", "trial_ids": trials},
        headers=b,
    ).json()
    done = wait_job(client, b, job["id"])
    assert done["status"] == "succeeded", done
    baseline_id = done["result_summary"]["baseline_id"]
    token = client.post("/api/v1/tokens", json={"name": "b tool"}, headers=b).json()
    with session_scope(settings.database_url) as db:
        b_team = db.scalar(select(Team).where(Team.name == "Team B"))
        assert db.scalar(select(Job).where(Job.team_id == b_team.id)) is not None
    ids = {
        "athlete_id": athlete["id"],
        "session_id": session["id"],
        "job_id": job["id"],
        "token_id": token["id"],
        "trial_id": trials[0],
        "coach_id": 2,
        "baseline_id": baseline_id,
    }
    # Bodies that would be valid for the owner, so only ownership can make the answer a 404.
    bodies = {"/compare": {"trial_ids": [trials[0]]}, "/what-if": {"mu": 0.1}, "/retry": {}}

    # Team A sees none of it in listings ...
    assert client.get("/api/v1/athletes", headers=admin_headers).json()["total"] == 0
    assert client.get("/api/v1/sessions", headers=admin_headers).json()["total"] == 0
    assert client.get("/api/v1/jobs", headers=admin_headers).json()["total"] == 0
    assert all(
        c["email"] != "b@example.org" for c in client.get("/api/v1/coaches", headers=admin_headers).json()
    )
    # ... and every route that takes an id answers 404 for B's ids, whatever the method.
    tried = 0
    for route in client.app.routes:
        path = getattr(route, "path", "")
        names = re.findall(r"\{([^}]+)\}", path)
        if not path.startswith("/api/v1/") or not names:
            continue
        url = path
        for name in names:
            url = url.replace("{" + name + "}", str(ids.get(name, 1)))
        for method in sorted(route.methods - {"HEAD", "OPTIONS"}):
            body = {} if method in ("POST", "PATCH", "PUT") else None
            if method == "PATCH" and "trials" in path:
                body = {"label": "x"}
            for suffix, value in bodies.items():
                if path.endswith(suffix):
                    body = value
            r = client.request(
                method,
                url
                + (
                    "?confirm=true"
                    if method == "DELETE"
                    else "?signal=RKneeAngles.x"
                    if "evolution" in url
                    else ""
                ),
                json=body,
                headers=admin_headers,
            )
            assert r.status_code == 404, (method, url, r.status_code, r.text)
            assert r.json()["code"] == "not_found"
            tried += 1
    assert tried >= 15
    # B's objects are untouched.
    assert client.get(f"/api/v1/athletes/{athlete['id']}", headers=b).status_code == 200
    assert client.get(f"/api/v1/sessions/{session['id']}", headers=b).status_code == 200


def test_ids_that_do_not_exist_look_like_other_teams_ids(client, admin_headers) -> None:
    for url in (
        "/api/v1/athletes/987654",
        "/api/v1/sessions/987654",
        "/api/v1/jobs/987654",
        "/api/v1/trials/987654",
    ):
        r = client.get(url, headers=admin_headers)
        assert r.status_code == 404 and set(r.json()) == {"detail", "code"}


def test_the_roster_counts_only_its_own_teams_sessions(client, settings, admin_headers) -> None:
    b = _team_b(client, settings)
    mine = client.post("/api/v1/athletes", json={"name": "A athlete"}, headers=admin_headers).json()
    theirs = client.post("/api/v1/athletes", json={"name": "B athlete"}, headers=b).json()
    for day in ("2026-03-01", "2026-03-08"):
        client.post("/api/v1/sessions", json={"athlete_id": mine["id"], "date": day}, headers=admin_headers)
    for day in ("2026-04-01", "2026-04-02", "2026-04-03"):
        client.post("/api/v1/sessions", json={"athlete_id": theirs["id"], "date": day}, headers=b)
    roster = client.get("/api/v1/athletes", headers=admin_headers).json()
    assert [(a["name"], a["session_count"], a["last_session_date"]) for a in roster["items"]] == [
        ("A athlete", 2, "2026-03-08")
    ]
    other = client.get("/api/v1/athletes", headers=b).json()
    assert [(a["name"], a["session_count"], a["last_session_date"]) for a in other["items"]] == [
        ("B athlete", 3, "2026-04-03")
    ]
