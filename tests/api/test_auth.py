"""Sign-in, tokens, roles and the login rate limit, over HTTP against a real SQLite file."""

from __future__ import annotations

import re

from sqlalchemy import select
from xcski.store import accounts
from xcski.store.db import session_scope
from xcski.store.models import ApiToken, Team

from ..support import ADMIN_EMAIL, ADMIN_PASSWORD, login


def test_health_needs_no_token_but_everything_else_does(client) -> None:
    assert client.get("/api/v1/health").json()["status"] == "ok"
    r = client.get("/api/v1/athletes")
    assert r.status_code == 401
    assert r.json()["code"] == "unauthorized"
    assert client.get("/api/v1/athletes", headers={"Authorization": "Bearer nonsense"}).status_code == 401
    # Every API route except health and login refuses an anonymous caller.
    for route in client.app.routes:
        path = getattr(route, "path", "")
        if not path.startswith("/api/v1/") or path in ("/api/v1/health", "/api/v1/auth/login"):
            continue
        for method in route.methods - {"HEAD", "OPTIONS"}:
            url = re.sub(r"\{[^}]+\}", "1", path)
            r = client.request(method, url)
            assert r.status_code == 401, (method, path, r.status_code)


def test_login_logout_and_token_life_cycle(client, settings) -> None:
    bad = client.post("/api/v1/auth/login", json={"email": ADMIN_EMAIL, "password": "wrong password"})
    assert bad.status_code == 401 and bad.json() == {
        "detail": "wrong email or password",
        "code": "unauthorized",
    }
    headers = login(client)
    me = client.get("/api/v1/auth/me", headers=headers).json()
    assert me["coach"]["email"] == ADMIN_EMAIL and me["coach"]["role"] == "admin"

    created = client.post("/api/v1/tokens", json={"name": "spreadsheet"}, headers=headers)
    assert created.status_code == 201
    secret = created.json()["token"]
    tool = {"Authorization": f"Bearer {secret}"}
    assert client.get("/api/v1/athletes", headers=tool).status_code == 200
    listed = client.get("/api/v1/tokens", headers=headers).json()
    assert [t["name"] for t in listed] == ["spreadsheet"] and "token" not in listed[0]
    # Stored hashed: the secret itself is nowhere in the database.
    with session_scope(settings.database_url) as db:
        stored = list(db.scalars(select(ApiToken.token_hash)))
    assert secret not in stored and accounts.token_digest(secret) in stored

    assert client.delete(f"/api/v1/tokens/{created.json()['id']}", headers=headers).status_code == 204
    assert client.get("/api/v1/athletes", headers=tool).status_code == 401

    assert client.post("/api/v1/auth/logout", headers=headers).status_code == 204
    assert client.get("/api/v1/auth/me", headers=headers).status_code == 401


def test_failed_logins_are_rate_limited_per_account(client, settings) -> None:
    for _ in range(settings.login_max_failures):
        r = client.post("/api/v1/auth/login", json={"email": ADMIN_EMAIL, "password": "guess guess"})
        assert r.status_code == 401
    r = client.post("/api/v1/auth/login", json={"email": ADMIN_EMAIL, "password": ADMIN_PASSWORD})
    assert r.status_code == 429 and "Retry-After" in r.headers
    # Another account from the same address is not locked out yet.
    with session_scope(settings.database_url) as db:
        team = db.scalar(select(Team))
        accounts.create_coach(db, team, "other@example.org", "Other", "another password")
    assert (
        client.post(
            "/api/v1/auth/login", json={"email": "other@example.org", "password": "another password"}
        ).status_code
        == 200
    )


def test_failed_logins_are_rate_limited_per_address(client, settings) -> None:
    limit = 4 * settings.login_max_failures
    for i in range(limit):
        client.post("/api/v1/auth/login", json={"email": f"nobody{i}@example.org", "password": "x" * 8})
    r = client.post("/api/v1/auth/login", json={"email": ADMIN_EMAIL, "password": ADMIN_PASSWORD})
    assert r.status_code == 429


def test_viewer_reads_but_cannot_write(client, admin_headers) -> None:
    athlete = client.post("/api/v1/athletes", json={"name": "Ida"}, headers=admin_headers).json()
    r = client.post(
        "/api/v1/coaches",
        json={"email": "view@example.org", "name": "Viewer", "password": "viewer password", "role": "viewer"},
        headers=admin_headers,
    )
    assert r.status_code == 201
    viewer = login(client, "view@example.org", "viewer password")
    assert client.get("/api/v1/athletes", headers=viewer).json()["total"] == 1
    writes = [
        ("POST", "/api/v1/athletes", {"name": "X"}),
        ("PATCH", f"/api/v1/athletes/{athlete['id']}", {"name": "Y"}),
        ("DELETE", f"/api/v1/athletes/{athlete['id']}?confirm=true", None),
        ("POST", "/api/v1/sessions", {"athlete_id": athlete["id"], "date": "2026-01-01"}),
        ("POST", "/api/v1/jobs", {"kind": "selftest"}),
        ("POST", "/api/v1/coaches", {"email": "a@b.org", "name": "A", "password": "12345678"}),
    ]
    for method, url, body in writes:
        r = client.request(method, url, json=body, headers=viewer)
        assert r.status_code == 403, (method, url, r.text)
    # A coach (not admin) writes athletes but cannot manage coaches.
    client.post(
        "/api/v1/coaches",
        json={"email": "coach@example.org", "name": "C", "password": "coach password"},
        headers=admin_headers,
    )
    coach = login(client, "coach@example.org", "coach password")
    assert client.post("/api/v1/athletes", json={"name": "Z"}, headers=coach).status_code == 201
    assert (
        client.post(
            "/api/v1/coaches", json={"email": "d@b.org", "name": "D", "password": "12345678"}, headers=coach
        ).status_code
        == 403
    )


def test_passwords_are_argon2_hashed(settings) -> None:
    from xcski.store.models import Coach

    with session_scope(settings.database_url) as db:
        coach = db.scalar(select(Coach).where(Coach.email == ADMIN_EMAIL))
        assert coach.password_hash.startswith("$argon2id$")
        assert ADMIN_PASSWORD not in coach.password_hash
