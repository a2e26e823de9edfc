"""Jobs through a real Dask cluster (issue 8): `dask scheduler` + two `dask worker --nthreads 1`
processes on loopback, the app started with XCSKI_DASK_SCHEDULER, jobs of every engine kind, a worker
killed mid-job and a scheduler that dies and comes back. The database job table stays the source of
truth: whatever Dask loses, the dispatcher re-queues."""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import numpy as np
import pytest
from xcski import io as readers
from xcski.demo.gait import write_knee_c3d
from xcski.engines.poles import synthetic

from ..support import job_pool_pids, live_server, login, wait_job
from .cluster import DaskCluster


@pytest.fixture(scope="module")
def cluster(tmp_path_factory: pytest.TempPathFactory) -> Iterator[DaskCluster]:
    # allowed-failures 0: the first worker death of a task is reported as KilledWorker, so the test
    # sees the dispatcher's own re-queue path (with Dask's default 3 the scheduler would quietly
    # re-run the task on another worker, which the app never notices).
    c = DaskCluster(tmp_path_factory.mktemp("dask"), n_workers=2, allowed_failures=0)
    try:
        yield c.start()
    finally:
        c.stop()


@pytest.fixture(scope="module")
def server(cluster: DaskCluster, tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    data = tmp_path_factory.mktemp("app") / "data"
    with live_server(
        data, XCSKI_DASK_SCHEDULER=cluster.address, XCSKI_WORKERS="2"
    ) as s:
        yield s


def _upload(c: httpx.Client, h: dict[str, str], sid: int, path: Path) -> int:
    r = c.post(
        f"/api/v1/sessions/{sid}/trials",
        files={"file": (path.name, path.read_bytes())},
        headers=h,
    )
    assert r.status_code == 201, r.text
    return int(r.json()["id"])


def _processing(cluster: DaskCluster) -> dict[str, list[str]]:
    with cluster.client() as client:
        return {w: list(keys) for w, keys in client.processing().items()}


def test_jobs_of_every_engine_run_on_the_dask_workers(
    server, cluster: DaskCluster, tmp_path: Path
) -> None:
    with httpx.Client(base_url=server.url, timeout=30) as c:
        h = login(c)
        a = c.post(
            "/api/v1/athletes",
            json={"name": "Dask", "height_m": 1.8, "mass_kg": 75},
            headers=h,
        ).json()
        sid = c.post(
            "/api/v1/sessions",
            json={"athlete_id": a["id"], "date": "2026-02-01"},
            headers=h,
        ).json()["id"]
        truth = synthetic.pole_session(n_cycles=12, rate=500.0, seed=5)
        readers.write_imu_csv(
            tmp_path / "grip.csv", truth.grip.time, truth.grip.acc, truth.grip.gyro
        )
        readers.write_button_log(
            tmp_path / "button.csv", truth.button_time, truth.button_state
        )
        grip, button = (
            _upload(c, h, sid, tmp_path / "grip.csv"),
            _upload(c, h, sid, tmp_path / "button.csv"),
        )
        knees = []
        for k in range(2):
            write_knee_c3d(tmp_path / f"knee{k}.c3d", peak_deg=60.0, seed=k)
            knees.append(_upload(c, h, sid, tmp_path / f"knee{k}.c3d"))
        submitted = {
            "selftest": c.post(
                "/api/v1/jobs",
                json={"kind": "selftest", "params": {"steps": 4, "seconds": 0.5}},
                headers=h,
            ),
            "simulation": c.post(
                "/api/v1/jobs",
                json={"kind": "simulation", "params": {"model": 1, "strokes": 2, "reference_stroke": True}},
                headers=h,
            ),
            "pole_analysis": c.post(
                "/api/v1/jobs",
                json={
                    "kind": "pole_analysis",
                    "trial_ids": [grip, button],
                    "params": {"pole_length": truth.pole_length},
                },
                headers=h,
            ),
            "baseline_build": c.post(
                "/api/v1/baselines",
                json={
                    "athlete_id": a["id"],
                    "signal": "RKneeAngles.x",
                    "trial_ids": knees,
                },
                headers=h,
            ),
        }
        for kind, r in submitted.items():
            assert r.status_code == 202, (kind, r.text)
        seen_on: set[str] = set()
        deadline = time.monotonic() + 240
        done: dict[str, dict] = {}
        while len(done) < len(submitted) and time.monotonic() < deadline:
            for workers_keys in _processing(cluster).items():
                if any(k.startswith("run_job") for k in workers_keys[1]):
                    seen_on.add(workers_keys[0])
            for kind, r in submitted.items():
                job = c.get(f"/api/v1/jobs/{r.json()['id']}", headers=h).json()
                if job["status"] in ("succeeded", "failed", "cancelled"):
                    done[kind] = job
            time.sleep(0.2)
        assert set(done) == set(submitted), f"unfinished: {set(submitted) - set(done)}"
        for kind, job in done.items():
            assert job["status"] == "succeeded", (kind, job)
        # Both workers took work: four jobs, two single-threaded workers, two dispatcher slots.
        assert seen_on <= set(cluster.workers) and len(seen_on) == 2, seen_on
        # The app ran no job itself: no local process pool under its dispatching web process.
        assert job_pool_pids(server.data_dir) == []

        # The results are the engines' (checked against physics and the synthetic truth).
        # Velocity Verlet on x'' = -ω²x: global error O((ω dt)²) ≈ 4e-5 for ω dt = 2π·1e-3.
        assert done["selftest"]["result_summary"]["max_error"] < 1e-4
        sim = done["simulation"]["result_summary"]
        assert [s["side"] for s in sim["strokes"]] == ["left", "right"]
        assert sim["max_constraint_violation"] < 1e-6  # eq. 2.29 keeps C(q, t) = 0
        art = c.get(f"/api/v1/jobs/{done['pole_analysis']['id']}/artifact", headers=h)
        (tmp_path / "r.npz").write_bytes(art.content)
        with np.load(tmp_path / "r.npz") as arrays:
            plants = arrays["pendulum_plant_times"]
        nearest = np.min(np.abs(plants[:, None] - truth.plant_times[None, :]), axis=0)
        assert np.all(nearest < 0.01), (
            nearest.max()
        )  # every true pole plant found within 10 ms
        assert (
            done["baseline_build"]["result_summary"]["n_cycles"] >= 10
        )  # 6 strides per file
        baselines = c.get(f"/api/v1/athletes/{a['id']}/baselines", headers=h).json()
        assert len(baselines) == 1  # written by the worker into the app's database


def _long_selftest(c: httpx.Client, h: dict[str, str]) -> int:
    r = c.post(
        "/api/v1/jobs",
        json={"kind": "selftest", "params": {"steps": 20, "seconds": 8.0}},
        headers=h,
    )
    assert r.status_code == 202, r.text
    job_id = int(r.json()["id"])
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        job = c.get(f"/api/v1/jobs/{job_id}", headers=h).json()
        if job["status"] == "running" and job["progress"] > 0:
            return job_id
        time.sleep(0.1)
    raise AssertionError(f"job {job_id} never started on the cluster: {job}")


def test_worker_killed_mid_job_is_requeued_and_finishes(
    server, cluster: DaskCluster
) -> None:
    with httpx.Client(base_url=server.url, timeout=30) as c:
        h = login(c)
        job_id = _long_selftest(c, h)
        busy = [
            w
            for w, keys in _processing(cluster).items()
            if any(k.startswith("run_job") for k in keys)
        ]
        assert len(busy) == 1, busy
        cluster.workers.pop(
            busy[0]
        ).kill()  # SIGKILL to the nanny and its worker: a crashed machine
        cluster.start_worker()  # the cluster heals; the job may land on the survivor or the newcomer
        job = wait_job(c, h, job_id, timeout=120)
        assert job["status"] == "succeeded" and job["progress"] == 1.0
        assert job["attempts"] == 2  # the killed attempt, then the one that finished
        log = c.get(f"/api/v1/jobs/{job_id}/log", headers=h).text
        assert "re-queued after attempt 1" in log and "KilledWorker" in log


def test_scheduler_lost_mid_job_is_requeued_and_finishes(
    server, cluster: DaskCluster
) -> None:
    with httpx.Client(base_url=server.url, timeout=30) as c:
        h = login(c)
        job_id = _long_selftest(c, h)
        assert cluster.scheduler is not None
        cluster.scheduler.kill()
        cluster.start_scheduler()  # same address: the app's client reconnects to it
        cluster.replace_workers()  # the workers stopped themselves when the scheduler went away
        job = wait_job(c, h, job_id, timeout=150)
        assert job["status"] == "succeeded", job
        assert job["attempts"] >= 2
        log = c.get(f"/api/v1/jobs/{job_id}/log", headers=h).text
        assert "re-queued after attempt 1" in log and "lost the job" in log


def _sweep_in_a_task(mus: list[float]) -> dict:
    """What a sweep job does on a worker: fan the variants out over the cluster from inside its task."""
    from distributed import get_worker
    from xcski.engines.simulation.pipeline import build_setup, sweep
    from xcski.jobs.executors import fan_out_executor

    base = build_setup(model=1, strokes=2)
    with fan_out_executor() as ex:
        assert ex is not None, "inside a Dask task the fan-out executor is the cluster"
        rows = sweep([{"mu": m} for m in mus], executor=ex, base=base, batches=len(mus))
    return {"rows": rows, "worker": get_worker().address}


def test_a_sweep_inside_one_task_fans_out_over_the_cluster(
    cluster: DaskCluster,
) -> None:
    from xcski.engines.simulation.pipeline import build_setup, sweep
    from xcski.jobs.executors import fan_out_executor

    mus = [0.02, 0.04, 0.06, 0.08]
    with cluster.client() as client:
        out = client.submit(_sweep_in_a_task, mus, pure=False).result(timeout=120)
        # The variant batches were tasks of their own on the scheduler, not a loop inside the job.
        # (dask names a task prefix by its function without leading underscores)
        batches = client.run_on_scheduler(
            lambda dask_scheduler: {
                state: n
                for state, n in dask_scheduler.task_prefixes[
                    "sweep_batch"
                ].state_counts.items()
                if n
            }
            if "sweep_batch" in dask_scheduler.task_prefixes
            else {}
        )
    # state_counts counts transitions: each of the batches was computed on a worker (-> memory) once.
    assert batches.get("memory") == batches.get("processing") == len(mus), batches
    with fan_out_executor() as ex:
        assert ex is None  # outside a Dask task: sequential
    local = sweep([{"mu": m} for m in mus], base=build_setup(model=1, strokes=2))
    rows = out["rows"]
    assert [r["changes"] for r in rows] == [
        {"mu": m} for m in mus
    ]  # results in the order given
    np.testing.assert_allclose(
        [r["mean_speed"] for r in rows], [r["mean_speed"] for r in local], rtol=1e-9
    )
    # Physics (eq. 2.23-2.24): Coulomb friction μ|N| with N independent of μ is a constant extra
    # deceleration ∝ Δμ, so the speed deficit grows linearly in time from the common start: the
    # final-speed loss is linear in μ and the mean-speed loss is half of it.
    final = np.array([r["final_speed"] for r in rows])
    mean = np.array([r["mean_speed"] for r in rows])
    assert np.all(np.diff(final) < 0)
    np.testing.assert_allclose(
        np.diff(final, 2), 0.0, atol=0.02 * abs(np.diff(final)).mean()
    )
    np.testing.assert_allclose(np.diff(mean), np.diff(final) / 2, rtol=0.1)


def _sweep_batches_done(cluster: DaskCluster) -> int:
    with cluster.client() as client:
        return int(
            client.run_on_scheduler(
                lambda dask_scheduler: dask_scheduler.task_prefixes[
                    "sweep_batch"
                ].state_counts["memory"]
                if "sweep_batch" in dask_scheduler.task_prefixes
                else 0
            )
        )


def test_a_simulation_job_with_a_sweep_fans_its_variants_out_over_the_workers(
    server, cluster: DaskCluster
) -> None:
    mus = [0.02, 0.03, 0.04, 0.05, 0.06, 0.07, 0.08, 0.09]
    before = _sweep_batches_done(cluster)
    with httpx.Client(base_url=server.url, timeout=30) as c:
        h = login(c)
        r = c.post(
            "/api/v1/jobs",
            json={
                "kind": "simulation",
                "params": {"model": 1, "strokes": 2, "reference_stroke": True, "sweep": {"mu": mus}},
            },
            headers=h,
        )
        assert r.status_code == 202, r.text
        job = wait_job(c, h, r.json()["id"], timeout=300)
        assert job["status"] == "succeeded", job
        assert job["result_summary"]["sweep"]["ran_on"] == "Dask cluster (2 workers)"
        rows = c.get(f"/api/v1/jobs/{job['id']}/tables/sweep", headers=h).json()["rows"]
    # One Dask task per variant batch (8 variants in 8 batches), not a loop inside the job's own task.
    assert _sweep_batches_done(cluster) - before == len(mus)
    assert [row[0] for row in rows] == mus
    final = np.array([row[2] for row in rows])
    # Coulomb friction with the same normal force: the final speed falls linearly in μ (eq. 2.23-2.24).
    assert np.all(np.diff(final) < 0)
    np.testing.assert_allclose(
        np.diff(final, 2), 0.0, atol=0.02 * abs(np.diff(final)).mean()
    )
