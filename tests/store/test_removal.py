"""Deleting a session or a recording removes the jobs that only read its recordings, with their
result files; a job that still has a recording keeps its results."""

from __future__ import annotations

import numpy as np
from sqlalchemy import select
from xcski.demo.gait import write_knee_c3d
from xcski.store.db import session_scope
from xcski.store.files import write_npz_atomic
from xcski.store.models import Job, Team


def _upload(client, h, session_id: int, path) -> int:  # type: ignore[no-untyped-def]
    r = client.post(
        f"/api/v1/sessions/{session_id}/trials", files={"file": (path.name, path.read_bytes())}, headers=h
    )
    assert r.status_code == 201, r.text
    return r.json()["id"]


def _job_with_result(settings, trial_ids: list[int]) -> int:  # type: ignore[no-untyped-def]
    with session_scope(settings.database_url) as db:
        team = db.scalar(select(Team))
        job = Job(team_id=team.id, kind="selftest", status="succeeded", attempts=2, trial_ids=trial_ids)
        db.add(job)
        db.flush()
        for attempt in (1, 2):  # an older attempt's file too
            write_npz_atomic(settings.results_dir / f"{job.id}-{attempt}.npz", {"x": np.arange(3.0)})
        job.result_artifact = f"{job.id}-2.npz"
        return job.id


def test_deletes_take_the_jobs_that_only_read_them(client, admin_headers, settings, tmp_path) -> None:
    h = admin_headers
    athlete = client.post("/api/v1/athletes", json={"name": "D"}, headers=h).json()
    s1, s2 = (
        client.post("/api/v1/sessions", json={"athlete_id": athlete["id"], "date": d}, headers=h).json()["id"]
        for d in ("2026-01-05", "2026-01-12")
    )
    paths = [tmp_path / f"k{k}.c3d" for k in range(3)]
    for k, path in enumerate(paths):
        write_knee_c3d(path, peak_deg=60 + k, seed=k)
    t1 = _upload(client, h, s1, paths[0])
    t2 = _upload(client, h, s2, paths[1])
    t3 = _upload(client, h, s2, paths[2])
    only_s1 = _job_with_result(settings, [t1])
    across = _job_with_result(settings, [t1, t2])
    only_t2 = _job_with_result(settings, [t2])
    t3_job = _job_with_result(settings, [t3])
    no_inputs = _job_with_result(settings, [])

    def exists(job_id: int) -> bool:
        return client.get(f"/api/v1/jobs/{job_id}", headers=h).status_code == 200

    def files(job_id: int) -> int:
        return len(list(settings.results_dir.glob(f"{job_id}-*.npz")))

    assert client.delete(f"/api/v1/sessions/{s1}", headers=h).status_code == 204
    assert not exists(only_s1) and files(only_s1) == 0
    assert exists(across) and files(across) == 2  # t2 is still there
    assert client.get(f"/api/v1/jobs/{across}/artifact", headers=h).status_code == 200

    assert client.delete(f"/api/v1/trials/{t2}", headers=h).status_code == 204
    assert not exists(only_t2) and files(only_t2) == 0
    assert not exists(across) and files(across) == 0  # its last recording went now
    assert exists(t3_job) and files(t3_job) == 2
    assert exists(no_inputs) and files(no_inputs) == 2  # a job without recordings is no one's


def test_deleting_an_athlete_follows_the_same_policy(client, admin_headers, settings, tmp_path) -> None:
    """Before, an athlete's delete removed every job that had touched its recordings and unlinked only
    the last attempt's file, before its commit; now it is the policy of a session's delete."""
    h = admin_headers
    ids = []
    for name in ("A", "B"):
        athlete = client.post("/api/v1/athletes", json={"name": name}, headers=h).json()
        session = client.post(
            "/api/v1/sessions",
            json={"athlete_id": athlete["id"], "date": "2026-01-05"},
            headers=h,
        ).json()
        path = tmp_path / f"{name}.c3d"
        write_knee_c3d(path, peak_deg=60 if name == "A" else 70, seed=len(ids))
        ids.append((athlete["id"], _upload(client, h, session["id"], path)))
    (a, ta), (_, tb) = ids
    only_a = _job_with_result(settings, [ta])
    both = _job_with_result(settings, [ta, tb])
    no_inputs = _job_with_result(settings, [])

    def files(job_id: int) -> int:
        return len(list(settings.results_dir.glob(f"{job_id}-*.npz")))

    assert client.delete(f"/api/v1/athletes/{a}?confirm=true", headers=h).status_code == 204
    assert client.get(f"/api/v1/jobs/{only_a}", headers=h).status_code == 404 and files(only_a) == 0
    assert client.get(f"/api/v1/jobs/{both}", headers=h).status_code == 200 and files(both) == 2
    assert client.get(f"/api/v1/jobs/{no_inputs}", headers=h).status_code == 200 and files(no_inputs) == 2
    assert client.get(f"/api/v1/trials/{ta}", headers=h).status_code == 404
    assert client.get(f"/api/v1/trials/{tb}/download", headers=h).status_code == 200
