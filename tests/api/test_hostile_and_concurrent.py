"""Issue #16 against a real `xcski serve` (two web processes, SQLite or the PostgreSQL pass): no server
file read through an option, no lost recording, no "database is locked", bounded multipart headers,
one server per port, an atomic sign-in throttle, and a password change that ends other sign-ins."""

from __future__ import annotations

import hashlib
import http.client
import json
import socket
import subprocess
import time
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import httpx
import psutil
import pytest

from ..conftest import REPO
from ..support import XCSKI, LiveServer, login, server_env

EXAMPLES = REPO / "docs" / "examples"


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    live = LiveServer(
        tmp_path_factory.mktemp("hostile") / "data", XCSKI_WEB_WORKERS="2", XCSKI_WORKERS="1"
    ).start(timeout=240)  # two web processes on a loaded 2-core machine take a while to import
    try:
        yield live
    finally:
        live.stop()


@pytest.fixture(scope="module")
def api(server: LiveServer) -> Iterator[httpx.Client]:
    with httpx.Client(base_url=server.url, timeout=60) as c:
        c.headers.update(login(c))
        yield c


def _session(api: httpx.Client, name: str) -> int:
    athlete = api.post("/api/v1/athletes", json={"name": name})
    assert athlete.status_code == 201, athlete.text
    s = api.post("/api/v1/sessions", json={"athlete_id": athlete.json()["id"], "date": "2026-12-01"})
    assert s.status_code == 201, s.text
    return int(s.json()["id"])


def _upload(api: httpx.Client, session_id: int, path: Path, **data: str) -> httpx.Response:
    with open(path, "rb") as fh:
        return api.post(f"/api/v1/sessions/{session_id}/trials", files={"file": (path.name, fh)}, data=data)


# --- 1. no option names a server file ---------------------------------------------------------


def test_a_calibration_option_never_opens_a_server_path(api: httpx.Client, tmp_path: Path) -> None:
    sid = _session(api, "Calibration Path")
    secret = tmp_path / "secret.yaml"
    secret.write_text("root:x:0:0:root:/root:/bin/bash\n")
    answers = []
    for target in (str(secret), "/etc/passwd", "/nonexistent/file"):
        r = _upload(
            api,
            sid,
            EXAMPLES / "binding_force_raw_volts.txt",
            kind="binding_force",
            options=json.dumps({"calibration": target}),
        )
        assert r.status_code == 422, r.text
        answers.append(r.json()["detail"])
    assert "root" not in " ".join(answers)
    # An existing file and a missing one get the same sentence: nothing tells which files exist.
    assert len(set(answers)) == 1, answers
    assert "object" in answers[0]


def test_a_calibration_is_an_uploaded_part_or_an_inline_object(api: httpx.Client) -> None:
    sid = _session(api, "Calibration Part")
    raw = EXAMPLES / "binding_force_raw_volts.txt"
    reference = json.loads((EXAMPLES / "binding_calibration.json").read_text())["channels"]
    with open(raw, "rb") as fh, open(EXAMPLES / "binding_calibration.yaml", "rb") as cal:
        r = api.post(
            f"/api/v1/sessions/{sid}/trials",
            files={"file": (raw.name, fh), "calibration": ("binding_calibration.yaml", cal)},
        )
    assert r.status_code == 201, r.text
    stored = r.json()["meta"]
    assert stored["meta"]["calibration"] == {
        c: {"gain": float(v["gain"]), "offset": float(v["offset"])} for c, v in reference.items()
    }
    # The same calibration inline reads the same forces (the same bytes: the existing recording).
    again = _upload(api, sid, raw, options=json.dumps({"calibration": reference}))
    assert again.status_code == 200 and again.json()["id"] == r.json()["id"]
    # A malformed calibration part is refused with where it broke, not with what it contained.
    other = _session(api, "Calibration Broken")
    with open(raw, "rb") as fh:
        bad = api.post(
            f"/api/v1/sessions/{other}/trials",
            files={"file": (raw.name, fh), "calibration": ("cal.json", b'{"left_fx": {"gain": secret}}')},
        )
    assert bad.status_code == 422 and "line 1" in bad.json()["detail"]
    assert "secret" not in bad.json()["detail"]


# --- 2. concurrent writers --------------------------------------------------------------------


def test_twenty_concurrent_writers_all_succeed(server: LiveServer, api: httpx.Client) -> None:
    headers = dict(api.headers)

    def coach(k: int) -> list[int]:
        statuses = []
        with httpx.Client(base_url=server.url, headers=headers, timeout=60) as c:
            for n in range(6):
                a = c.post("/api/v1/athletes", json={"name": f"writer {k}.{n}"})
                statuses.append(a.status_code)
                if a.status_code == 201:
                    aid = a.json()["id"]
                    statuses.append(c.patch(f"/api/v1/athletes/{aid}", json={"notes": "x"}).status_code)
                    statuses.append(c.delete(f"/api/v1/athletes/{aid}?confirm=true").status_code)
        return statuses

    t0 = time.monotonic()
    with ThreadPoolExecutor(20) as pool:
        statuses = [s for part in pool.map(coach, range(20)) for s in part]
    elapsed = time.monotonic() - t0
    assert len(statuses) == 20 * 6 * 3
    assert set(statuses) <= {200, 201, 204}, sorted(set(statuses))
    # 360 writes; before the fix a quarter of them hit the 30 s busy timeout. A generous bound, so
    # a loaded CI machine does not fail it, that still cannot pass with any such stall.
    assert elapsed < 25, elapsed


# --- 3. delete against upload of the same bytes -----------------------------------------------


def test_a_delete_never_loses_another_uploads_file(api: httpx.Client, server: LiveServer) -> None:
    s1, s2 = _session(api, "Race One"), _session(api, "Race Two")
    path = EXAMPLES / "button_log.csv"
    data = path.read_bytes()
    headers = dict(api.headers)
    lost = 0
    with (
        httpx.Client(base_url=server.url, headers=headers, timeout=60) as a,
        httpx.Client(base_url=server.url, headers=headers, timeout=60) as b,
        ThreadPoolExecutor(2) as pool,
    ):
        for _ in range(200):
            first = a.post(f"/api/v1/sessions/{s1}/trials", files={"file": (path.name, data)})
            assert first.status_code == 201, first.text
            gone = pool.submit(a.delete, f"/api/v1/trials/{first.json()['id']}")
            second = pool.submit(b.post, f"/api/v1/sessions/{s2}/trials", files={"file": (path.name, data)})
            assert gone.result().status_code == 204
            added = second.result()
            assert added.status_code == 201, added.text
            download = b.get(f"/api/v1/trials/{added.json()['id']}/download")
            lost += download.status_code != 200
            assert b.delete(f"/api/v1/trials/{added.json()['id']}").status_code == 204
    assert lost == 0
    # and the file is not left behind once no recording has it
    sha = hashlib.sha256(data).hexdigest()
    assert not (server.data_dir / "uploads" / sha[:2] / sha).exists()


# --- 4. the same file uploaded twice at once into one session ---------------------------------


def test_concurrent_uploads_of_one_file_give_one_recording(api: httpx.Client, server: LiveServer) -> None:
    sid = _session(api, "Twin Uploads")
    data = (EXAMPLES / "imu.csv").read_bytes()
    headers = dict(api.headers)

    def send(_: int) -> httpx.Response:
        with httpx.Client(base_url=server.url, headers=headers, timeout=60) as c:
            return c.post(f"/api/v1/sessions/{sid}/trials", files={"file": ("imu.csv", data)})

    with ThreadPoolExecutor(8) as pool:
        answers = list(pool.map(send, range(8)))
    assert sorted(r.status_code for r in answers) == [200] * 7 + [201], [r.text for r in answers]
    assert len({r.json()["id"] for r in answers}) == 1
    assert len(api.get(f"/api/v1/sessions/{sid}/trials").json()) == 1


# --- 5. multipart headers and parts are bounded -----------------------------------------------


def _raw_multipart(port: int, token: str, sid: int, body: bytes, boundary: str) -> int:
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=60)
    try:
        conn.putrequest("POST", f"/api/v1/sessions/{sid}/trials")
        conn.putheader("Authorization", f"Bearer {token}")
        conn.putheader("Content-Type", f"multipart/form-data; boundary={boundary}")
        conn.putheader("Transfer-Encoding", "chunked")
        conn.endheaders()
        try:
            for i in range(0, len(body), 1 << 20):
                chunk = body[i : i + (1 << 20)]
                conn.send(f"{len(chunk):x}\r\n".encode() + chunk + b"\r\n")
            conn.send(b"0\r\n\r\n")
        except OSError:
            pass  # the server may answer and close before reading everything
        return conn.getresponse().status
    finally:
        conn.close()


def test_huge_part_headers_and_too_many_parts_are_refused(api: httpx.Client, server: LiveServer) -> None:
    sid = _session(api, "Multipart Limits")
    token = api.headers["Authorization"].split()[1]
    web = [p for p in psutil.Process(server.proc.pid).children() if "spawn_main" in " ".join(p.cmdline())]
    before = sum(p.memory_info().rss for p in web)
    boundary = "xcskiboundary"
    header = b"X-Padding: " + b"a" * (64 << 20) + b"\r\n"
    body = (
        f"--{boundary}\r\n".encode()
        + header
        + b'Content-Disposition: form-data; name="file"; filename="a.csv"\r\n\r\n1,2\r\n'
        + f"--{boundary}--\r\n".encode()
    )
    assert _raw_multipart(server.port, token, sid, body, boundary) == 431
    grown = sum(p.memory_info().rss for p in web) - before
    assert grown < 32 << 20, grown  # the 64 MB header was never held
    parts = b"".join(
        f'--{boundary}\r\nContent-Disposition: form-data; name="f{i}"\r\n\r\nx\r\n'.encode()
        for i in range(40)
    )
    assert _raw_multipart(server.port, token, sid, parts + f"--{boundary}--\r\n".encode(), boundary) == 413
    assert api.get("/api/v1/health").status_code == 200


# --- 6. one server per port -------------------------------------------------------------------


def test_a_second_server_on_a_port_in_use_refuses_to_start(server: LiveServer, tmp_path: Path) -> None:
    env = server_env(tmp_path / "other", XCSKI_PORT=str(server.port), XCSKI_WEB_WORKERS="2")
    done = subprocess.run([*XCSKI, "serve"], env=env, capture_output=True, text=True, timeout=120)
    assert done.returncode == 1
    assert f"cannot listen on 127.0.0.1:{server.port}" in done.stderr and "in use" in done.stderr
    # a program that is not ours on the port is found the same way
    with socket.socket() as other:
        other.bind(("127.0.0.1", 0))
        other.listen()
        port = other.getsockname()[1]
        env = server_env(tmp_path / "third", XCSKI_PORT=str(port))
        done = subprocess.run([*XCSKI, "serve"], env=env, capture_output=True, text=True, timeout=120)
    assert done.returncode != 0 and "in use" in done.stderr


# --- 7. the sign-in throttle holds under parallel guesses -------------------------------------


def test_parallel_wrong_passwords_are_checked_at_most_the_limit(
    server: LiveServer, api: httpx.Client
) -> None:
    email = "guessed@example.org"
    r = api.post(
        "/api/v1/coaches",
        json={"email": email, "name": "Guessed", "password": "a long enough password", "role": "coach"},
    )
    assert r.status_code == 201, r.text

    def guess(_: int) -> int:
        with httpx.Client(base_url=server.url, timeout=60) as c:
            return c.post("/api/v1/auth/login", json={"email": email, "password": "wrong guess"}).status_code

    with ThreadPoolExecutor(30) as pool:
        statuses = list(pool.map(guess, range(30)))
    assert statuses.count(401) <= 5 and statuses.count(401) + statuses.count(429) == 30, statuses


# --- 8. a password change ends the other sign-ins ---------------------------------------------


def test_a_password_change_ends_every_other_sign_in(server: LiveServer, api: httpx.Client) -> None:
    email, first = "reset@example.org", "first long password"
    body = {"email": email, "name": "Reset", "password": first, "role": "coach"}
    r = api.post("/api/v1/coaches", json=body)
    assert r.status_code == 201, r.text
    coach_id = r.json()["id"]
    with httpx.Client(base_url=server.url, timeout=60) as c:
        laptop, phone = login(c, email, first), login(c, email, first)
        tool = c.post("/api/v1/tokens", json={"name": "script"}, headers=laptop).json()["token"]
        # the coach changes their own password on the laptop: the phone and the script are signed out
        r = c.post(
            "/api/v1/auth/password",
            json={"current_password": first, "new_password": "second long password"},
            headers=laptop,
        )
        assert r.status_code == 204, r.text
        assert c.get("/api/v1/auth/me", headers=laptop).status_code == 200
        assert c.get("/api/v1/auth/me", headers=phone).status_code == 401
        assert c.get("/api/v1/auth/me", headers={"Authorization": f"Bearer {tool}"}).status_code == 401
        wrong = c.post(
            "/api/v1/auth/password",
            json={"current_password": "not it", "new_password": "third long password"},
            headers=laptop,
        )
        assert wrong.status_code == 403
        # an admin's reset ends every sign-in of that coach, the laptop's too
        reset = api.patch(f"/api/v1/coaches/{coach_id}", json={"password": "admin chosen pw"})
        assert reset.status_code == 200, reset.text
        assert c.get("/api/v1/auth/me", headers=laptop).status_code == 401
        assert api.get("/api/v1/auth/me").status_code == 200  # the admin's own sign-in stays
        login(c, email, "admin chosen pw")

