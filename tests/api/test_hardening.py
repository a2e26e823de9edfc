"""Hardening against `xcski serve` over real HTTP: security headers on every page, the API docs
without a CDN, the report's own CSP, adding a coach that another team has, the password rule and
the admin-only self-test."""

from __future__ import annotations

import base64
import hashlib
import re
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
from xcski.store import accounts
from xcski.store.db import session_scope

from ..support import REPO, LiveServer, login

OTHER_EMAIL, OTHER_PASSWORD = "ingrid@other-team.example", "other team password"


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    live = LiveServer(tmp_path_factory.mktemp("hardening") / "data", XCSKI_WORKERS="1").start(timeout=180)
    try:
        yield live
    finally:
        live.stop()


@pytest.fixture(scope="module")
def database_url(server: LiveServer) -> str:
    return server.env.get("XCSKI_DATABASE_URL") or f"sqlite:///{Path(server.data_dir) / 'xcski.db'}"


@pytest.fixture(scope="module")
def api(server: LiveServer) -> Iterator[httpx.Client]:
    with httpx.Client(base_url=server.url, timeout=60) as client:
        client.headers.update(login(client))
        yield client


@pytest.fixture(scope="module")
def other_team(database_url: str) -> None:
    """A second team on the same server with its own admin."""
    with session_scope(database_url) as db:
        team = accounts.create_team(db, "Other team")
        accounts.create_coach(db, team, OTHER_EMAIL, "Ingrid", OTHER_PASSWORD, "admin")


def _csp(r: httpx.Response) -> dict[str, list[str]]:
    policy = r.headers["content-security-policy"]
    return {d.split()[0]: d.split()[1:] for d in (p.strip() for p in policy.split(";")) if d}


PAGES = [
    "/",
    "/index.html",
    "/js/app.js",
    "/css/app.css",
    "/api/v1/health",
    "/docs",
    "/redoc",
    "/openapi.json",
]


@pytest.mark.parametrize("path", [*PAGES, "/api/v1/athletes", "/no-such-page"])
def test_every_answer_carries_the_security_headers(server: LiveServer, path: str) -> None:
    r = httpx.get(server.url + path, timeout=60)  # no token: error answers carry them too
    assert r.headers["x-content-type-options"] == "nosniff"
    assert r.headers["x-frame-options"] == "DENY"
    assert r.headers["referrer-policy"] == "no-referrer"
    csp = _csp(r)
    assert csp["script-src"] == ["'self'"]  # no 'unsafe-inline', no 'unsafe-eval'
    assert csp["connect-src"] == ["'self'"]
    assert csp["frame-ancestors"] == ["'none'"]
    assert csp["object-src"] == ["'none'"]


def test_the_app_page_has_no_inline_script(server: LiveServer) -> None:
    page = httpx.get(server.url + "/", timeout=60).text
    scripts = re.findall(r"<script([^>]*)>(.*?)</script>", page, re.DOTALL)
    assert scripts and all("src=" in attrs and not body.strip() for attrs, body in scripts)
    assert not re.search(r"\son[a-z]+=", page)  # no inline event handlers either


@pytest.mark.parametrize("path", ["/docs", "/redoc"])
def test_api_docs_load_only_from_this_server(server: LiveServer, path: str) -> None:
    r = httpx.get(server.url + path, timeout=60)
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/html")
    page = r.text
    assert "http://" not in page and "https://" not in page and "//" not in page.replace("<!doctype", "")
    assert "fonts.googleapis" not in page and "cdn" not in page.lower()
    scripts = re.findall(r"<script([^>]*)>(.*?)</script>", page, re.DOTALL)
    assert scripts and all("src=" in attrs and not body.strip() for attrs, body in scripts)
    assets = re.findall(r'(?:src|href)="(/[^"]+)"', page)
    assert len(assets) >= 2
    for asset in assets:
        got = httpx.get(server.url + asset, timeout=60)
        assert got.status_code == 200 and len(got.content) > 100, asset
        assert b"fonts.googleapis.com" not in got.content and b"https://cdn." not in got.content, asset
    spec = httpx.get(server.url + "/openapi.json", timeout=60).json()
    assert spec["info"]["title"] == "XC Ski Lab API"


def test_the_report_may_run_only_its_own_inline_scripts(api: httpx.Client) -> None:
    athlete = api.post("/api/v1/athletes", json={"name": "Maja"}).json()
    session = api.post("/api/v1/sessions", json={"athlete_id": athlete["id"], "date": "2026-12-02"}).json()
    r = api.get(f"/api/v1/sessions/{session['id']}/report")
    assert r.status_code == 200
    page = r.text
    inline = re.findall(r"<script>(.*?)</script>", page, re.DOTALL)
    assert len(inline) == 1  # the code that unpacks plotly.js and draws the figures
    # plotly.js travels packed as data (type=text/plain: never run as it is); the page unpacks it and
    # runs it as a script, so the policy names that script's hash too, and only the bundle it carries:
    # a report without charts carries the basic one (figures/vendor), not the full one this server
    # serves to the app
    assert re.search(r'<script id="plotly-packed" type="text/plain" data-bundle="basic">', page)
    basic_js = (REPO / "backend" / "xcski" / "figures" / "vendor" / "plotly-basic.min.js").read_bytes()
    full_js = api.get("/vendor/plotly.min.js").content

    def digest(b: bytes) -> str:
        return "'sha256-" + base64.b64encode(hashlib.sha256(b).digest()).decode() + "'"

    csp = _csp(r)
    assert set(csp["script-src"]) == {digest(inline[0].encode()), digest(basic_js)}
    assert digest(full_js) not in csp["script-src"]
    assert csp["connect-src"] == ["'self'"] and csp["frame-ancestors"] == ["'none'"]
    assert r.headers["x-frame-options"] == "DENY"


def test_adding_a_coach_answers_the_same_whether_another_team_has_the_address(
    api: httpx.Client, server: LiveServer, other_team: None
) -> None:
    taken = api.post(
        "/api/v1/coaches", json={"email": OTHER_EMAIL, "name": "Ingrid B", "password": "first team pass"}
    )
    fresh = api.post(
        "/api/v1/coaches",
        json={"email": "nobody-yet@example.org", "name": "New", "password": "first team pass"},
    )
    assert taken.status_code == fresh.status_code == 201, (taken.text, fresh.text)
    assert set(taken.json()) == set(fresh.json())
    assert taken.json()["email"] == OTHER_EMAIL and taken.json()["role"] == "coach"
    # No duplicate within a team: the second time it is this team's own coach, and the answer says so.
    again = api.post(
        "/api/v1/coaches", json={"email": OTHER_EMAIL, "name": "Again", "password": "first team pass"}
    )
    assert again.status_code == 409 and "your team" in again.json()["detail"]
    # Each account signs in to its own team with its own password.
    with httpx.Client(base_url=server.url, timeout=60) as c:
        mine = c.get("/api/v1/auth/me", headers=login(c, OTHER_EMAIL, "first team pass")).json()
        theirs = c.get("/api/v1/auth/me", headers=login(c, OTHER_EMAIL, OTHER_PASSWORD)).json()
    assert mine["team"]["name"] != theirs["team"]["name"] == "Other team"
    assert mine["coach"]["id"] == taken.json()["id"] and theirs["coach"]["name"] == "Ingrid"


@pytest.mark.parametrize(
    ("password", "why"),
    [
        ("12345678", "10 characters"),
        ("abcdefghi", "10 characters"),
        ("1234567890", "common"),
        ("Password123", "common"),
        ("qwertyuiop", "common"),
    ],
)
def test_short_and_common_passwords_are_refused(api: httpx.Client, password: str, why: str) -> None:
    r = api.post("/api/v1/coaches", json={"email": "weak@example.org", "name": "W", "password": password})
    assert r.status_code == 422 and why in r.json()["detail"], r.text
    assert r.json()["errors"][0]["loc"] == ["body", "password"]
    coaches = api.get("/api/v1/coaches").json()
    assert "weak@example.org" not in [c["email"] for c in coaches]
    first = coaches[0]
    r = api.patch(f"/api/v1/coaches/{first['id']}", json={"password": password})
    assert r.status_code == 422 and why in r.json()["detail"], r.text


def test_the_selftest_is_for_admins_only(api: httpx.Client, server: LiveServer) -> None:
    r = api.post(
        "/api/v1/coaches", json={"email": "c@example.org", "name": "C", "password": "coach of the team"}
    )
    assert r.status_code == 201, r.text
    kinds = {k["kind"] for k in api.get("/api/v1/job-kinds").json()}
    assert "selftest" in kinds
    with httpx.Client(base_url=server.url, timeout=60) as c:
        coach = login(c, "c@example.org", "coach of the team")
        listed = {k["kind"] for k in c.get("/api/v1/job-kinds", headers=coach).json()}
        assert listed == kinds - {"selftest"}
        r = c.post("/api/v1/jobs", json={"kind": "selftest", "params": {"steps": 1}}, headers=coach)
        assert r.status_code == 403 and "admin" in r.json()["detail"]
        assert c.get("/api/v1/jobs", headers=coach).json()["total"] == 0
    r = api.post("/api/v1/jobs", json={"kind": "selftest", "params": {"steps": 1}})
    assert r.status_code == 202


def test_a_weak_first_admin_password_stops_the_first_start(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from sqlalchemy import func, select
    from xcski.settings import load_settings
    from xcski.store.bootstrap import ensure_database, ensure_first_admin
    from xcski.store.models import Coach, Team

    monkeypatch.setenv("XCSKI_DATA_DIR", str(tmp_path / "data"))
    monkeypatch.delenv("XCSKI_DATABASE_URL", raising=False)
    monkeypatch.setenv("XCSKI_ADMIN_PASSWORD", "12345678")
    settings = load_settings()
    ensure_database(settings)
    with pytest.raises(SystemExit, match="XCSKI_ADMIN_PASSWORD: the password must have at least 10"):
        ensure_first_admin(settings)
    with session_scope(settings.database_url) as db:
        assert db.scalar(select(func.count()).select_from(Coach)) == 0
        assert db.scalar(select(func.count()).select_from(Team)) == 0
