"""API load: many concurrent clients reading rosters, evolution and results while jobs run (issue 8).

    python benchmarks/api_load.py [--quick] [--clients 50] [--seconds 60] [--web-workers N]
                                  [--think-ms 0] [--json OUT]

Starts its own `xcski serve` on a free loopback port with a temporary data folder (SQLite by default,
or --database-url / XCSKI_TEST_DATABASE_URL for PostgreSQL), seeds it through the API (athletes,
sessions of knee-flexion c3d recordings, a baseline and a comparison per athlete so evolution has
points, finished simulation and pole results), then runs N clients on keep-alive connections for the
given time while selftest and simulation jobs keep the job workers busy. Each client is a thread with
its own keep-alive connection (threads spread over two processes) that takes the next request
round-robin from the mix below, without think time: a closed loop with N requests in flight, so the
throughput is what the server sustains at that concurrency. The generator shares the machine with the
server, as a team's own scripts on the same box would.

`--web-workers N` runs N web server processes (XCSKI_WEB_WORKERS; one dispatches the jobs; default: the
server's own default, 2 on two or more cores), and
`--think-ms` adds a pause after each answer, as a coach reading a page would.

`--writers W` adds W writer clients beside the readers (issue 16): each loops over the writes a coach
makes (add an athlete, edit it, add a session, edit the session, delete the athlete with its session),
as fast as the server answers. Writes are reported apart from reads; the target with 20 writers and
50 readers for 60 s on 2 cores is 0 errors, write p99 <= 300 ms, read p99 <= 150 ms:

    python benchmarks/api_load.py --clients 50 --writers 20 --seconds 60

Reported per request kind and overall: requests, throughput, p50/p99 latency, errors (any non-2xx or
transport error). Target (issue 8): p99 < 100 ms, 0 errors. The peer row is `/api/v1/health`, which
touches neither the database nor the figure code: the ratio column shows what the real reads cost
above the bare framework + event-loop floor measured in the same run.
"""

from __future__ import annotations

import argparse
import http.client
import json
import multiprocessing
import os
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import psutil

ADMIN_EMAIL = "load@example.org"
ADMIN_PASSWORD = "load test password"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class Server:
    def __init__(self, data_dir: Path, database_url: str | None, workers: int, web_workers: int = 1) -> None:
        self.port = _free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        env = {k: v for k, v in os.environ.items() if not k.startswith("XCSKI_")}
        env.update(
            XCSKI_DATA_DIR=str(data_dir),
            XCSKI_PORT=str(self.port),
            XCSKI_ADMIN_EMAIL=ADMIN_EMAIL,
            XCSKI_ADMIN_PASSWORD=ADMIN_PASSWORD,
            XCSKI_WORKERS=str(workers),
            XCSKI_WEB_WORKERS=str(web_workers),
            XCSKI_LOG_LEVEL="WARNING",
        )
        if database_url:
            env["XCSKI_DATABASE_URL"] = database_url
        data_dir.mkdir(parents=True, exist_ok=True)
        self.log = open(data_dir / "server.log", "ab")  # noqa: SIM115 - closed in stop()
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "xcski.cli", "serve"],
            env=env,
            stdout=self.log,
            stderr=self.log,
            start_new_session=True,
        )
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(f"server exited: {(data_dir / 'server.log').read_text()[-2000:]}")
            try:
                if httpx.get(self.url + "/api/v1/health", timeout=1).status_code == 200:
                    return
            except httpx.HTTPError:
                pass
            time.sleep(0.2)
        raise RuntimeError("server did not start")

    def rss_mb(self) -> float:
        try:
            root = psutil.Process(self.proc.pid)
            procs = [root, *root.children(recursive=True)]
            return sum(p.memory_info().rss for p in procs if p.is_running()) / 2**20
        except psutil.Error:
            return 0.0

    def stop(self) -> None:
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGTERM)
            try:
                self.proc.wait(20)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
        # The job workers of the group may outlive the server by a moment while they finish writing an
        # artifact; wait for the whole group, so the data folder can be removed (it raised "Directory
        # not empty" once), then kill what is left.
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline and self._group_alive():
            time.sleep(0.1)
        if self._group_alive():
            os.killpg(self.proc.pid, signal.SIGKILL)
            time.sleep(0.2)
        self.log.close()

    def _group_alive(self) -> bool:
        try:
            os.killpg(self.proc.pid, 0)
        except ProcessLookupError:
            return False
        return True


def _wait(c: httpx.Client, job_id: int, timeout: float = 300) -> dict[str, Any]:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        job = c.get(f"/api/v1/jobs/{job_id}").json()
        if job["status"] in ("succeeded", "failed", "cancelled"):
            if job["status"] != "succeeded":
                raise RuntimeError(f"seed job {job_id} {job['status']}: {job.get('error')}")
            return job
        time.sleep(0.2)
    raise RuntimeError(f"seed job {job_id} did not finish")


def seed(url: str, tmp: Path, n_athletes: int = 3, n_sessions: int = 4) -> dict[str, Any]:
    """Athletes with weekly sessions, a baseline and a comparison each, and finished engine results."""
    from xcski import io as readers
    from xcski.demo.gait import write_knee_c3d
    from xcski.engines.poles import synthetic

    c = httpx.Client(base_url=url, timeout=60)
    token = c.post("/api/v1/auth/login", json={"email": ADMIN_EMAIL, "password": ADMIN_PASSWORD}).json()[
        "token"
    ]
    c.headers["Authorization"] = f"Bearer {token}"
    athletes, trials = [], {}
    for a in range(n_athletes):
        athlete = c.post(
            "/api/v1/athletes", json={"name": f"Athlete {a}", "height_m": 1.8, "mass_kg": 72}
        ).json()
        athletes.append(athlete["id"])
        trials[athlete["id"]] = []
        for s in range(n_sessions):
            sess = c.post(
                "/api/v1/sessions", json={"athlete_id": athlete["id"], "date": f"2026-01-{5 + 7 * s:02d}"}
            ).json()
            path = tmp / f"knee_{a}_{s}.c3d"
            write_knee_c3d(path, peak_deg=60.0 + 3.0 * s, seed=10 * a + s)  # a trend over the weeks
            r = c.post(
                f"/api/v1/sessions/{sess['id']}/trials", files={"file": (path.name, path.read_bytes())}
            )
            r.raise_for_status()
            trials[athlete["id"]].append(r.json()["id"])
    # All baselines queued at once, then all comparisons: the job workers never wait for the seeder.
    baseline_jobs = [
        c.post(
            "/api/v1/baselines", json={"athlete_id": a, "signal": "RKneeAngles.x", "trial_ids": trials[a][:2]}
        ).json()["id"]
        for a in athletes
    ]
    for job_id in baseline_jobs:
        _wait(c, job_id)
    compare_jobs = []
    for a in athletes:
        baseline = c.get(f"/api/v1/athletes/{a}/baselines").json()[0]
        job = c.post(f"/api/v1/baselines/{baseline['id']}/compare", json={"trial_ids": trials[a]}).json()
        compare_jobs.append(job["id"])
    reference = {"model": 1, "strokes": 2, "reference_stroke": True}
    sim = c.post("/api/v1/jobs", json={"kind": "simulation", "params": reference}).json()
    truth = synthetic.pole_session(n_cycles=10, rate=500.0, seed=1)
    readers.write_imu_csv(tmp / "grip.csv", truth.grip.time, truth.grip.acc, truth.grip.gyro)
    sess = c.get("/api/v1/sessions", params={"athlete_id": athletes[0]}).json()["items"][0]
    grip = c.post(
        f"/api/v1/sessions/{sess['id']}/trials", files={"file": ("grip.csv", (tmp / "grip.csv").read_bytes())}
    ).json()
    pole = c.post(
        "/api/v1/jobs",
        json={
            "kind": "pole_analysis",
            "trial_ids": [grip["id"]],
            "params": {"pole_length": truth.pole_length},
        },
    ).json()
    for job_id in compare_jobs:
        _wait(c, job_id)
    result_jobs = [_wait(c, sim["id"])["id"], _wait(c, pole["id"])["id"], *compare_jobs]
    c.close()
    return {"token": token, "athletes": athletes, "result_jobs": result_jobs}


def request_mix(seeded: dict[str, Any]) -> list[tuple[str, str]]:
    """(kind, path) pairs the clients cycle through: what a dashboard page load reads."""
    mix: list[tuple[str, str]] = [("health (peer floor)", "/api/v1/health"), ("roster", "/api/v1/athletes")]
    for a in seeded["athletes"]:
        mix.append(("sessions", f"/api/v1/sessions?athlete_id={a}"))
        mix.append(("evolution", f"/api/v1/athletes/{a}/evolution?signal=RKneeAngles.x"))
    for j in seeded["result_jobs"]:
        mix.append(("job result", f"/api/v1/jobs/{j}/result"))
        mix.append(("job status", f"/api/v1/jobs/{j}"))
    mix.append(("job list", "/api/v1/jobs?limit=20"))
    return mix


def _writer_loop(
    conn_factory: Any, headers: dict[str, str], k: int, stop_at: float, out: list[tuple[str, float, bool]]
) -> None:
    """One writer client: the writes of a coach's edit, one after another, each timed on its own."""
    conn = conn_factory()
    json_headers = {**headers, "Content-Type": "application/json"}
    n = 0

    def call(kind: str, method: str, path: str, body: dict[str, Any] | None = None) -> Any:
        nonlocal conn
        t0 = time.perf_counter()
        payload = None
        try:
            conn.request(
                method, path, body=json.dumps(body) if body is not None else None, headers=json_headers
            )
            r = conn.getresponse()
            raw = r.read()
            ok = 200 <= r.status < 300
            if ok and raw:
                payload = json.loads(raw)
        except (OSError, http.client.HTTPException, ValueError):
            ok = False
            conn.close()
            conn = conn_factory()
        out.append((f"write {kind}", time.perf_counter() - t0, ok))
        return payload

    while time.time() < stop_at:
        n += 1
        athlete = call("add athlete", "POST", "/api/v1/athletes", {"name": f"writer {k} #{n}"})
        if not athlete:
            continue
        aid = athlete["id"]
        call("edit athlete", "PATCH", f"/api/v1/athletes/{aid}", {"notes": f"edit {n}"})
        session = call("add session", "POST", "/api/v1/sessions", {"athlete_id": aid, "date": "2026-01-05"})
        if session:
            call("edit session", "PATCH", f"/api/v1/sessions/{session['id']}", {"place": "Lahti"})
        call("delete athlete", "DELETE", f"/api/v1/athletes/{aid}?confirm=true")
    conn.close()


def _client_threads(
    port: int,
    token: str,
    mix: list[tuple[str, str]],
    clients: range,
    start_at: float,
    stop_at: float,
    think_s: float = 0.0,
    writers: range = range(0),
) -> list[tuple[str, float, bool]]:
    """Closed-loop clients as threads of one process, each on its own keep-alive connection.

    Plain http.client, not httpx: measured here, an httpx.AsyncClient load generator saturated at
    ~30 req/s with 50 coroutines while the server sat idle, so it measured itself, not the server.
    """
    out: list[tuple[str, float, bool]] = []
    headers = {"Authorization": f"Bearer {token}"}

    def run(k: int) -> None:
        conn = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
        i = k  # clients start at different points of the mix
        while time.time() < start_at:
            time.sleep(0.001)
        while time.time() < stop_at:
            kind, path = mix[i % len(mix)]
            i += 1
            t0 = time.perf_counter()
            try:
                conn.request("GET", path, headers=headers)
                r = conn.getresponse()
                r.read()
                ok = 200 <= r.status < 300
            except (OSError, http.client.HTTPException):
                ok = False
                conn.close()
                conn = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
            out.append((kind, time.perf_counter() - t0, ok))
            if think_s:
                time.sleep(think_s)
        conn.close()

    def write(k: int) -> None:
        while time.time() < start_at:
            time.sleep(0.001)
        _writer_loop(
            lambda: http.client.HTTPConnection("127.0.0.1", port, timeout=60), headers, k, stop_at, out
        )

    threads = [threading.Thread(target=run, args=(k,)) for k in clients]
    threads += [threading.Thread(target=write, args=(k,)) for k in writers]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    return out


def _load(
    port: int,
    token: str,
    mix: list[tuple[str, str]],
    clients: int,
    seconds: float,
    think_s: float = 0.0,
    writers: int = 0,
) -> list:
    """Clients spread over two processes, so the generator's own GIL is not the bottleneck."""
    n_proc = min(2, clients)
    start_at = time.time() + 3.0  # every process has started its threads before the clock runs
    stop_at = start_at + seconds
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=n_proc, mp_context=ctx) as pool:
        futures = [
            pool.submit(
                _client_threads,
                port,
                token,
                mix,
                range(p, clients, n_proc),
                start_at,
                stop_at,
                think_s,
                range(p, writers, n_proc),
            )
            for p in range(n_proc)
        ]
        return [row for f in futures for row in f.result()]


def _keep_jobs_running(url: str, token: str, stop: threading.Event, counter: list[int]) -> None:
    """Background work during the load: selftest and simulation jobs, one queued behind another."""
    with httpx.Client(base_url=url, headers={"Authorization": f"Bearer {token}"}, timeout=30) as c:
        k = 0
        while not stop.is_set():
            running = c.get("/api/v1/jobs", params={"status": "running"}).json()["total"]
            queued = c.get("/api/v1/jobs", params={"status": "queued"}).json()["total"]
            if running + queued < 2:
                body = (
                    {"kind": "simulation", "params": {"model": 1, "strokes": 2, "reference_stroke": True}}
                    if k % 2
                    else {"kind": "selftest", "params": {"steps": 20, "seconds": 3.0}}
                )
                c.post("/api/v1/jobs", json=body).raise_for_status()
                counter[0] += 1
                k += 1
            stop.wait(0.5)


def _measure(
    server: Server,
    seeded: dict[str, Any],
    mix: list[tuple[str, str]],
    clients: int,
    seconds: float,
    think_s: float = 0.0,
    writers: int = 0,
) -> tuple[list[tuple[str, float, bool]], float, float, int]:
    """One load level: (per-request results, elapsed s, server peak RSS MB, jobs started meanwhile)."""
    stop = threading.Event()
    jobs_started = [0]
    feeder = threading.Thread(
        target=_keep_jobs_running, args=(server.url, seeded["token"], stop, jobs_started), daemon=True
    )
    feeder.start()
    peak = [server.rss_mb()]

    def sample() -> None:
        while not stop.is_set():
            peak[0] = max(peak[0], server.rss_mb())
            stop.wait(0.5)

    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    results = _load(server.port, seeded["token"], mix, clients, seconds, think_s, writers)
    elapsed = seconds
    stop.set()
    feeder.join(30)
    sampler.join(5)
    return results, elapsed, peak[0], jobs_started[0]


def _report(
    results: list[tuple[str, float, bool]],
    mix: list[tuple[str, str]],
    backend: str,
    clients: int,
    elapsed: float,
    peak_mb: float,
    jobs_started: int,
    think_ms: float = 0.0,
    writers: int = 0,
) -> list[dict[str, Any]]:
    rows: list[dict[str, Any]] = []
    write_kinds = list(dict.fromkeys(k for k, _, _ in results if k.startswith("write ")))
    groups = ["all", *dict.fromkeys(k for k, _ in mix)]
    if write_kinds:
        groups = ["all", "reads", "writes", *dict.fromkeys(k for k, _ in mix), *write_kinds]

    def member(kind: str, k: str) -> bool:
        if kind == "all":
            return True
        if kind == "reads":
            return not k.startswith("write ")
        if kind == "writes":
            return k.startswith("write ")
        return k == kind

    for kind in groups:
        sel = [(d, ok) for k, d, ok in results if member(kind, k)]
        if not sel:
            continue
        lat = np.array([d for d, _ in sel]) * 1000.0
        rows.append(
            {
                "impl": f"xcski-api ({backend})",
                "task": kind if kind.startswith("write") else f"GET {kind}",
                "writers": writers,
                "n": len(sel),
                "seconds": elapsed,
                "peak_mb": round(peak_mb, 1),
                "clients": clients,
                "think_ms": think_ms,
                "throughput_rps": len(sel) / elapsed,
                "p50_ms": float(np.percentile(lat, 50)),
                "p99_ms": float(np.percentile(lat, 99)),
                "max_ms": float(lat.max()),
                "errors": sum(1 for _, ok in sel if not ok),
                "jobs_started_during_load": jobs_started,
            }
        )
    floor = next((r for r in rows if r["task"] == "GET health (peer floor)"), rows[0])
    print(
        f"\n{clients} concurrent clients + {writers} writers, {think_ms:.0f} ms think time,"
        f" {elapsed:.1f} s ({backend})"
    )
    print(
        f"{'request':26s} {'n':>7s} {'req/s':>8s} {'p50 ms':>8s} {'p99 ms':>8s}"
        f" {'x floor p99':>11s} {'errors':>6s}"
    )
    for r in rows:
        ratio = r["p99_ms"] / floor["p99_ms"] if floor["p99_ms"] else float("nan")
        print(
            f"{r['task'].removeprefix('GET '):26s} {r['n']:7d} {r['throughput_rps']:8.1f} {r['p50_ms']:8.1f}"
            f" {r['p99_ms']:8.1f} {ratio:11.2f} {r['errors']:6d}"
        )
    overall = rows[0]
    if writers:
        reads = next(r for r in rows if r["task"] == "GET reads")
        writes = next(r for r in rows if r["task"] == "writes")
        ok = overall["errors"] == 0 and writes["p99_ms"] <= 300 and reads["p99_ms"] <= 150
        print(
            f"with {writers} writers: read p99 {reads['p99_ms']:.1f} ms, write p99 {writes['p99_ms']:.1f} ms,"
            f" {overall['errors']} errors: {'meets' if ok else 'MISSES'} the target"
            " (read p99 <= 150 ms, write p99 <= 300 ms, 0 errors)"
        )
    verdict = "meets" if overall["p99_ms"] < 100 and overall["errors"] == 0 else "MISSES"
    print(
        f"overall p99 {overall['p99_ms']:.1f} ms, {overall['errors']} errors: {verdict} the target"
        f" (p99 < 100 ms, 0 errors); {jobs_started} jobs started during the load; server peak RSS"
        f" {peak_mb:.0f} MB"
    )
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="10 s of load instead of 60 s")
    ap.add_argument(
        "--clients",
        type=int,
        nargs="+",
        default=[50],
        help="concurrent clients; several values run one after another",
    )
    ap.add_argument("--seconds", type=float, default=None)
    ap.add_argument(
        "--writers",
        type=int,
        default=0,
        help="writer clients beside the readers (add/edit/delete athletes and sessions; issue 16)",
    )
    ap.add_argument(
        "--think-ms",
        type=float,
        default=0.0,
        help="pause of each client between requests (0: closed loop, the issue's worst case)",
    )
    ap.add_argument(
        "--throwaway-database-url",
        dest="database_url",
        default=os.environ.get("XCSKI_TEST_DATABASE_URL"),
        help="a PostgreSQL database for this run only: its public schema is DROPPED first"
        " (default XCSKI_TEST_DATABASE_URL, as set by scripts/with-postgres.sh; else SQLite in a temp dir)",
    )
    ap.add_argument(
        "--web-workers",
        type=int,
        default=None,
        help="web server processes (XCSKI_WEB_WORKERS); one of them dispatches the jobs"
        " (default: the server's, 2 on two or more cores)",
    )
    ap.add_argument("--json", type=Path, default=None, help="write result rows to this file")
    args = ap.parse_args(argv)
    seconds = args.seconds or (10.0 if args.quick else 60.0)
    if min(args.clients) < 1 or seconds <= 0:
        ap.error("--clients and --seconds must be positive")
    backend = "postgresql" if args.database_url else "sqlite"
    from xcski.settings import load_settings

    web_workers = args.web_workers
    if web_workers is None:  # what `xcski serve` would choose here, so the report names it
        web_workers = load_settings().web_workers
    backend += f", {web_workers} web process{'es' if web_workers > 1 else ''}"

    with tempfile.TemporaryDirectory(prefix="xcski-load.") as tmpdir:
        tmp = Path(tmpdir)
        if args.database_url:  # a clean schema, as the tests do
            from sqlalchemy import create_engine, text

            engine = create_engine(args.database_url)
            with engine.begin() as conn:
                conn.execute(text("DROP SCHEMA public CASCADE"))
                conn.execute(text("CREATE SCHEMA public"))
            engine.dispose()
        server = Server(tmp / "data", args.database_url, workers=1, web_workers=web_workers)
        try:
            t0 = time.perf_counter()
            seeded = seed(
                server.url, tmp, n_athletes=2 if args.quick else 3, n_sessions=3 if args.quick else 4
            )
            print(f"seeded in {time.perf_counter() - t0:.1f} s ({backend}); {seconds:.0f} s per load level")
            mix = request_mix(seeded)
            runs = []
            for clients in args.clients:
                runs.append(
                    (
                        clients,
                        *_measure(server, seeded, mix, clients, seconds, args.think_ms / 1000, args.writers),
                    )
                )
        finally:
            server.stop()

    rows: list[dict[str, Any]] = []
    for clients, results, elapsed, peak_mb, jobs_started in runs:
        rows += _report(
            results, mix, backend, clients, elapsed, peak_mb, jobs_started, args.think_ms, args.writers
        )
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(rows, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
