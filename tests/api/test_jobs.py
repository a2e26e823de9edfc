"""The job queue end to end through a real server process: progress events, cancel, retry,
a worker killed mid-job, and a server restart that loses nothing."""

from __future__ import annotations

import json
import os
import signal
import time

import httpx
import numpy as np

from ..support import job_pool_pids, live_server, login, wait_job


def _events(client: httpx.Client, headers: dict[str, str], job_id: int) -> list[dict]:
    events = []
    with client.stream("GET", f"/api/v1/jobs/{job_id}/events", headers=headers, timeout=60) as r:
        assert r.headers["content-type"].startswith("text/event-stream")
        for line in r.iter_lines():
            if line.startswith("data: "):
                events.append((time.monotonic(), json.loads(line[6:])))
    return events


def test_selftest_job_streams_progress_and_stores_its_result(tmp_path) -> None:
    with live_server(tmp_path / "data") as server, httpx.Client(base_url=server.url, timeout=60) as c:
        h = login(c)
        r = c.post(
            "/api/v1/jobs", json={"kind": "selftest", "params": {"steps": 8, "seconds": 2.0}}, headers=h
        )
        assert r.status_code == 202 and r.json()["status"] == "queued"
        events = _events(c, h, r.json()["id"])
        states = [e["status"] for _, e in events]
        progress = [e["progress"] for _, e in events]
        assert states[-1] == "succeeded" and "running" in states
        assert progress == sorted(progress) and progress[-1] == 1.0
        assert len({p for p in progress if 0 < p < 1}) >= 3  # intermediate progress really streamed
        assert events[-1][0] - events[0][0] > 1.0  # ... over time, not in one burst at the end
        job = c.get(f"/api/v1/jobs/{r.json()['id']}", headers=h).json()
        # Velocity Verlet on x'' = -ω²x: global error O((ω dt)²) ≈ 4e-5 for ω dt = 2π·1e-3.
        assert job["result_summary"]["max_error"] < 1e-4
        # Its energy error oscillates with relative amplitude ~(ω dt)²/8, never growing.
        assert job["result_summary"]["relative_energy_error"] < (2 * np.pi * 1e-3) ** 2 / 4
        art = c.get(f"/api/v1/jobs/{job['id']}/artifact", headers=h)
        path = tmp_path / "a.npz"
        path.write_bytes(art.content)
        with np.load(path) as arrays:
            assert np.allclose(arrays["x"], np.cos(2 * np.pi * arrays["t"]), atol=1e-4)


def test_failed_job_explains_and_retry_links_a_new_job(tmp_path) -> None:
    with live_server(tmp_path / "data") as server, httpx.Client(base_url=server.url, timeout=60) as c:
        h = login(c)
        job = c.post("/api/v1/jobs", json={"kind": "selftest", "params": {"fail": True}}, headers=h).json()
        done = wait_job(c, h, job["id"])
        assert done["status"] == "failed" and "asked to fail" in done["error"]
        assert "Traceback" not in done["error"]
        retry = c.post(f"/api/v1/jobs/{job['id']}/retry", json={"params": {"fail": False}}, headers=h)
        assert retry.status_code == 202 and retry.json()["retry_of"] == job["id"]
        assert wait_job(c, h, retry.json()["id"])["status"] == "succeeded"
        bad = c.post("/api/v1/jobs", json={"kind": "selftest", "params": {"steps": "many"}}, headers=h)
        assert bad.status_code == 422 and "steps" in bad.json()["detail"]
        assert c.post("/api/v1/jobs", json={"kind": "nope"}, headers=h).status_code == 422


def test_cancel_queued_and_running_jobs(tmp_path) -> None:
    with (
        live_server(tmp_path / "data", XCSKI_WORKERS="1") as server,
        httpx.Client(base_url=server.url, timeout=60) as c,
    ):
        h = login(c)
        long = c.post(
            "/api/v1/jobs", json={"kind": "selftest", "params": {"steps": 100, "seconds": 60}}, headers=h
        ).json()
        queued = c.post("/api/v1/jobs", json={"kind": "selftest", "params": {"steps": 1}}, headers=h).json()
        wait_job(c, h, long["id"], until=("running",))
        assert c.post(f"/api/v1/jobs/{queued['id']}/cancel", headers=h).json()["status"] == "cancelled"
        c.post(f"/api/v1/jobs/{long['id']}/cancel", headers=h)
        done = wait_job(c, h, long["id"], timeout=30)
        assert done["status"] == "cancelled" and done["progress"] < 1.0
        assert c.post(f"/api/v1/jobs/{long['id']}/cancel", headers=h).status_code == 409


def test_worker_killed_mid_job_is_requeued_and_finishes(tmp_path) -> None:
    with (
        live_server(tmp_path / "data", XCSKI_WORKERS="1") as server,
        httpx.Client(base_url=server.url, timeout=60) as c,
    ):
        h = login(c)
        job = c.post(
            "/api/v1/jobs", json={"kind": "selftest", "params": {"steps": 20, "seconds": 4}}, headers=h
        ).json()
        deadline = time.monotonic() + 60
        while c.get(f"/api/v1/jobs/{job['id']}", headers=h).json()["progress"] < 0.1:
            assert time.monotonic() < deadline
            time.sleep(0.05)
        pool = job_pool_pids(server.data_dir)
        assert pool, "the dispatching web process has a job pool"
        for pid in pool:
            os.kill(pid, signal.SIGKILL)
        done = wait_job(c, h, job["id"], timeout=90)
        assert done["status"] == "succeeded" and done["attempts"] == 2
        assert "re-queued" in c.get(f"/api/v1/jobs/{job['id']}/log", headers=h).text


def test_server_restart_loses_no_job(tmp_path) -> None:
    data = tmp_path / "data"
    with live_server(data, XCSKI_WORKERS="1") as server, httpx.Client(base_url=server.url, timeout=60) as c:
        h = login(c)
        running = c.post(
            "/api/v1/jobs", json={"kind": "selftest", "params": {"steps": 10, "seconds": 8}}, headers=h
        ).json()
        assert "id" in running, running
        queued = c.post("/api/v1/jobs", json={"kind": "selftest", "params": {"steps": 2}}, headers=h).json()
        wait_job(c, h, running["id"], until=("running",))
        server.kill()  # crash: no shutdown hooks run
    with live_server(data, XCSKI_WORKERS="1") as server, httpx.Client(base_url=server.url, timeout=60) as c:
        h = login(c)
        for job in (running, queued):
            assert wait_job(c, h, job["id"], timeout=120)["status"] == "succeeded"
