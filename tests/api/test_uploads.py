"""Uploads through the HTTP API: real recordings parsed at upload, duplicates, limits, streaming."""

from __future__ import annotations

import hashlib
import socket
import threading
import time
from pathlib import Path

import ezc3d
import httpx
import psutil

from ..conftest import EXTERNAL
from ..support import live_server, login


def _session(client, headers) -> int:
    athlete = client.post("/api/v1/athletes", json={"name": "Upload athlete"}, headers=headers).json()
    return client.post(
        "/api/v1/sessions", json={"athlete_id": athlete["id"], "date": "2026-03-01"}, headers=headers
    ).json()["id"]


def _stored_files(data_dir: Path) -> list[Path]:
    return [p for p in (data_dir / "uploads").rglob("*") if p.is_file()] + [
        p for p in (data_dir / "tmp").rglob("*") if p.is_file()
    ]


def test_real_c3d_upload_is_parsed_deduplicated_and_downloadable(client, admin_headers, settings) -> None:
    sid = _session(client, admin_headers)
    path = EXTERNAL / "pyomeca-ezc3d" / "Vicon.c3d"
    raw = path.read_bytes()
    r = client.post(
        f"/api/v1/sessions/{sid}/trials", files={"file": ("Vicon.c3d", raw)}, headers=admin_headers
    )
    assert r.status_code == 201, r.text
    trial = r.json()
    assert trial["kind"] == "c3d" and trial["sha256"] == hashlib.sha256(raw).hexdigest()
    assert trial["size_bytes"] == len(raw)
    # Metadata agrees with ezc3d read independently.
    c3d = ezc3d.c3d(str(path))
    rate = c3d["header"]["points"]["frame_rate"]
    frames = c3d["header"]["points"]["last_frame"] - c3d["header"]["points"]["first_frame"] + 1
    meta = trial["meta"]
    assert meta["rate_hz"] == rate and meta["n_frames"] == frames
    assert abs(meta["duration_s"] - frames / rate) < 2 / rate

    again = client.post(
        f"/api/v1/sessions/{sid}/trials", files={"file": ("copy.c3d", raw)}, headers=admin_headers
    )
    assert again.status_code == 200 and again.json()["id"] == trial["id"]
    assert len(client.get(f"/api/v1/sessions/{sid}/trials", headers=admin_headers).json()) == 1

    down = client.get(f"/api/v1/trials/{trial['id']}/download", headers=admin_headers)
    assert down.status_code == 200 and down.content == raw
    assert client.delete(f"/api/v1/trials/{trial['id']}", headers=admin_headers).status_code == 204
    assert _stored_files(settings.data_dir) == []


def test_every_real_recording_gets_right_metadata(client, admin_headers) -> None:
    sid = _session(client, admin_headers)
    for path in sorted(EXTERNAL.glob("*/*.c3d")):
        r = client.post(
            f"/api/v1/sessions/{sid}/trials",
            files={"file": (path.name, path.read_bytes())},
            headers=admin_headers,
        )
        assert r.status_code == 201, (path, r.text)
        c3d = ezc3d.c3d(str(path))
        assert r.json()["meta"]["rate_hz"] == c3d["header"]["points"]["frame_rate"], path
    imu = EXTERNAL / "gaitmap" / "imu_sample.csv"
    # Units are never guessed: without them the importer refuses, with them (SOURCE.md) it reads.
    r = client.post(
        f"/api/v1/sessions/{sid}/trials", files={"file": (imu.name, imu.read_bytes())}, headers=admin_headers
    )
    assert r.status_code == 422 and "unit" in r.json()["detail"]
    options = '{"acc_unit": "m/s^2", "gyro_unit": "deg/s", "rate": 204.8}'
    r = client.post(
        f"/api/v1/sessions/{sid}/trials",
        files={"file": (imu.name, imu.read_bytes())},
        data={"options": options},
        headers=admin_headers,
    )
    assert r.status_code == 201, r.text
    meta = r.json()["meta"]
    assert r.json()["kind"] == "imu_csv"
    assert abs(meta["rate_hz"] - 204.8) < 0.5 and meta["n_frames"] == 7928  # gaitmap SOURCE.md


def test_rejected_files_get_422_and_leave_nothing(client, admin_headers, settings) -> None:
    sid = _session(client, admin_headers)
    good = (EXTERNAL / "pyomeca-ezc3d" / "Vicon.c3d").read_bytes()
    bad_files = {
        "empty.c3d": b"",
        "truncated.c3d": good[: len(good) // 3],
        "noise.bin": bytes(range(256)) * 100,
        "laughs.mvnx": (
            b'<?xml version="1.0"?><!DOCTYPE lolz [<!ENTITY lol "lol">'
            b'<!ENTITY lol2 "&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;">]>'
            b"<mvnx>&lol2;</mvnx>"
        ),
    }
    for name, content in bad_files.items():
        r = client.post(
            f"/api/v1/sessions/{sid}/trials", files={"file": (name, content)}, headers=admin_headers
        )
        assert r.status_code == 422, (name, r.status_code, r.text)
        body = r.json()
        assert body["code"] == "unreadable_file" and name in body["detail"], body
        assert "/tmp" not in body["detail"]
    assert client.get(f"/api/v1/sessions/{sid}/trials", headers=admin_headers).json() == []
    assert _stored_files(settings.data_dir) == []


def test_upload_over_the_limit_is_413(tmp_path) -> None:
    with (
        live_server(tmp_path / "data", XCSKI_MAX_UPLOAD_MB="1") as server,
        httpx.Client(base_url=server.url, timeout=60) as c,
    ):
        h = login(c)
        sid = _session(c, h)
        r = c.post(
            f"/api/v1/sessions/{sid}/trials", files={"file": ("big.csv", b"0" * (3 * 1024 * 1024))}, headers=h
        )
        assert r.status_code == 413 and r.json()["code"] == "too_large"
        assert _stored_files(tmp_path / "data") == []


def _chunked_body(boundary: str, total: int, chunk: int = 1 << 20):  # type: ignore[no-untyped-def]
    yield (
        f'--{boundary}\r\nContent-Disposition: form-data; name="file"; filename="big.bin"\r\n'
        "Content-Type: application/octet-stream\r\n\r\n"
    ).encode()
    block = b"\x00\x01" * (chunk // 2)
    sent = 0
    while sent < total:
        yield block
        sent += len(block)
    yield f"\r\n--{boundary}--\r\n".encode()


def test_300_mb_upload_streams_with_flat_memory(tmp_path) -> None:
    with live_server(tmp_path / "data") as server, httpx.Client(base_url=server.url, timeout=300) as c:
        h = login(c)
        sid = _session(c, h)
        assert server.proc is not None
        proc = psutil.Process(server.proc.pid)
        before = proc.memory_info().rss
        peak = [before]
        stop = threading.Event()

        def sample() -> None:
            while not stop.is_set():
                peak[0] = max(peak[0], proc.memory_info().rss)
                time.sleep(0.02)

        sampler = threading.Thread(target=sample)
        sampler.start()
        boundary = "xcskiboundary"
        r = c.post(
            f"/api/v1/sessions/{sid}/trials",
            content=_chunked_body(boundary, 300 * 1024 * 1024),
            headers={**h, "Content-Type": f"multipart/form-data; boundary={boundary}"},
        )
        stop.set()
        sampler.join()
        # Not a recording, so the importer rejects it after it was streamed and hashed in full.
        assert r.status_code == 422, r.text
        growth_mb = (peak[0] - before) / 1e6
        assert growth_mb < 60, f"server RSS grew by {growth_mb:.0f} MB during a 300 MB upload"
        assert _stored_files(tmp_path / "data") == []


def test_interrupted_upload_leaves_no_file_and_no_row(tmp_path) -> None:
    with live_server(tmp_path / "data") as server, httpx.Client(base_url=server.url, timeout=60) as c:
        h = login(c)
        sid = _session(c, h)
        boundary = "cut"
        head = (
            f"POST /api/v1/sessions/{sid}/trials HTTP/1.1\r\nHost: 127.0.0.1\r\n"
            f"Authorization: {h['Authorization']}\r\n"
            f"Content-Type: multipart/form-data; boundary={boundary}\r\n"
            f"Content-Length: {50 * 1024 * 1024}\r\n\r\n"
            f'--{boundary}\r\nContent-Disposition: form-data; name="file"; filename="cut.c3d"\r\n\r\n'
        )
        with socket.create_connection(("127.0.0.1", server.port)) as s:
            s.sendall(head.encode())
            for _ in range(5):
                s.sendall(b"\x01" * (1024 * 1024))
            time.sleep(0.5)
        # The server notices the disconnect and removes the partial file.
        deadline = time.monotonic() + 10
        while _stored_files(tmp_path / "data") and time.monotonic() < deadline:
            time.sleep(0.1)
        assert _stored_files(tmp_path / "data") == []
        assert c.get(f"/api/v1/sessions/{sid}/trials", headers=h).json() == []
        assert c.get("/api/v1/health").status_code == 200


def test_malformed_requests_never_500(client, admin_headers) -> None:
    sid = _session(client, admin_headers)
    cases = [
        (
            "POST",
            "/api/v1/athletes",
            {"content": b"{not json", "headers": {"Content-Type": "application/json"}},
        ),
        ("POST", "/api/v1/athletes", {"json": {"name": "", "height_m": "tall"}}),
        ("POST", "/api/v1/athletes", {"json": {"name": "x", "mass_kg": 1e308}}),
        ("GET", "/api/v1/athletes?limit=-1", {}),
        ("GET", "/api/v1/athletes/99999999999999999999999", {}),
        ("GET", "/api/v1/sessions?date_from=yesterday", {}),
        (
            "POST",
            f"/api/v1/sessions/{sid}/trials",
            {"content": b"garbage", "headers": {"Content-Type": "text/plain"}},
        ),
        (
            "POST",
            f"/api/v1/sessions/{sid}/trials",
            {"content": b"--x\r\nbroken", "headers": {"Content-Type": "multipart/form-data; boundary=x"}},
        ),
        ("POST", "/api/v1/jobs", {"json": {"kind": "selftest", "trial_ids": ["a"]}}),
        ("POST", "/api/v1/jobs", {"json": {"kind": "selftest", "trial_ids": [424242]}}),
    ]
    for method, url, kwargs in cases:
        headers = {**admin_headers, **kwargs.pop("headers", {})}
        r = client.request(method, url, headers=headers, **kwargs)
        assert 400 <= r.status_code < 500, (method, url, r.status_code, r.text)
        assert set(r.json()) >= {"detail", "code"}, r.text


def test_every_real_file_is_either_stored_or_refused_with_a_reason(client, admin_headers) -> None:
    """Formats we do not import (hdf5, OpenSim .sto/.mot, other CSV layouts) get a 422 naming the file."""
    sid = _session(client, admin_headers)
    seen = 0
    for path in sorted(EXTERNAL.glob("*/*")):
        if path.name == "SOURCE.md":
            continue
        r = client.post(
            f"/api/v1/sessions/{sid}/trials",
            files={"file": (path.name, path.read_bytes())},
            headers=admin_headers,
        )
        assert r.status_code in (200, 201, 422), (path, r.status_code, r.text)
        if r.status_code == 422:
            assert path.name in r.json()["detail"], r.text
        seen += 1
    assert seen >= 19
